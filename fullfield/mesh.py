"""Structured hexahedral meshes of the scenes' sheets (docs/theory.md §6), generated here.

The disc is an O-grid: a square core of n × n cells and four ring blocks of
n × n_r cells between the square and the circle, graded toward the pinned rim
where the boundary layer is; the rectangle is a box of nx × ny cells. Both
are extruded through the thickness in nz layers, z from 0 (bottom, where the
pressure acts) to H. Named levels give the resolutions of the studies; `paper`
has at least the seed's 40,460 elements with 3 through the thickness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from skfem import MeshHex

# level -> (n: cells across the disc's core, n_r: ring cells radially, nz). medium, fine and paper
# refine in the plane by 2 and then 3 (the mesh study's ratios, app/reference_build.py); paper is the
# first multiple of fine with the seed's 40,460 elements: 45,360 (disc), 46,656 (rectangle).
DISC_LEVELS = {"coarse": (4, 3, 2), "medium": (10, 8, 3), "fine": (20, 16, 3), "paper": (60, 48, 3)}
# level -> (cells along 40 mm, cells along 30 mm, nz) for the rectangle; even counts put nodes on y = 0
RECT_LEVELS = {"coarse": (12, 10, 2), "medium": (24, 18, 3), "fine": (48, 36, 3), "paper": (144, 108, 3)}
STUDY_RATIOS = {("medium", "fine"): 2, ("fine", "paper"): 3}  # in-plane refinement between levels
CORE_FRACTION = 0.45  # half side of the core square / radius
RIM_GRADING = 1.5  # ring cell ratio: the outermost radial cell is this much thinner than even spacing


@dataclass(frozen=True)
class SheetMesh:
    """A hexahedral sheet and the sets the solver needs."""

    mesh: MeshHex
    bottom_faces: np.ndarray  # (n_faces, 4) node indices, counter-clockwise seen from +z
    pinned_nodes: np.ndarray  # node indices with u = 0
    thickness_m: float
    layers: int
    level: str

    @property
    def n_elements(self) -> int:
        return self.mesh.t.shape[1]


def _merge(points: np.ndarray, cells: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge coincident block-boundary points (within 1e-9 scale; a KD-tree,
    because rounding coordinates can put two copies of a point in different bins)."""
    pairs = cKDTree(points).query_pairs(1e-9 * scale, output_type="ndarray")
    parent = np.arange(points.shape[0])
    for i, j in pairs:  # block interfaces: each point has at most a few copies
        a, b = parent[i], parent[j]
        while parent[a] != a:
            a = parent[a]
        while parent[b] != b:
            b = parent[b]
        parent[max(a, b)] = min(a, b)
    root = parent.copy()
    for i in range(root.size):
        while root[root[i]] != root[i]:
            root[i] = root[root[i]]
    keep, inverse = np.unique(root, return_inverse=True)
    return points[keep], inverse[cells]


def _graded(n: int, grading: float) -> np.ndarray:
    """n + 1 points in [0, 1], cell sizes shrinking geometrically toward 1."""
    if n == 1 or grading == 1.0:
        return np.linspace(0.0, 1.0, n + 1)
    ratio = grading ** (-1.0 / (n - 1))
    sizes = ratio ** np.arange(n)
    return np.concatenate([[0.0], np.cumsum(sizes) / sizes.sum()])


def _disc_quads(radius: float, n: int, n_r: int) -> tuple[np.ndarray, np.ndarray]:
    """O-grid quads of a disc, counter-clockwise cells."""
    s = CORE_FRACTION * radius
    blocks_p, blocks_t, offset = [], [], 0

    def add_block(P):  # P: (n_i + 1, n_j + 1, 2), cells (i, j) counter-clockwise
        nonlocal offset
        ni, nj = P.shape[0] - 1, P.shape[1] - 1
        idx = np.arange((ni + 1) * (nj + 1)).reshape(ni + 1, nj + 1) + offset
        cells = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
        blocks_p.append(P.reshape(-1, 2))
        blocks_t.append(cells)
        offset += (ni + 1) * (nj + 1)

    t = np.linspace(-1.0, 1.0, n + 1)
    core = np.stack(np.meshgrid(s * t, s * t, indexing="ij"), axis=-1)
    add_block(core)
    radial = _graded(n_r, RIM_GRADING)
    for k in range(4):  # east, north, west, south blocks
        rot = np.array([[np.cos(k * np.pi / 2), -np.sin(k * np.pi / 2)], [np.sin(k * np.pi / 2), np.cos(k * np.pi / 2)]])
        square = np.stack([np.full_like(t, s), s * t], axis=-1)  # east edge of the core
        angle = t * np.pi / 4
        circle = radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        P = (1 - radial)[:, None, None] * square[None] + radial[:, None, None] * circle[None]  # (i: radial, j: along)
        add_block(P @ rot.T)
    points, cells = _merge(np.concatenate(blocks_p), np.concatenate(blocks_t), radius)
    return points, cells


def _rect_quads(length: float, width: float, nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.linspace(-length / 2, length / 2, nx + 1)
    y = np.linspace(-width / 2, width / 2, ny + 1)
    P = np.stack(np.meshgrid(x, y, indexing="ij"), axis=-1).reshape(-1, 2)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    cells = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
    return P, cells


def _extrude(points2: np.ndarray, quads: np.ndarray, thickness: float, nz: int) -> tuple[np.ndarray, np.ndarray]:
    """Hexahedra in scikit-fem's local order (bit-coded x, y, z: 000, 001, 010, 100, 011, 101, 110, 111)."""
    n2 = points2.shape[0]
    z = np.linspace(0.0, thickness, nz + 1)
    points = np.concatenate([np.column_stack([points2, np.full(n2, zk)]) for zk in z])
    q0, q1, q2, q3 = quads.T
    hexes = []
    for k in range(nz):
        lo, hi = k * n2, (k + 1) * n2
        hexes.append(np.stack([q0 + lo, q0 + hi, q3 + lo, q1 + lo, q3 + hi, q1 + hi, q2 + lo, q2 + hi], axis=0))
    return points, np.concatenate(hexes, axis=1)


def sheet_mesh(scene, level: str = "coarse", layers: int | None = None) -> SheetMesh:
    """The mesh of a scene's sheet at a named level (`layers` overrides nz)."""
    g = scene.geometry
    table = DISC_LEVELS if g.shape == "circle" else RECT_LEVELS
    if level not in table:
        raise ValueError(f"mesh level must be one of {', '.join(table)}, got {level!r}")
    a, b, nz = table[level]
    nz = layers or nz
    if g.shape == "circle":
        points2, quads = _disc_quads(g.radius_m, a, b)
        on_support = np.isclose(np.hypot(points2[:, 0], points2[:, 1]), g.radius_m, rtol=1e-9)
    else:
        points2, quads = _rect_quads(2 * g.half_length_m, 2 * g.half_width_m, a, b)
        on_support = np.isclose(np.abs(points2[:, 0]), g.half_length_m, rtol=1e-9)  # the short sides
    points, hexes = _extrude(points2, quads, g.thickness_m, nz)
    n2 = points2.shape[0]
    pinned = np.concatenate([np.nonzero(on_support)[0] + k * n2 for k in range(nz + 1)])
    mesh = MeshHex(np.ascontiguousarray(points.T), np.ascontiguousarray(hexes))
    return SheetMesh(mesh, quads, pinned, g.thickness_m, nz, level)


def mid_surface_columns(sheet: SheetMesh) -> tuple[np.ndarray, np.ndarray, float]:
    """Node indices below and above the mid-plane z = H/2 for each in-plane node,
    and the interpolation weight of the upper one (exact for the trilinear field)."""
    n2 = sheet.mesh.p.shape[1] // (sheet.layers + 1)
    k = sheet.layers // 2
    base = np.arange(n2)
    if sheet.layers % 2 == 0:
        return base + k * n2, base + k * n2, 0.0
    return base + k * n2, base + (k + 1) * n2, 0.5
