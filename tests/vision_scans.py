"""Synthetic Kinect scans for the vision tests (steps I and II), until/besides the simulator.

Renders an assembly on the grid surface as the default set-up's Kinect sees it
(600 mm in front, tilted down, Burrus depth intrinsics): rays against the
capture engineer's triangle scenes (duplog.kinect.scene: real LDraw bricks,
plate, table), depth quantised to raw disparity steps (duplog.kinect.camera)
plus Gaussian noise, a few missing pixels, Lambertian shading with a light
factor.  Each view turns the assembly by its capture angle; ``misplace`` adds
a turn (degrees) and shift (mm) of the assembly on the grid for that view.

Returns percepts in camera coordinates (mm, y up), as fnect would.
"""

import math

import numpy as np

from duplog.grid import VIEW_ANGLES, view_rotation
from duplog.kinect import camera
from duplog.kinect.scene import MAT_LINE, MAT_NONE, MAT_PLATE, MAT_TABLE, AssemblyScene, \
    EnvironmentScene, plate_material
from duplog.settings import DEFAULT_CAMERA_DISTANCE, DEFAULT_TILT

BASE = {"r": (200, 35, 30), "g": (40, 150, 70), "b": (25, 85, 190), "y": (235, 200, 45)}
ENV = {MAT_TABLE: (150, 115, 80), MAT_PLATE: (215, 215, 205), MAT_LINE: (60, 60, 60),
       MAT_NONE: (0, 0, 0)}


def camera_pose(tilt=DEFAULT_TILT, distance=DEFAULT_CAMERA_DISTANCE, height=None):
    """World pose of the camera: (origin (3,), rotation camera->world (3, 3))."""
    t = math.radians(tilt)
    h = distance * math.tan(t) if height is None else height
    # columns: camera x, y, z axes in world
    rot = np.array([[1.0, 0.0, 0.0],
                    [0.0, math.cos(t), -math.sin(t)],
                    [0.0, math.sin(t), math.cos(t)]])
    return np.array([0.0, h, -distance]), rot


def render(blocks, view="f", tilt=DEFAULT_TILT, distance=DEFAULT_CAMERA_DISTANCE, height=None,
           misplace=(0.0, 0.0, 0.0), noise=1.0, light=1.0, drop=0.01, seed=0, scene=None,
           env=None):
    """One percept: (xyz (n, 3) float32 camera mm, rgb (n, 3) uint8).

    misplace: (turn deg, shift x mm, shift z mm) of the assembly on the grid,
    in model coordinates, before the view's capture turn.
    """
    rng = np.random.default_rng(seed)
    scene = scene or AssemblyScene(blocks)
    env = env or EnvironmentScene()
    origin, rot = camera_pose(tilt, distance, height)
    rays = camera.pixel_rays(camera.DEPTH)                   # (H, W, 2)
    d_cam = np.concatenate([rays, np.ones(rays.shape[:2] + (1,), np.float32)], axis=2)
    d_world = (d_cam.reshape(-1, 3) @ rot.T).astype(np.float32)
    o_world = np.broadcast_to(origin.astype(np.float32), d_world.shape)
    # World = C_i^T (M p_asm + s): rays into the assembly's frame.
    c = np.array(view_rotation(VIEW_ANGLES[view]))
    m = np.array(view_rotation(misplace[0]))
    s = np.array([misplace[1], 0.0, misplace[2]])
    to_asm = m.T @ c                                           # p_asm = m^T (c p_w - s)
    o_asm = ((origin @ c.T) - s) @ m
    d_asm = d_world @ to_asm.T.astype(np.float32)
    h_env = env.cast(o_world, d_world)
    h_asm = scene.cast(np.broadcast_to(o_asm.astype(np.float32), d_asm.shape), d_asm.astype(np.float32))
    use_asm = h_asm.t < h_env.t
    t = np.where(use_asm, h_asm.t, h_env.t)
    mat = np.where(use_asm, h_asm.material, h_env.material)
    normal_w = np.where(use_asm[:, None], h_asm.normal @ to_asm, h_env.normal)
    hitp = origin + t[:, None] * d_world
    mat = np.where(use_asm, mat, plate_material(hitp, mat))
    z = t.astype(np.float64)                                   # camera z (d_cam has z = 1)
    ok = np.isfinite(z) & (rng.random(len(z)) >= drop)
    z = np.where(ok, z, np.nan)
    zn = z + rng.normal(0, noise * 0.8 * (np.nan_to_num(z) / 650.0) ** 2, len(z))
    zq = camera.raw_to_mm(camera.mm_to_raw(zn)).astype(np.float64)
    ok &= np.isfinite(zq)
    xyz = (d_cam.reshape(-1, 3) * zq[:, None])[ok].astype(np.float32)
    # Colour: base colour x shading x light, light from above-front.
    cols = np.zeros((len(mat), 3))
    for i, b in enumerate(blocks):
        cols[mat == i] = BASE[b.c]
    for k, v in ENV.items():
        cols[mat == k] = v
    ldir = np.array([0.3, 0.8, -0.5])
    ldir /= np.linalg.norm(ldir)
    shade = 0.55 + 0.45 * np.abs(normal_w @ ldir)
    rgb = cols * (shade * light)[:, None] + rng.normal(0, 4, cols.shape)
    rgb = np.clip(rgb, 0, 255).astype(np.uint8)[ok]
    return xyz, rgb


def scan(blocks, views=("f", "l", "b", "r"), misplace=None, seed=0, **kw):
    """Percepts of several views: view -> (xyz, rgb); misplace: view -> (turn, sx, sz)."""
    scene = AssemblyScene(blocks)
    env = EnvironmentScene()
    misplace = misplace or {}
    return {v: render(blocks, v, misplace=misplace.get(v, (0.0, 0.0, 0.0)), seed=seed + i,
                      scene=scene, env=env, **kw)
            for i, v in enumerate(views)}


def bin_scores(bins, blocks, visible):
    """(precision, recall, colour accuracy) of found Bin records against an assembly.

    A found bin is right when some block occupies it; recall is over the
    visible bins (visibility's outside); colour accuracy over the right bins.
    """
    from duplog.representation import occupied_bins
    occ = occupied_bins(blocks)
    found = {(b.x, b.z, b.y): b.c for b in bins}
    tp = [k for k in found if k in occ]
    precision = len(tp) / len(found) if found else 0.0
    recall = len(set(found) & set(visible)) / len(visible) if visible else 1.0
    colour = sum(found[k] == occ[k] for k in tp) / len(tp) if tp else 0.0
    return precision, recall, colour
