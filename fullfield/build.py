"""The discretisation named by a mesh level: `coarse` … `paper` are 3D hexahedra,
`axi-coarse` … `axi-paper` the axisymmetric solid (axisymmetric scenes only)."""

from __future__ import annotations

from contractile.fullfield.axisym import AXI_LEVELS, AxisymmetricSheet, axisymmetric_mesh
from contractile.fullfield.mesh import DISC_LEVELS, RECT_LEVELS, sheet_mesh
from contractile.fullfield.model import SolidSheet
from contractile.fullfield.sheet import SheetModel


def mesh_levels(scene) -> tuple[str, ...]:
    levels = tuple(DISC_LEVELS if scene.geometry.shape == "circle" else RECT_LEVELS)
    return levels + (tuple(AXI_LEVELS) if scene.is_axisymmetric else ())


def coarser_level(scene, level: str) -> str | None:
    """The level before `level` in its family (3D or axisymmetric), None for the coarsest."""
    family = list(AXI_LEVELS if level in AXI_LEVELS else DISC_LEVELS if scene.geometry.shape == "circle" else RECT_LEVELS)
    k = family.index(level)
    return family[k - 1] if k > 0 else None


def make_model(scene, level: str, relaxed: bool) -> SheetModel:
    if level not in mesh_levels(scene):
        raise ValueError(f"--mesh {level!r} does not serve scene {scene.name!r}; choose one of {', '.join(mesh_levels(scene))}")
    if level in AXI_LEVELS:
        return AxisymmetricSheet(scene, axisymmetric_mesh(scene, level), relaxed)
    return SolidSheet(scene, sheet_mesh(scene, level), relaxed)
