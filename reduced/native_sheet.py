"""The sheet rung compiled: reduced.sheet_codegen's C and the shared runtime with its sparse LU.

    model = NativeSheet(load_scene("circle-zones-a"), resolution=20)
    model.steady()          # the relaxed steady state: the sheet's free unknowns x [m, rad-like], as SheetRung's
    model.outputs()         # SHEET_OUTPUT_NAMES (SI) and the pull-in margin

    model = NativeSheet(scene, 8, viscous=True)   # the FMU's model: each element's viscous states
    model.step_response()   # the time protocol (TR-BDF2, as the FMU steps it)
    model.initialize(); model.follow(times, inputs)  # a host's loop, inputs held over each interval

The load path is the runtime's (reduced/runtime/solver.c, cx_initialize): from the
flat sheet, the pressure (as p τ³), then the zones' fields (as √τ E), each step
from the extrapolation of the last states and its length aimed at that
predictor's error; the end state verified stable (the symmetric part of the
tangent positive definite, as reduced/sheet_steady.py checks it) and its pull-in
margin computed. A path that stalls or ends unstable is followed again with
every state verified, which locates the limit point. The library is cached by source_key like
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
from contractile.reduced.sheet import LAYERS, NODE_DOFS, SheetProblem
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
# built for the CPU that runs it (the cache is keyed by it): the LU's group blocks and the element kernels
# vectorized and fused (multiply-add), a third of the steady solve's time (docs/reduced.md)
NATIVE_FLAGS = ("-O3", "-march=native", "-std=c99")


def sheet_structure_of(scene) -> tuple:
    """What the generated C bakes in besides the resolution: the outline's shape and aspect (the mesh, in
    units of L), the fibers, the zones' regions, the field mode, ε0 and κ̄ (law_vector_of). Material,
    L, H, the pressure and the zones' fields are θ and u."""
    g, m = scene.geometry, scene.material
    return (g.shape, g.half_width_m / g.half_length_m, scene.fibers, tuple(z.region for z in scene.zones),
            scene.load.field_mode, m.eps0_F_per_m, m.as_dict().get("kappa_ratio"))


def sheet_source_key(scene, resolution: int, viscous: bool = False) -> str:
    """What decides the generated C, without generating it: the resolution, the viscous states, what
    generate_sheet reads of the scene (its name, geometry, material, fibers, load and zones; the
    defaults of θ and u among them) and code_version."""
    read = (scene.name, scene.geometry, sorted(scene.material_spec.items()), scene.fibers, scene.load, scene.zones)
    return repr(("sheet", resolution, read, code_version()) + (("viscous",) if viscous else ()))


class NativeSheet(CompiledRuntime):
    """The sheet rung of a scene at a resolution, compiled (sparse LU); `viscous`: with the elements'
    viscous states, as the FMU carries them (is_viscous), for the time response (follow)."""

    def __init__(self, scene, resolution: int, rtol: float = 1e-8, viscous: bool = False):
        self.scene, self.resolution, self.rtol, self.viscous = scene, resolution, rtol, viscous
        self.problem = SheetProblem.from_scene(scene, resolution, relaxed=True)
        self.is_position = (self.problem.free % NODE_DOFS) < 3
        key = sheet_source_key(scene, resolution, viscous)
        try:
            library = keyed_library("reduced_sheet", key, self._sources, flags=NATIVE_FLAGS)
        except RuntimeError:  # a compiler that refuses -march=native: the portable build
            library = keyed_library("reduced_sheet", key, self._sources, flags=("-O2", "-std=c99"))
        self._lib = ctypes.CDLL(str(library))
        self._lib.cx_core_size.restype = ctypes.c_size_t
        self._lib.cx_message.restype = ctypes.c_char_p
        self._core = ctypes.create_string_buffer(self._lib.cx_core_size())
        self._length = self.problem.mesh.half_length

    def _sources(self) -> dict[str, str]:
        model = generate_sheet(self.scene, self.resolution, viscous=self.viscous)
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

    def initialize(self, scene=None, rtol: float = 1e-6) -> None:
        """The FMU's start (cx_initialize): the relaxed passive state, then the instant response to the
        scene's fields, at the full parameters (the viscous branch acting)."""
        scene = self.scene if scene is None else scene
        self._check(scene)
        self._call("cx_initialize", self._array(sheet_theta_of(scene)), self._array(sheet_inputs_of(scene)),
                   ctypes.c_double(0.0), ctypes.c_double(rtol))
        self._length = scene.geometry.half_length_m

    def step_response(self, scene=None, samples: int = 300) -> dict:
        """docs/theory.md §6 on the compiled sheet, as NativeModel.step_response: the relaxed passive
        state under the pressure, every zone's fields stepped on at activation_on_s, TR-BDF2 to end_s
        sampled on quantities.response_times; t63/t90 against the relaxed steady state."""
        scene = self.scene if scene is None else scene
        if not self.viscous:
            raise ValueError("this NativeSheet has no viscous states: build it with viscous=True")
        self.steady(scene)
        w_final = self.outputs()["peak_deflection"]
        protocol, u = scene.protocol, sheet_inputs_of(scene)
        passive = np.concatenate([u[:1], np.zeros(len(u) - 1)])
        self._call("cx_initialize", self._array(sheet_theta_of(scene)), self._array(passive),
                   ctypes.c_double(protocol.activation_on_s), ctypes.c_double(1e-6))
        w_before = self.outputs()["peak_deflection"]
        return self._step_from_passive(scene, u, samples, len(SHEET_OUTPUT_NAMES),
                                       SHEET_OUTPUT_NAMES.index("peak_deflection"), w_before, w_final)

    def follow(self, times, inputs) -> tuple[np.ndarray, np.ndarray]:
        """A host's loop from the state there is (cx_follow): inputs row k applied at times[k] and held
        to times[k + 1]; the outputs (SHEET_OUTPUT_NAMES, SI) after each interval, and the margin."""
        times, inputs = np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(inputs, dtype=float)
        y = np.empty((len(times) - 1, len(SHEET_OUTPUT_NAMES)))
        margin = np.empty(len(times) - 1)
        pointer = ctypes.POINTER(ctypes.c_double)
        self._call("cx_follow", ctypes.c_int(len(times)), times.ctypes.data_as(pointer), inputs.ctypes.data_as(pointer),
                   y.ctypes.data_as(pointer), margin.ctypes.data_as(pointer))
        return y, margin

    def state(self) -> np.ndarray:
        """SheetRung's free unknowns [m, 1] of the state there is (its viscous states left out: q())."""
        w = np.empty(self.problem.size + (self.problem.viscous_states if self.viscous else 0))
        self._lib.cx_get_w(self._core, w.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        w = w[:self.problem.size]
        return np.where(self.is_position, w * self._length, w)

    def q(self) -> np.ndarray:
        """The viscous states (elements × LAYERS)."""
        q = np.empty(max(1, self.problem.viscous_states if self.viscous else 0))
        self._lib.cx_get_q(self._core, q.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        return q[:self.problem.viscous_states if self.viscous else 0].reshape(-1, LAYERS)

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
