"""The sheet rung compiled: reduced.sheet_codegen's C and the shared runtime with its sparse LU.

    model = NativeSheet(load_scene("circle-zones-a"), resolution=20)
    model.steady()          # the relaxed steady state: the sheet's free unknowns x [m, rad-like], as SheetRung's
    model.outputs()         # peak deflection, volume, smallest principal stress (SI) and the pull-in margin

The load path is the runtime's (reduced/runtime/solver.c, cx_initialize): from the
flat sheet at 1e-3 of the pressure (full Newton), the pressure, then the zones'
fields, each linear in the load with steps halved on failure and every state's
stability verified (the symmetric part of the tangent positive definite, as
reduced/sheet_steady.py checks it). The library is cached by source_key like
NativeModel's; the parameters (material, L, H) and the inputs (pressure, each
zone's fields) stay inputs of it.
"""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path

import numpy as np

from contractile.kernels import keyed_library
from contractile.reduced.codegen import RUNTIME
from contractile.reduced.native import CompiledRuntime, code_version
from contractile.reduced.sheet import NODE_DOFS, SheetProblem
from contractile.reduced.sheet_codegen import (
    HALF_LENGTH,
    SHEET_OUTPUT_NAMES,
    SHEET_PARAMETERS,
    generate_sheet,
    sheet_inputs_of,
    sheet_theta_of,
    write_sheet_sources,
)

FNEQ = [p.name for p in SHEET_PARAMETERS].index("mu_fneq_ratio")
RUNTIME_FILES = ("solver.c", "solver.h", "cx_model.h", "sparse.c", "sparse.h")


def sheet_structure_of(scene) -> tuple:
    """What the generated C bakes in besides the resolution: the outline's shape and aspect (the mesh, in
    units of L), the fibers, the zones' regions, the field mode, ε0 and κ̄ (law_vector_of). Material,
    L, H, the pressure and the zones' fields are θ and u."""
    g, m = scene.geometry, scene.material
    return (g.shape, g.half_width_m / g.half_length_m, scene.fibers, tuple(z.region for z in scene.zones),
            scene.load.field_mode, m.eps0_F_per_m, m.as_dict().get("kappa_ratio"))


def sheet_source_key(scene, resolution: int) -> str:
    """What decides the generated C, without generating it: the resolution, what generate_sheet reads of
    the scene (its name, geometry, material, fibers, load and zones; the defaults of θ and u among
    them) and code_version."""
    read = (scene.name, scene.geometry, sorted(scene.material_spec.items()), scene.fibers, scene.load, scene.zones)
    return repr(("sheet", resolution, read, code_version()))


class NativeSheet(CompiledRuntime):
    """The sheet rung of a scene at a resolution, compiled (sparse LU)."""

    def __init__(self, scene, resolution: int, rtol: float = 1e-8):
        self.scene, self.resolution, self.rtol = scene, resolution, rtol
        self.problem = SheetProblem.from_scene(scene, resolution, relaxed=True)
        self.is_position = (self.problem.free % NODE_DOFS) < 3
        library = keyed_library("reduced_sheet", sheet_source_key(scene, resolution), self._sources,
                                flags=("-O2", "-std=c99"))
        self._lib = ctypes.CDLL(str(library))
        self._lib.cx_core_size.restype = ctypes.c_size_t
        self._lib.cx_message.restype = ctypes.c_char_p
        self._core = ctypes.create_string_buffer(self._lib.cx_core_size())
        self._length = self.problem.mesh.half_length

    def _sources(self) -> dict[str, str]:
        model = generate_sheet(self.scene, self.resolution)
        if not np.array_equal(model.problem.free, self.problem.free):
            raise RuntimeError("the generated sheet is laid out otherwise than NativeSheet reads it")
        with tempfile.TemporaryDirectory() as tmp:
            files = {name: Path(tmp, name).read_text() for name in write_sheet_sources(model, tmp)}
        return files | {name: (RUNTIME / name).read_text() for name in RUNTIME_FILES}

    def problem_for(self, scene) -> SheetProblem:
        """The SheetProblem of a scene of this model's structure (its own geometry, material and loads)."""
        self._check(scene)
        return SheetProblem.from_scene(scene, self.resolution, relaxed=True)

    def _check(self, scene) -> None:
        if sheet_structure_of(scene) != sheet_structure_of(self.scene):
            raise ValueError(f"scene {scene.name!r} has another structure (outline, fibers, zones, field mode, ε0) "
                             f"than {self.scene.name!r}, for which this sheet was compiled: build a NativeSheet for it")

    def steady(self, scene=None) -> np.ndarray:
        """The relaxed steady state under the scene's loads (μ̄_fneq = 0): SheetRung's free unknowns."""
        scene = self.scene if scene is None else scene
        self._check(scene)
        theta, u = sheet_theta_of(scene), sheet_inputs_of(scene)
        for value, parameter in zip(theta, SHEET_PARAMETERS):
            if not parameter.minimum <= value <= parameter.maximum:
                raise ValueError(f"{parameter.name} = {value:g} {parameter.unit} is outside the compiled model's range")
        theta[FNEQ] = 0.0
        self._call("cx_initialize", self._array(theta), self._array(u), ctypes.c_double(0.0),
                   ctypes.c_double(self.rtol))
        self._length = float(theta[SHEET_PARAMETERS.index(HALF_LENGTH)])
        return self.state()

    def state(self) -> np.ndarray:
        w = np.empty(self.problem.size)
        self._lib.cx_get_w(self._core, w.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return np.where(self.is_position, w * self._length, w)

    def outputs(self) -> dict:
        y, margin = (ctypes.c_double * len(SHEET_OUTPUT_NAMES))(), ctypes.c_double()
        self._call("cx_outputs", y)
        self._call("cx_margin", ctypes.byref(margin))
        return {**dict(zip(SHEET_OUTPUT_NAMES, y)), "pullin_margin": margin.value}

    def counters(self) -> dict:
        counts = (ctypes.c_long * 7)()
        self._lib.cx_counters(self._core, counts)
        return dict(zip(("steps", "rejected", "factorizations", "residuals", "stability_checks", "margin_iterations",
                         "jacobians"), counts))
