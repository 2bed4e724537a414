"""ParaView files of the full-field state (meshio VTU), written atomically.

Point data: displacement [m] (use "Warp By Vector"). Cell data, averaged over
each element's quadrature points: Cauchy stress [Pa] (9 components, row-major),
current fiber direction (unit), fiber stretch |F̄ a0| and thickness stretch.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from contractile.results import write_file_atomic
from fullfield.model import NORMAL, SolidSheet
from fullfield.post import stress_kernel

# scikit-fem's bit-coded hex order (000, 001, 010, 100, 011, 101, 110, 111) -> VTK's
SKFEM_TO_VTK_HEX = [0, 3, 6, 2, 1, 5, 7, 4]


def cell_fields(model: SolidSheet, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> dict:
    F, J, Jbar = model.kinematics(u.reshape(-1))
    Fb = (Jbar[:, None] / J)[..., None, None] ** (1 / 3) * F
    n = model.n_el * model.n_qp
    sigma = stress_kernel()(Fb.reshape(n, 9), model.a0.reshape(n, 3), NORMAL, q.reshape(n),
                            field_scale * model.matrix_field.reshape(n), field_scale * model.fiber_field.reshape(n),
                            model.params)[2].reshape(model.n_el, model.n_qp, 9)
    a = np.einsum("eqiI,eqI->eqi", Fb, model.a0)
    stretch = np.linalg.norm(a, axis=2)
    direction = np.divide(a, stretch[..., None], out=np.zeros_like(a), where=stretch[..., None] > 0)
    area = np.linalg.norm(np.einsum("eqIi,I->eqi", np.linalg.inv(Fb), NORMAL) * np.linalg.det(Fb)[..., None], axis=2)
    return {
        "cauchy_stress_Pa": sigma.mean(axis=1),
        "fiber_direction": direction.mean(axis=1),
        "fiber_stretch": stretch.mean(axis=1),
        "thickness_stretch": (np.linalg.det(Fb) / area).mean(axis=1),
    }


def write_vtu(path: Path, model: SolidSheet, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> Path:
    """One state (a steady run)."""
    cells = model.sheet.mesh.t.T[:, SKFEM_TO_VTK_HEX]
    mesh = meshio.Mesh(
        model.X, [("hexahedron", cells)], point_data={"displacement_m": u.reshape(-1, 3)},
        cell_data={k: [v] for k, v in cell_fields(model, u, q, field_scale).items()},
    )
    return write_file_atomic(path, mesh.write)


def write_xdmf_series(path: Path, model: SolidSheet, snapshots) -> Path:
    """A time series (a transient run): snapshots of (t [s], u nodal, q), XML data inline."""
    cells = [("hexahedron", model.sheet.mesh.t.T[:, SKFEM_TO_VTK_HEX])]

    def write(tmp):
        with meshio.xdmf.TimeSeriesWriter(tmp, data_format="XML") as writer:
            writer.write_points_cells(model.X, cells)
            for t, u, q in snapshots:
                writer.write_data(t, point_data={"displacement_m": u.reshape(-1, 3)},
                                  cell_data={k: [v] for k, v in cell_fields(model, u, q).items()})

    return write_file_atomic(path, write)
