"""The simulator's triangle scenes: Duplo bricks of an assembly, the grid surface, the table.

Two scenes make up what a simulated Kinect sees:

* :class:`AssemblyScene`: the bricks of an assembly representation in model
  coordinates (mm; origin the centre of the grid surface's top, y up), built
  once per assembly and ray cast by Intel Embree (the ``embreex`` bindings,
  one ray at a time on the calling thread).  The simulator moves the rays,
  not the bricks, for each view (turn of the assembly and its misplacement).
* :class:`EnvironmentScene`: the grid surface (a thin plate whose top is
  y = 0) and the table around it, fixed in world coordinates and met
  analytically.  Both are square and centred, so they look the same from
  every capture orientation.

Bricks are the real LDraw meshes (duplog.bricks: parts 3437 and 3011,
studs included, CC BY 4.0) scaled from LDraw's 32 mm to Duplo's 31.7 mm per two
studs along x and z (2 * grid.DX); heights are already true (19.2 mm, studs to
23.6 mm).  A block (duplog.representation.Block) at lowest bin (x, z) and layer
y occupies ``[x DX, (x + w) DX] x [2 y DY, 2 y DY + 19.2] x [z DZ, (z + d) DZ]``.
"""

from dataclasses import dataclass

import numpy as np

from duplog.bricks import block_vertices, brick_mesh
from duplog.grid import DX, DZ, N


# Grid surface: a plate one bin wider than grid G on every side; table around it.
PLATE_THICKNESS = 1.5       # mm; its top is model y = 0
PLATE_HALF = (N + 1) * DX   # mm, half the plate's side
TABLE_HALF = (700.0, 700.0)  # mm, half the table's size along x and z (the Kinect's box on it)
GRID_LINE_WIDTH = 0.8       # mm, printed bin lines on the plate

# Material ids of the environment (the blocks' materials are their index).
MAT_TABLE = -1
MAT_PLATE = -2
MAT_LINE = -3
MAT_NONE = -4


@dataclass
class Hits:
    """First hits of a bundle of rays (any leading shape S).

    t: S float32, distance in units of the ray direction's length (inf: none);
    material: S int32 (block index >= 0, or MAT_*); normal: S + (3,) float32,
    unit, in the frame of the rays (not oriented: may face away from the ray).
    """

    t: np.ndarray
    material: np.ndarray
    normal: np.ndarray


class _Scene:
    """An Embree scene (embreex) of triangle meshes, one material per mesh."""

    def __init__(self):
        from embreex.rtcore_scene import EmbreeScene
        # robust: rays meet the shared edge of two triangles (none slips through)
        self.scene = EmbreeScene(robust=True)
        self._materials = []

    def add(self, vertices, triangles, material):
        """Add a mesh: (v, 3) vertices (mm), (t, 3) vertex indices, its material (int)."""
        from embreex.mesh_construction import TriangleMesh
        # Embree numbers a scene's meshes 0, 1, ... as they are attached: the
        # geometry id of a hit is the index into _materials.
        TriangleMesh(self.scene, np.ascontiguousarray(vertices, np.float32),
                     np.ascontiguousarray(triangles, np.int32))
        self._materials.append(material)
        self.scene.is_committed = 0          # (re)built at the next cast

    @property
    def empty(self):
        return not self._materials

    def _rays(self, origins, directions):
        """(n, 3) float32 origins (broadcast to the directions) and directions, contiguous."""
        d = np.ascontiguousarray(directions, np.float32).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(origins, np.float32), directions.shape).reshape(-1, 3)
        return np.ascontiguousarray(o), d

    def cast(self, origins, directions):
        """First hits of rays (S + (3,) or (3,) origins, S + (3,) directions, float32) -> Hits."""
        shape = directions.shape[:-1]
        t = np.full(shape, np.inf, np.float32)
        mat = np.full(shape, MAT_NONE, np.int32)
        normal = np.zeros(shape + (3,), np.float32)
        if self.empty or t.size == 0:
            return Hits(t, mat, normal)
        o, d = self._rays(origins, directions)
        ans = self.scene.run(o, d, output=True)
        idx = np.flatnonzero(ans["geomID"] >= 0)
        t.reshape(-1)[idx] = ans["tfar"][idx]
        mat.reshape(-1)[idx] = np.take(np.asarray(self._materials, np.int32), ans["geomID"][idx])
        # Embree's geometric normal is not unit: times 1 / its length
        ng = np.take(ans["Ng"], idx, axis=0)
        length = np.sqrt(ng[:, 0] * ng[:, 0] + ng[:, 1] * ng[:, 1] + ng[:, 2] * ng[:, 2])
        normal.reshape(-1, 3)[idx] = ng * (np.float32(1.0) / length)[:, None]
        return Hits(t, mat, normal)

    def occluded(self, origins, directions, tfar):
        """(n,) bool: does anything lie on the rays between t = 0 and tfar (units of the direction)?

        origins (n, 3) or (3,), directions (n, 3); tfar a number (inf: the whole ray).
        """
        n = len(directions)
        if self.empty or n == 0:
            return np.zeros(n, bool)
        o, d = self._rays(origins, directions)
        return self.scene.run(o, d, dists=np.full(n, tfar, np.float32), query="OCCLUDED") >= 0


class AssemblyScene(_Scene):
    """The bricks of an assembly in model coordinates; material i = block i.

    blocks: a sequence of duplog.representation.Block.
    """

    def __init__(self, blocks):
        super().__init__()
        self.blocks = tuple(blocks)
        for i, b in enumerate(self.blocks):
            _, tri = brick_mesh(b.kind)
            self.add(block_vertices(b), tri, i)
        if self.blocks:
            pts = np.concatenate([block_vertices(b) for b in self.blocks])
            self.bounds = (pts.min(axis=0), pts.max(axis=0))
        else:
            self.bounds = None

    def corners(self):
        """(8, 3) float64 corners of the bricks' bounding box, model mm; None if no bricks."""
        if self.bounds is None:
            return None
        lo, hi = self.bounds
        return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]]
                         for i in (0, 1) for j in (0, 1) for k in (0, 1)], np.float64)


class EnvironmentScene:
    """The grid surface plate (top at y = 0) and the table (top at y = -PLATE_THICKNESS), world mm.

    Both are flat and horizontal, so rays meet them analytically (much faster
    than ray casting a mesh); the plate's 1.5 mm rim is left out, and nothing
    here occludes anything (flat surfaces under everything else).
    """

    def cast(self, origin, directions):
        """First hits of rays from one origin ((3,) mm) along S + (3,) directions -> Hits."""
        o = np.asarray(origin, np.float32)
        d = directions
        dy = d[..., 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_plate = (np.float32(0.0) - o[1]) / dy
            t_table = (np.float32(-PLATE_THICKNESS) - o[1]) / dy
        xp = o[0] + t_plate * d[..., 0]
        zp = o[2] + t_plate * d[..., 2]
        on_plate = (t_plate > 0) & (np.abs(xp) <= PLATE_HALF) & (np.abs(zp) <= PLATE_HALF)
        xt = o[0] + t_table * d[..., 0]
        zt = o[2] + t_table * d[..., 2]
        on_table = (t_table > 0) & (np.abs(xt) <= TABLE_HALF[0]) & (np.abs(zt) <= TABLE_HALF[1]) \
            & ~on_plate
        t = np.where(on_plate, t_plate, np.where(on_table, t_table, np.float32(np.inf)))
        mat = np.where(on_plate, MAT_PLATE, np.where(on_table, MAT_TABLE, MAT_NONE)).astype(np.int32)
        normal = np.zeros(d.shape, np.float32)
        normal[..., 1] = 1.0
        return Hits(t.astype(np.float32), mat, normal)


def plate_material(points, material):
    """Mark printed grid lines: where ``material`` is MAT_PLATE and the point (S + (3,),
    world mm) lies on the plate's top within GRID_LINE_WIDTH / 2 of a bin line."""
    idx = np.flatnonzero(material == MAT_PLATE)
    if len(idx) == 0:
        return material
    p = np.take(points.reshape(-1, 3), idx, axis=0)
    half = GRID_LINE_WIDTH / 2
    fx = np.abs(p[:, 0] / DX - np.rint(p[:, 0] / DX)) * DX
    fz = np.abs(p[:, 2] / DZ - np.rint(p[:, 2] / DZ)) * DZ
    inside = (np.abs(p[:, 0]) <= N * DX + half) & (np.abs(p[:, 2]) <= N * DZ + half)
    line = (p[:, 1] > -0.5) & inside & ((fx < half) | (fz < half))
    out = material.astype(np.int32).copy()
    out.reshape(-1)[idx[line]] = MAT_LINE
    return out
