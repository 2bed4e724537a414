"""Load paths of the full field, and the relaxed steady state of a scene.

As the protocol of docs/theory.md §6 does, the steady state is reached by first
inflating the sheet to the bias pressure with no field, then switching the
zone fields on at full pressure. A field stage follows τ with fields √τ·E,
so the field stresses (∝ E²) grow linearly in τ. In the steady state the
viscous branch is fully relaxed (μ_fneq passed as 0, docs/model.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from contractile.continuation import Converged, PathStats, continuation, secant
from contractile.fullfield.axisym import AXI_LEVELS, AxisymmetricSheet
from contractile.fullfield.build import coarser_level, make_model
from contractile.fullfield.model import SolidSheet
from contractile.fullfield.post import peak_deflection
from contractile.fullfield.sequence import smooth, transfer
from contractile.fullfield.solver import NewtonFailure, newton
from contractile.quantities import hencky_centre_deflection
from contractile.scene import BIAS_PRESSURE_PA

MAX_MOVE_FRACTION = 0.05  # Newton step cap, fraction of the half size (fullfield/solver.py)
# The constants below are chosen by the measurements in docs/fullfield.md.
# The first pressure step from flat (from Hencky's guess): 5 % of the load; larger first
# steps fail and are halved.
FIRST_PRESSURE_STEP = 0.05
# Gauss–Newton moves of an interpolated state onto J̄ = 1 (each gains orders of magnitude).
PROJECTIONS = 3
# When Newton from the interpolated state fails (an indefinite interpolated tangent, as on
# the rectangles' free edges), pseudo-transient continuation with λ0 = 1e-3 takes over.
PSEUDO_TRANSIENT = {"shift": 1e-3, "max_iter": 40}
# Newton from the coarser state converges within a handful of iterations where it converges at
# all (docs/fullfield.md): past 10 the pseudo-transient takes over.
SEQUENCED_NEWTON = {"max_iter": 10}


@dataclass
class LevelRun:
    """How one level of a sequenced solve was reached."""

    level: str
    start: str  # "from <coarser level>", "load path" (with why, when the coarser state did not serve)
    load_steps: int
    newton_iterations: int
    wall_s: float


@dataclass
class SteadyState:
    model: SolidSheet
    u: np.ndarray  # all nodal displacements (n_nodes, 3) [m]
    stats: list[PathStats]  # the final level's
    levels: list[LevelRun] = field(default_factory=list)  # every level solved, coarsest first
    coarser: SteadyState | None = None  # the coarser level's state of the sequence (fullfield/instant.py starts from it)

    @property
    def peak_deflection_m(self) -> float:
        return peak_deflection(self.model, self.u)


class LoadNotReached(RuntimeError):
    """The continuation stopped before the full load (a limit point or a failure);
    `state` is the last converged state, `field_scale` its fraction of the fields."""

    def __init__(self, stage: str, tau: float, state: SteadyState, field_scale: float):
        self.stage, self.tau, self.state, self.field_scale = stage, tau, state, field_scale
        super().__init__(f"the {stage} stage stopped at {tau:.4f} of its load")


def newton_options(model: SolidSheet) -> dict:
    """Force scale of the residual test, the Newton step cap of a model, whether its tangent
    without a viscous update is symmetric and, in 3D, the volume constraint's second-order
    correction (fullfield/isochoric.py). The force
    scale is the pressure's nodal load; without a pressure, the shape's bias pressure's
    (a zero scale would never declare even the exact flat state converged)."""
    scene = model.scene
    scale_pressure = scene.load.pressure_Pa or BIAS_PRESSURE_PA[scene.geometry.shape]
    options = {"force_scale": model.pressure_load_norm(scale_pressure),
               "max_move": MAX_MOVE_FRACTION * scene.geometry.half_width_m, "symmetric": model.symmetric_tangent,
               # the axisymmetric solid's systems are small: a factorization costs less than the Krylov
               # solves that would reuse one, and inexact corrections lose the thinnest sheets' load path
               "reuse_factorization": not isinstance(model, AxisymmetricSheet)}
    if isinstance(model, SolidSheet):
        options["correct"] = model.dilatation.second_order_correction
    return options


def membrane_guess(model, pressure: float) -> np.ndarray:
    """A first guess from a flat sheet: the paraboloid w = w0 (1 − ρ²/a²) with
    Hencky's membrane amplitude (E = 3μ). Without it, Newton's first step from
    flat is the bending solution, which no step cap brings into the basin of
    the membrane state on fine through-thickness meshes."""
    g, material = model.scene.geometry, model.material
    a = g.half_length_m
    X = model.X
    if isinstance(model, AxisymmetricSheet):
        rho, component = X[:, 0], 1
    else:
        rho, component = (np.hypot(X[:, 0], X[:, 1]) if g.shape == "circle" else np.abs(X[:, 0])), 2
    w0 = hencky_centre_deflection(pressure, a, g.thickness_m, material.mu_Pa)
    u = np.zeros((model.n_nodes, 3))
    u[:, component] = w0 * np.clip(1 - (rho / a) ** 2, 0.0, None)
    return u.ravel()[model.free]


def follow(model: SolidSheet, u0: np.ndarray, q: np.ndarray, h: float, stage: str, relaxed: bool,
           progress=None, stats: list | None = None, stall: int | None = None) -> tuple[np.ndarray, PathStats]:
    """Continuation from u0 (free dofs) along one stage: `pressure` (τ p, no field)
    or `field` (full p, √τ E). q and h = Δt/η̄ are held (h = 0: the instant). stall: each step's
    Newton gives up after that many iterations without a tenfold fall of |R| (solver.newton)."""
    pressure = model.scene.load.pressure_Pa
    options = newton_options(model) | {"stall": stall}

    def loads(tau):
        return (tau * pressure, 0.0) if stage == "pressure" else (pressure, np.sqrt(tau))

    def solve_at(tau, guess):
        p, scale = loads(tau)
        u, extra, history = newton(lambda u, nt: model.evaluate(u, q, h, p, scale, nt, relaxed=relaxed), guess,
                                   **options)
        return Converged(u, extra, len(history) - 1, history)

    report = None if progress is None else (lambda tau, done: progress(stage, tau, done.residuals))
    if stage == "pressure" and pressure == 0.0:  # no load to follow: one solve at it
        done = solve_at(1.0, u0)
        return done.u, PathStats(iterations=[done.iterations], residuals=[done.residuals])
    from_flat = stage == "pressure" and not np.any(u0)
    first_guess = (lambda tau: membrane_guess(model, loads(tau)[0])) if from_flat else None
    u, _, st, tau = continuation(solve_at, u0, secant(first_guess), (NewtonFailure, FloatingPointError),
                                 first_step=FIRST_PRESSURE_STEP if from_flat else 0.25, min_step=1e-4, on_step=report)
    if tau < 1.0:
        done = (stats or []) + [st]
        raise LoadNotReached(stage, tau, SteadyState(model, model.full(u).reshape(-1, 3), done), loads(tau)[1])
    return u, st


def solve_steady(scene, level: str = "coarse", progress=None, include_fields: bool = True, model=None,
                 sequence: bool = True) -> SteadyState:
    """The relaxed state under the scene's loads (include_fields=False: the passive
    state under the bias pressure). With `sequence`, each coarser level of the
    family is solved first and its state starts the next (fullfield/sequence.py);
    a level whose Newton solve from it fails walks its own load path. When a
    coarser level meets a limit point, the target finds its own: in the field
    stage (pull-in) from its sequenced passive state, in the pressure stage
    (snap-through) along its whole load path. progress(level, stage, tau,
    history) is called after every converged step (stage `pressure`, `field`,
    or `full load` from the coarser state). A prebuilt `model` may be passed
    (benchmarks, the time protocol's start); it is solved relaxed whatever its
    default."""
    model = model or make_model(scene, level, relaxed=True)
    state = None
    for coarser in (sequence_levels(scene, model.sheet.level) if sequence else []):
        try:
            state = _solve_level(make_model(scene, coarser, relaxed=True), state, include_fields, progress)
        except LoadNotReached as stop:
            if stop.stage == "field":
                return _field_stage(solve_steady(scene, level, progress, False, model, sequence), progress)
            state = None
            break
    return _solve_level(model, state, include_fields, progress)


def _field_stage(passive: SteadyState, progress) -> SteadyState:
    """The field stage walked on the passive state's own level."""
    start, model = time.perf_counter(), passive.model
    level = model.sheet.level
    report = None if progress is None else (lambda stage, tau, history: progress(level, stage, tau, history))
    q = np.zeros((model.n_el, model.n_qp))
    u, st = follow(model, passive.u.reshape(-1)[model.free], q, 0.0, "field", True, report, passive.stats)
    run = LevelRun(level, "field stage from the passive state", len(st.iterations), sum(st.iterations),
                   time.perf_counter() - start)
    return SteadyState(model, model.full(u).reshape(-1, 3), passive.stats + [st], passive.levels + [run])


def sequence_levels(scene, level: str) -> list[str]:
    """The coarser 3D levels of `level`, coarsest first; none for the axisymmetric
    levels: they walk their load paths (the transfer is written for extruded 3D meshes)."""
    if level in AXI_LEVELS:
        return []
    chain = []
    while (level := coarser_level(scene, level)) is not None:
        chain.insert(0, level)
    return chain


def _solve_level(model, coarser: SteadyState | None, include_fields: bool, progress) -> SteadyState:
    """One level's steady state: Newton at the full load from the coarser state, or the load path."""
    start = time.perf_counter()
    level = model.sheet.level
    previous, walked = ([] if coarser is None else coarser.levels), "load path"
    report = None if progress is None else (lambda stage, tau, history: progress(level, stage, tau, history))
    if coarser is not None:
        guess = model.dilatation.project(transfer(coarser.model, coarser.u, model), 1.0, PROJECTIONS)
        field_scale = 1.0 if include_fields and model.scene.is_active else 0.0
        q = np.zeros((model.n_el, model.n_qp))

        def full_load(x, need_tangent):
            return model.evaluate(x, q, 0.0, model.scene.load.pressure_Pa, field_scale, need_tangent, relaxed=True)

        if model.symmetric_tangent:
            guess = smooth(full_load, guess, model.dilatation.second_order_correction)
        source, failures = coarser.model.sheet.level, []
        for how, options in (("Newton", SEQUENCED_NEWTON), ("pseudo-transient", PSEUDO_TRANSIENT)):
            try:
                u, _, history = newton(full_load, guess, **newton_options(model), **options)
            except (NewtonFailure, FloatingPointError) as failure:
                failures.append(f"{how} from {source} failed: {failure}")
                continue
            if report is not None:
                report("full load", 1.0, history)
            stats = PathStats(iterations=[len(history) - 1], residuals=[history])
            start_note = f"from {source}" + (f" by {how} ({failures[0]})" if failures else "")
            run = LevelRun(level, start_note, 1, len(history) - 1, time.perf_counter() - start)
            return SteadyState(model, model.full(u).reshape(-1, 3), [stats], previous + [run], coarser)
        walked = f"load path ({'; '.join(failures)})"  # outside both methods' reach: walk this level's path
    q = np.zeros((model.n_el, model.n_qp))
    u, st = follow(model, np.zeros(model.n_free), q, 0.0, "pressure", True, report)
    stats = [st]
    if include_fields and model.scene.is_active:
        u, st = follow(model, u, q, 0.0, "field", True, report, stats)
        stats.append(st)
    iterations = [n for s in stats for n in s.iterations]
    run = LevelRun(level, walked, len(iterations), sum(iterations), time.perf_counter() - start)
    return SteadyState(model, model.full(u).reshape(-1, 3), stats, previous + [run], coarser)
