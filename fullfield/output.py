"""ParaView files of the full-field state (meshio VTU / XDMF), written atomically.

Point data: displacement [m] (use "Warp By Vector"). Cell data, averaged over
each element's quadrature points: Cauchy stress [Pa] (9 components, row-major),
current fiber direction (unit), fiber stretch |F̄ a0| and thickness stretch.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from contractile.fullfield.axisym import AxisymmetricSheet
from contractile.fullfield.model import NORMAL
from contractile.fullfield.post import stress_kernel
from contractile.fullfield.sheet import SheetModel
from contractile.results import write_file_atomic

# scikit-fem's bit-coded hex order (000, 001, 010, 100, 011, 101, 110, 111) -> VTK's
SKFEM_TO_VTK_HEX = [0, 3, 6, 2, 1, 5, 7, 4]


def _fbar_and_loads(model: SheetModel, u):
    """F̄ (e, q, 3, 3) and per-point a0 (e, q, 3), matrix and fiber fields (e, q)."""
    shape = (model.n_el, model.n_qp)
    if isinstance(model, AxisymmetricSheet):
        Fb = model.fbar(u)[0]
        return Fb, np.broadcast_to(model.a0, shape + (3,)), np.full(shape, model.matrix_field), np.full(shape, model.fiber_field)
    F, J, Jbar = model.kinematics(u.reshape(-1))
    return (Jbar[:, None] / J)[..., None, None] ** (1 / 3) * F, model.a0, model.matrix_field, model.fiber_field


def cell_fields(model: SheetModel, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> dict:
    """Element averages; for the axisymmetric model in cylindrical (r, θ, z) components."""
    Fb, a0, Em, Ef = _fbar_and_loads(model, u)
    n = model.n_el * model.n_qp
    sigma = stress_kernel()(Fb.reshape(n, 9), a0.reshape(n, 3), NORMAL, q.reshape(n), field_scale * Em.reshape(n),
                            field_scale * Ef.reshape(n), model.params)[2].reshape(model.n_el, model.n_qp, 9)
    a = np.einsum("eqiI,eqI->eqi", Fb, a0)
    stretch = np.linalg.norm(a, axis=2)
    direction = np.divide(a, stretch[..., None], out=np.zeros_like(a), where=stretch[..., None] > 0)
    area = np.linalg.norm(np.einsum("eqIi,I->eqi", np.linalg.inv(Fb), NORMAL) * np.linalg.det(Fb)[..., None], axis=2)
    return {
        "cauchy_stress_Pa": sigma.mean(axis=1),
        "fiber_direction": direction.mean(axis=1),
        "fiber_stretch": stretch.mean(axis=1),
        "thickness_stretch": (np.linalg.det(Fb) / area).mean(axis=1),
    }


def _cells_and_points(model: SheetModel):
    """VTK cells and points; the axisymmetric model is drawn in its (R, Z) plane as x, y."""
    if isinstance(model, AxisymmetricSheet):
        return [("quad", model.sheet.mesh.t.T)], np.column_stack([model.X, np.zeros(model.n_nodes)])
    return [("hexahedron", model.sheet.mesh.t.T[:, SKFEM_TO_VTK_HEX])], model.X


def _point_data(model: SheetModel, u: np.ndarray) -> dict:
    u = u.reshape(-1, 3)
    if isinstance(model, AxisymmetricSheet):
        return {"displacement_m": np.column_stack([u[:, :2], np.zeros(len(u))]), "twist_deg": np.degrees(u[:, 2])}
    return {"displacement_m": u}


def write_vtu(path: Path, model: SheetModel, u: np.ndarray, q: np.ndarray, field_scale: float = 1.0) -> Path:
    """One state (a steady run)."""
    cells, points = _cells_and_points(model)
    mesh = meshio.Mesh(points, cells, point_data=_point_data(model, u),
                       cell_data={k: [v] for k, v in cell_fields(model, u, q, field_scale).items()})
    return write_file_atomic(path, mesh.write)


def write_xdmf_series(path: Path, model: SheetModel, snapshots) -> Path:
    """A time series (a transient run): snapshots of (t [s], u nodal, q), XML data inline."""
    cells, points = _cells_and_points(model)

    def write(tmp):
        with meshio.xdmf.TimeSeriesWriter(tmp, data_format="XML") as writer:
            writer.write_points_cells(points, cells)
            for t, u, q in snapshots:
                writer.write_data(t, point_data=_point_data(model, u),
                                  cell_data={k: [v] for k, v in cell_fields(model, u, q).items()})

    return write_file_atomic(path, write)
