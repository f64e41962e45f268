"""Simulator benchmark: time to render the four views of a nine-block assembly.

    .venv/bin/python bench/simulator.py [--repeat 7] [--seed 1]

Measures, as medians over ``--repeat`` runs:

* baseline: a bare Embree ray cast (embreex, as the simulator casts) of the
  same scene (the bricks placed for each view, the plate and table as
  triangles) with one ray per depth pixel, four views, distances only: what
  any ray-cast renderer pays at the least;
* the simulator: Simulator.scan() (four views of depth and RGB: the Kinect's
  disparity noise, quantisation, projector shadows, RGB camera, shading and
  cast shadows) for the presets clean, default and hard;
* building the simulator for an assembly (scene of LDraw meshes);
* a live sim source's frame rate without pacing (its first frames ray cast the
  view's jitter variants; later frames re-draw only the noise).

Prints each median and its ratio to the baseline measured in the same run.
"""

import argparse
import statistics
import time


import numpy as np  # noqa: E402

from duplog.evaluation.generate import generate  # noqa: E402
from duplog.grid import VIEWS  # noqa: E402
from duplog.kinect import camera  # noqa: E402
from duplog.bricks import block_vertices, brick_mesh  # noqa: E402
from duplog.sim.scene import PLATE_HALF, PLATE_THICKNESS, TABLE_HALF  # noqa: E402
from duplog.sim import SimOptions, SimSource, Simulator  # noqa: E402


CPU = {}


def median_time(fn, repeat):
    """Median wall time of fn() over ``repeat`` runs; CPU[fn] gets the median CPU time
    (all threads: on a shared machine the wall time also counts other work)."""
    times, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    CPU[fn] = statistics.median(cpu)
    return statistics.median(times)


def bare_scenes(sim):
    """One Embree scene per view: bricks in world coordinates, plate and table as triangles."""
    from embreex.mesh_construction import TriangleMesh
    from embreex.rtcore_scene import EmbreeScene
    scenes = []
    h, t = PLATE_HALF, PLATE_THICKNESS
    tx, tz = TABLE_HALF
    plate_v = np.array([[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]], np.float32)
    table_v = np.array([[-tx, -t, -tz], [tx, -t, -tz], [tx, -t, tz], [-tx, -t, tz]], np.float32)
    quad = np.array([[0, 2, 1], [0, 3, 2]], np.int32)
    for view in VIEWS:
        M, m = sim.assembly_transform(view)
        scene = EmbreeScene(robust=True)
        for b in sim.blocks:
            v = (block_vertices(b) @ M.T + m).astype(np.float32)
            TriangleMesh(scene, v, brick_mesh(b.kind)[1].astype(np.int32))
        TriangleMesh(scene, plate_v, quad)
        TriangleMesh(scene, table_v, quad)
        scenes.append(scene)
    return scenes


def depth_rays(sim):
    """(480 * 640, 3) float32 origins and directions of the depth camera's rays, world coordinates."""
    R = sim.pose.rotation().astype(np.float32)
    d = np.empty((camera.HEIGHT, camera.WIDTH, 3), np.float32)
    d[..., :2] = camera.pixel_rays(camera.DEPTH)
    d[..., 2] = 1.0
    d = np.ascontiguousarray((d @ R.T).reshape(-1, 3), np.float32)
    o = np.ascontiguousarray(np.broadcast_to(np.asarray(sim.pose.position, np.float32), d.shape))
    return o, d


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    blocks = generate(9, seed=args.seed)
    print(f"assembly: {' '.join(b.fact() for b in blocks)}")
    sim = Simulator(blocks, SimOptions(seed=args.seed))
    sim.scan()                                   # warm up (imports, caches)

    scenes = bare_scenes(sim)
    origins, dirs = depth_rays(sim)

    def bare():
        for s in scenes:
            s.run(origins, dirs, query="DISTANCE")

    base = median_time(bare, args.repeat)
    base_cpu = CPU[bare]
    print(f"baseline: bare ray cast, 4 views x 640x480 rays: {base * 1000:7.1f} ms  (1.00)"
          f"  cpu {base_cpu * 1000:7.1f} ms (1.00)")
    build = median_time(lambda: Simulator(blocks, SimOptions(seed=args.seed)), args.repeat)
    print(f"simulator build (scene of {len(blocks)} LDraw bricks): {build * 1000:7.1f} ms  "
          f"({build / base:.2f})")
    for preset in ("clean", "default", "hard"):
        opts = SimOptions.preset(preset, seed=args.seed)

        def scan():
            Simulator(blocks, opts).scan()

        t = median_time(scan, args.repeat)
        c = CPU[scan]
        print(f"simulator, 4 views depth + RGB, {preset:7s}: {t * 1000:7.1f} ms  "
              f"({t / base:.2f}; {t / 4 * 1000:.1f} ms per view)  "
              f"cpu {c * 1000:7.1f} ms ({c / base_cpu:.2f})")
    # a live stream: the first JITTER_VARIANTS frames ray cast, later ones re-draw the noise
    src = SimSource(blocks, SimOptions(seed=args.seed), fps=1000.0)
    n = 30
    t = time.perf_counter()
    for _ in range(n):
        src.frame()
    fps = n / (time.perf_counter() - t)
    print(f"sim source, first {n} frames unpaced: {fps:5.1f} frames/s (a Kinect gives 30)")


if __name__ == "__main__":
    main()
