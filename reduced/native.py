"""The reduced model compiled to C, for steady solves and time responses at C speed.

reduced.codegen generates a rung's C with CasADi (stage residual, Jacobian,
rate, outputs) and reduced/runtime/solver.c solves it: the load path from
Hencky's paraboloid with its stability verified along the way, then TR-BDF2
with error control. It is the code the FMU carries, without the FMI layers,
compiled once per scene structure (structure_of) and cached like the law's
kernels (contractile.kernels); geometry, material, loads and a spiral's angle
stay inputs. The cache finds the library by source_key, without generating the
C (or building the CasADi rung): those are made only when it must be compiled.

    model = NativeModel(load_scene("circle-spiral45-fiber12"), nodes=40, rung="membrane")
    model.steady()              # the relaxed steady outputs (SI)
    model.step_response()       # docs/theory.md §6 protocol: t63_s, t90_s, instant_fraction, the curve
    model.steady(other_scene)   # same structure, other geometry, material or loads
    model.steady(other, warm=True)  # continued from the last steady state (a host's own loop of cases)
    model.follow(t, u)          # a host's loop: inputs sampled (or a function of t), held over each interval
    model.state()               # the state reached, as reduced.membrane's unknowns (x [m], q)

The numbers are those of the CasADi model (reduced.dae) to the tolerance
(tests/test_reduced_native.py); a limit point on the way raises NativeLimit
with the runtime's message (the last stable load).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi
import numpy as np

import contractile
from contractile import inputs, quantities
from contractile.kernels import keyed_library
from contractile.reduced.codegen import (
    PARAMETERS,
    RUNTIME,
    check_generatable,
    generate,
    inputs_of,
    parameters_of,
    theta_of,
    write_sources,
)
from contractile.reduced.ladder import (
    DEFAULT_RUNG,
    INPUT_NAMES,
    OUTPUT_KEYS,
    OUTPUT_NAMES,
    rung_for,
)

FNEQ = [p.name for p in PARAMETERS].index("mu_fneq_ratio")  # μ̄_fneq in θ: 0 is the fully relaxed state
RADIUS = next(p for p in PARAMETERS if p.name == "radius")


class NativeLimit(RuntimeError):
    """The runtime met a limit point (pull-in, snap-through) or lost the equilibrium; the message says where."""


def structure_of(scene) -> tuple:
    """What the generated C bakes in (ε0 too, reduced.codegen.law_vector_of): everything else
    (geometry, material, loads, a spiral's angle) is θ or u."""
    f, m = scene.fibers, scene.material
    return (f.architecture, scene.load.field_mode, m.has_viscous_branch and f.architecture != "isotropic", m.eps0_F_per_m)


@functools.cache
def code_version() -> str:
    """A digest of what builds the generated C besides the scene: the core package's and reduced's
    modules, the C runtime, CasADi's and numpy's versions."""
    digest = hashlib.sha256(f"casadi {casadi.__version__} numpy {np.__version__}".encode())
    here = Path(__file__).parent
    for path in sorted([*Path(contractile.__file__).parent.glob("*.py"), *here.glob("*.py"), *RUNTIME.glob("*")]):
        digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()


def source_key(scene, nodes: int, rung: str, families: int) -> str:
    """What decides the generated C of NativeModel, without generating it: the rung, its size and
    families, what reduced.codegen.generate reads of the scene (its name, geometry, material, fibers,
    load and zones; not its protocol), and code_version (a change of what generate reads changes it)."""
    read = (scene.name, scene.geometry, sorted(scene.material_spec.items()), scene.fibers, scene.load, scene.zones)
    return repr((rung, nodes, families, read, code_version()))


@dataclass(frozen=True)
class Start:
    """A state of the runtime kept to continue from (NativeModel.relaxed_start): its bytes, the radius
    its lengths are scaled by, and the counts that reached it."""
    core: bytes
    radius: float
    counts: dict


class CompiledRuntime:
    """A loaded runtime library (`_lib`) and its cx_core (`_core`): the calls that return a status,
    which raise NativeLimit with the runtime's message, and C arrays of doubles."""

    def _call(self, name: str, *args) -> None:
        if getattr(self._lib, name)(self._core, *args) != 0:
            raise NativeLimit(self._lib.cx_message(self._core).decode())

    @staticmethod
    def _array(values) -> ctypes.Array:
        values = np.ascontiguousarray(values, dtype=float)
        return (ctypes.c_double * len(values))(*values)

    def _step_from_passive(self, scene, u, samples: int, outputs: int, peak: int, w_before: float,
                           w_final: float) -> dict:
        """From the relaxed passive state the core holds: the inputs u stepped on (cx_equilibrate), then
        the outputs (`outputs` per row, the peak at `peak`) sampled on quantities.response_times; the
        record of docs/theory.md §6 and its step-response measures against w_final."""
        protocol = scene.protocol
        self._call("cx_equilibrate", self._array(u))
        times = quantities.response_times(protocol.activation_on_s, protocol.end_s, scene.material.eta_bar_s, samples)
        y = np.empty((len(times), outputs))
        self._call("cx_sample", ctypes.c_int(len(times)), times.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                   y.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        peaks = y[:, peak]
        metrics = quantities.step_response(times, peaks, protocol.activation_on_s, w_before, w_final)
        return {"t_s": [0.0, protocol.activation_on_s, *times], "peak_m": [w_before, w_before, *peaks],
                "metrics": {**metrics, "final_relaxed_peak_deflection_m": w_final}}


class NativeModel(CompiledRuntime):
    """A rung (reduced.ladder) of an axisymmetric scene's structure, compiled."""

    def __init__(self, scene, nodes: int = 40, rung: str = DEFAULT_RUNG, rtol: float = 1e-6, families: int = 1):
        self.scene, self.nodes, self.rung, self.rtol, self.families = scene, nodes, rung, rtol, families
        check_generatable(scene, families)
        # what the runtime's state means, as generate() lays it out (checked against it when compiling)
        self.layout = rung_for(rung, nodes, scene.fibers.architecture == "spiral", families=families).layout
        self.viscous = scene.material.has_viscous_branch and scene.fibers.architecture != "isotropic"
        self.order = self.layout.stage_order(self.viscous)  # stage unknown k is natural unknown order[k]
        self.n_w, self.parameters = len(self.order), parameters_of(scene, angle_parameter=True)
        library = keyed_library(f"reduced_{rung}", source_key(scene, nodes, rung, families), lambda: self._sources(),
                                flags=("-O2", "-std=c99"))
        self._lib = ctypes.CDLL(str(library))
        self._lib.cx_core_size.restype = ctypes.c_size_t
        self._lib.cx_message.restype = ctypes.c_char_p
        self._core = ctypes.create_string_buffer(self._lib.cx_core_size())
        self._radius = scene.geometry.radius_m  # of the scene the state was reached for
        self._relaxed = False  # the state is a steady() one: steady(warm=True) may continue from it
        self._base = {}  # the counts of the state a steady(start=...) continued from (counters() leaves them out)

    def _sources(self) -> dict[str, str]:
        """The generated C (reduced.codegen) and the runtime's, to compile."""
        model = generate(self.scene, self.nodes, self.rung, self.families, angle_parameter=True)
        if not np.array_equal(model.order, self.order) or model.parameters != self.parameters:
            raise RuntimeError(f"the generated {self.rung} is laid out otherwise than NativeModel reads it")
        with tempfile.TemporaryDirectory() as tmp:
            files = {name: Path(tmp, name).read_text() for name in write_sources(model, tmp)}
        return files | {name: (RUNTIME / name).read_text() for name in ("solver.c", "solver.h", "cx_model.h")}

    def _check(self, scene):
        if structure_of(scene) != structure_of(self.scene):
            raise ValueError(f"scene {scene.name!r} has another structure (fibers, field mode, viscous branch, ε0) than "
                             f"{self.scene.name!r}, for which this model was compiled: build a NativeModel for it")

    def _check_theta(self, theta) -> None:
        for value, parameter in zip(theta, self.parameters):
            if not parameter.minimum <= value <= parameter.maximum:  # NaN fails too
                raise ValueError(f"{parameter.name} = {float(value):g} {parameter.unit} is outside the compiled model's range "
                                 f"[{parameter.minimum:g}, {parameter.maximum:g}]")

    def _initialize(self, theta, u, t: float = 0.0) -> None:
        self._relaxed, self._base = False, {}  # the state is no longer a steady() one; the runtime counts from 0
        self._check_theta(theta)
        self._check_inputs(u)
        self._call("cx_initialize", self._array(theta), self._array(u), ctypes.c_double(t), ctypes.c_double(self.rtol))
        self._radius = float(theta[PARAMETERS.index(RADIUS)])

    def _check_inputs(self, u) -> None:
        """contractile.inputs' rules, the same as the CLI's and the FMU's."""
        problem = inputs.pressure_problem(float(u[0]), self.rung)
        if problem:
            raise ValueError(f"pressure = {float(u[0]):g} Pa {problem}")
        for name, value in zip(INPUT_NAMES[1:], u[1:]):
            problem = inputs.field_problem(float(value))
            if problem:
                raise ValueError(f"{name} = {float(value):g} V/m {problem}")

    def follow(self, t_s, u, scene=None) -> dict:
        """A host's loop at C speed: the inputs u[k] (pressure [Pa], matrix field, fiber field
        [V/m], the columns of reduced.ladder.INPUT_NAMES) applied at t_s[k] and held until
        t_s[k + 1], as an FMU's co-simulation holds them over a communication step. u: an
        array of len(t_s) rows, or a function of t giving one row (a controller's law of time).
        The state starts as the FMU's: relaxed under u[0]'s pressure, then u[0] applied at
        t_s[0]. Returns t_s[1:] and the outputs after each interval [SI], the margin among them."""
        scene = self.scene if scene is None else scene
        self._check(scene)
        t_s = np.ascontiguousarray(t_s, dtype=float)
        if t_s.ndim != 1 or len(t_s) < 2 or not np.all(np.diff(t_s) > 0):
            raise ValueError("t_s must hold at least two increasing times")
        rows = np.array([u(t) for t in t_s], dtype=float) if callable(u) else np.array(u, dtype=float)
        if rows.shape != (len(t_s), len(INPUT_NAMES)):
            raise ValueError(f"u must give {len(INPUT_NAMES)} inputs ({', '.join(INPUT_NAMES)}) at each of the "
                             f"{len(t_s)} times, got shape {rows.shape}")
        for row in rows:
            self._check_inputs(row)
        rows = np.ascontiguousarray(rows)
        self._initialize(theta_of(scene, self.parameters), rows[0], float(t_s[0]))
        y, margin = np.empty((len(t_s) - 1, len(OUTPUT_KEYS))), np.empty(len(t_s) - 1)
        pointer = ctypes.POINTER(ctypes.c_double)
        self._call("cx_follow", ctypes.c_int(len(t_s)), t_s.ctypes.data_as(pointer), rows.ctypes.data_as(pointer),
                   y.ctypes.data_as(pointer), margin.ctypes.data_as(pointer))
        return {"t_s": t_s[1:], **{key: y[:, k] for k, key in enumerate(OUTPUT_KEYS)}, "pullin_margin": margin}

    def outputs(self) -> dict:
        """The outputs at the current state [SI] and the pull-in margin (the FMU's, docs/fmu.md)."""
        y, margin = (ctypes.c_double * len(OUTPUT_KEYS))(), ctypes.c_double()
        self._call("cx_outputs", y)
        self._call("cx_margin", ctypes.byref(margin))
        return {**dict(zip(OUTPUT_KEYS, y)), "pullin_margin": margin.value}

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The current state as the rung's unknowns (reduced.ladder: layout order, lengths in m)
        and its viscous states q (zeros without a viscous branch): what reduced.run.state_quantities reads."""
        w = np.empty(self.n_w)
        self._lib.cx_get_w(self._core, w.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        natural = np.empty(self.n_w)
        natural[self.order] = w
        size = self.layout.size
        x = np.where(self.layout.is_position, natural[:size] * self._radius, natural[:size])
        q = natural[size:] if self.viscous else np.zeros(self.layout.viscous_states)
        return x, q

    def counters(self) -> dict:
        """The runtime's counts since the last solve began (a steady(start=...) counts from its start)."""
        counts = (ctypes.c_long * 7)()
        self._lib.cx_counters(self._core, counts)
        return {name: count - self._base.get(name, 0) for name, count in
                zip(("steps", "rejected", "factorizations", "residuals", "stability_checks", "margin_iterations",
                     "jacobians"), counts)}

    def relaxed_start(self, scene=None) -> Start:
        """The relaxed steady state of `scene` (the model's own by default) from the cold start, kept:
        steady(other, start=it) continues from it, bit for bit the same however often it is used."""
        self.steady(scene)
        return Start(ctypes.string_at(self._core, ctypes.sizeof(self._core)), self._radius, self.counters())

    def steady(self, scene=None, warm: bool = False, start: Start | None = None) -> dict:
        """The fully relaxed steady state under the scene's loads: the viscous branch carries no
        stress (μ̄_fneq = 0), the load path from the closed-form guess, every step stable.
        start (relaxed_start): continue from that state instead, as warm does from the last one; the
        numbers then depend on the start alone, not on what the model solved before.
        warm: where the last call was steady() too, continue from its state instead (parameters
        and loads moved together, every step stable: a host's next case); a limit point on
        that way starts the load path afresh. The numbers then depend on the state it starts from
        (to the 1e-8 of tests/test_reduced_native.py), so a sweep does not use it (docs/sweep.md)."""
        scene = self.scene if scene is None else scene
        self._check(scene)
        theta, u = theta_of(scene, self.parameters), inputs_of(scene)
        theta[FNEQ] = 0.0
        if start is not None:
            ctypes.memmove(self._core, start.core, len(start.core))
            self._radius, self._relaxed, self._base, warm = start.radius, True, start.counts, True
        if warm and self._relaxed:
            self._check_theta(theta)
            self._check_inputs(u)
            try:
                self._call("cx_move", self._array(theta), self._array(u))
            except NativeLimit:  # the state is left as it was: the load path from its start instead
                self._initialize(theta, u)
            else:
                self._radius = float(theta[PARAMETERS.index(RADIUS)])
            return self.outputs()
        self._initialize(theta, u)
        self._relaxed = True
        return self.outputs()

    def step_response(self, scene=None, samples: int = 300) -> dict:
        """docs/theory.md §6: relaxed passive under the pressure, the field step at activation_on_s,
        TR-BDF2 to end_s sampled on quantities.response_times (`samples` intervals); t63/t90
        against the relaxed steady state.
        Each sample ends a step; docs/reduced.md measures what 300 samples (10 ms) cost in t90."""
        scene = self.scene if scene is None else scene
        self._check(scene)
        if not self.viscous:
            raise ValueError("the scene has no viscous branch: its response is instantaneous (use steady)")
        protocol, theta, u = scene.protocol, theta_of(scene, self.parameters), inputs_of(scene)
        w_final = self.steady(scene)["peak_deflection_m"]
        self._initialize(theta, [u[0], 0.0, 0.0], protocol.activation_on_s)
        w_before = self.outputs()["peak_deflection_m"]
        return self._step_from_passive(scene, u, samples, len(OUTPUT_KEYS), OUTPUT_NAMES.index("peak_deflection"),
                                       w_before, w_final)
