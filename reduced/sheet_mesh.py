"""Triangle meshes of the sheet's reference mid-plane for the sheet rung (reduced/sheet.py).

Both outlines are built on the quadrant x ≥ 0, y ≥ 0 and mirrored, so the
full mesh is symmetric about both axes and has edges along them (the zones'
x = 0 and y = 0 lines), and a half or quarter of it is the same mesh cut:

- circle: rings ρ_k = R k/N, k = 0 … N, with k + 1 nodes on the quadrant's arc
  of ring k (4k around), the strip between two rings triangulated by walking
  both arcs in angle;
- rectangle: an n_x × n_y grid on the quadrant, each cell split along one
  diagonal (mirrored with the quadrant); n_x is a multiple of 3 and n_y of 2,
  so that the patterns' lines x = ±L/6 and y = ±W/4 (contractile/regions.py)
  are mesh lines and every triangle lies in one region or outside it.

Nodes are numbered by reverse Cuthill–McKee (scipy.sparse.csgraph), which
keeps the stiffness matrix banded for a band solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

KEEP_QUADRANTS = {"full": ((1, 1), (-1, 1), (-1, -1), (1, -1)), "half": ((1, 1), (-1, 1)), "quarter": ((1, 1),)}


@dataclass(frozen=True)
class SheetMesh:
    """Reference nodes X (n, 2) [m], counter-clockwise triangles (m, 3), the supported nodes
    (position and director held), and the nodes on the symmetry lines y = 0 (half, quarter)
    and x = 0 (quarter) where the cut mesh ends."""

    nodes: np.ndarray
    triangles: np.ndarray
    pinned: np.ndarray  # bool per node
    on_x_axis: np.ndarray  # bool per node: y = 0 is a symmetry line of the cut mesh
    on_y_axis: np.ndarray  # bool per node: x = 0 is a symmetry line of the cut mesh
    part: str  # full | half | quarter
    half_length: float
    half_width: float

    @property
    def reference_areas(self) -> np.ndarray:
        a, b, c = (self.nodes[self.triangles[:, i]] for i in range(3))
        return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))

    @property
    def centroids(self) -> np.ndarray:
        return self.nodes[self.triangles].mean(axis=1)

    @property
    def copies(self) -> int:
        """How many copies of this part make the whole sheet."""
        return {"full": 1, "half": 2, "quarter": 4}[self.part]

    def centerline(self) -> np.ndarray:
        """Node indices on y = 0 sorted by x (the centerline of docs/theory.md §7)."""
        on = np.nonzero(np.abs(self.nodes[:, 1]) <= 1e-12 * self.half_length)[0]
        return on[np.argsort(self.nodes[on, 0])]


def _circle_quadrant(rings: int) -> tuple[np.ndarray, np.ndarray]:
    points, index, triangles = [(0.0, 0.0)], {(0, 0): 0}, []
    for k in range(1, rings + 1):
        for j in range(k + 1):
            index[(k, j)] = len(points)
            t = 0.5 * np.pi * j / k
            points.append((k / rings * np.cos(t), k / rings * np.sin(t)))
    for k in range(1, rings + 1):
        inner = k - 1  # intervals on the inner arc
        i = j = 0
        while i < inner or j < k:
            outer_next = (j + 1) / k if j < k else np.inf
            inner_next = (i + 1) / inner if i < inner else np.inf
            if outer_next <= inner_next:
                triangles.append((index[(inner, i)] if inner else 0, index[(k, j)], index[(k, j + 1)]))
                j += 1
            else:
                triangles.append((index[(inner, i)], index[(k, j)], index[(inner, i + 1)]))
                i += 1
    return np.array(points), np.array(triangles)


def _rectangle_quadrant(nx: int, ny: int, aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """The unit quadrant [0, 1] × [0, aspect] (aspect = W/L), nx × ny cells."""
    xs, ys = np.linspace(0, 1, nx + 1), np.linspace(0, aspect, ny + 1)
    points = np.array([(x, y) for y in ys for x in xs])
    triangles = []
    for j in range(ny):
        for i in range(nx):
            a, b = j * (nx + 1) + i, j * (nx + 1) + i + 1
            c, d = b + nx + 1, a + nx + 1
            triangles += [(a, b, c), (a, c, d)]
    return points, np.array(triangles)


def _mirror(points: np.ndarray, triangles: np.ndarray, quadrants) -> tuple[np.ndarray, np.ndarray]:
    """The quadrant mirrored into `quadrants` (sign pairs), shared nodes merged, triangles counter-clockwise."""
    all_points, all_triangles, lookup = [], [], {}
    for sx, sy in quadrants:
        local = []
        for p in points * (sx, sy):
            key = (round(p[0] * 1e9), round(p[1] * 1e9))
            if key not in lookup:
                lookup[key] = len(all_points)
                all_points.append(p)
            local.append(lookup[key])
        local = np.array(local)
        tri = local[triangles]
        if sx * sy < 0:
            tri = tri[:, [0, 2, 1]]
        all_triangles.append(tri)
    return np.array(all_points), np.concatenate(all_triangles)


def _renumbered(points, triangles):
    """Reverse Cuthill–McKee order of the nodes (a narrow band)."""
    n = len(points)
    rows = np.repeat(triangles, 3, axis=1).ravel()
    cols = np.tile(triangles, (1, 3)).ravel()
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
    order = reverse_cuthill_mckee(graph, symmetric_mode=True)
    new_of_old = np.empty(n, dtype=int)
    new_of_old[order] = np.arange(n)
    return points[order], new_of_old[triangles]


def _finish(points, triangles, pinned_rule, part, half_length, half_width) -> SheetMesh:
    a, b, c = (points[triangles[:, i]] for i in range(3))
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    triangles = np.where(area[:, None] < 0, triangles[:, [0, 2, 1]], triangles)
    points, triangles = _renumbered(points, triangles)
    tol = 1e-12 * half_length
    return SheetMesh(points, triangles, pinned_rule(points),
                     (np.abs(points[:, 1]) <= tol) & (part != "full"), (np.abs(points[:, 0]) <= tol) & (part == "quarter"),
                     part, half_length, half_width)


def circle_mesh(radius: float, rings: int, part: str = "full") -> SheetMesh:
    """The disc of `radius` with `rings` rings; the rim r = R pinned."""
    points, triangles = _circle_quadrant(rings)
    points, triangles = _mirror(points, triangles, KEEP_QUADRANTS[part])
    return _finish(points * radius, triangles, lambda X: np.hypot(X[:, 0], X[:, 1]) >= radius * (1 - 1e-9),
                   part, radius, radius)


def rectangle_mesh(length: float, width: float, cells_x: int, cells_y: int, part: str = "full") -> SheetMesh:
    """The rectangle L × W, cells_x × cells_y cells per quadrant; the short sides x = ±L/2 pinned."""
    if cells_x % 3 or cells_y % 2:
        raise ValueError(f"the rectangle's quadrant needs cells_x a multiple of 3 and cells_y of 2 (the patterns' "
                         f"lines), got {cells_x} × {cells_y}")
    points, triangles = _rectangle_quadrant(cells_x, cells_y, width / length)
    points, triangles = _mirror(points, triangles, KEEP_QUADRANTS[part])
    half = length / 2
    return _finish(points * half, triangles, lambda X: np.abs(X[:, 0]) >= half * (1 - 1e-9), part, half, width / 2)
