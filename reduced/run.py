"""`contractile run SCENE --model reduced [--rung cap|membrane|shell|sheet] [--nodes N] [--past-limit K]`.

A scene that is not axisymmetric runs on the sheet rung (reduced/sheet_run.py, a 2D mesh of the
mid-surface) unless --orientation-average asks for the averaged axisymmetric shell; an axisymmetric
scene on a rung of reduced.ladder (default: shell, the most accurate one):
steady state, or the time protocol (the DAE through IDAS, reduced/dae.py). The quantities follow docs/theory.md §7:
the centerline is the meridian mirrored about the axis, the smallest
in-plane principal Cauchy stress is the smaller eigenvalue of S2·C2 (similar
to σ = F S Fᵀ at J = 1); where it is negative the result says that the
membrane is outside its validity. A stalled pressure path is the
snap-through (pressure maximum) and a stalled field path in nominal mode the
pull-in, both reported as limit points with the last stable state; with
--past-limit K the path is continued K points beyond it by arc length
(reduced/path.py) and limit.json carries it under `past_limit`.
"""

from __future__ import annotations

import time

import numpy as np

from contractile import checked_range, inputs, quantities
from contractile.reduced.averaged import FAMILIES, check_averageable
from contractile.reduced.dae import step_response
from contractile.reduced.ladder import (
    DEFAULT_RUNG,
    OUTPUT_KEYS,
    OUTPUT_NAMES,
    UnknownRung,
    check_rung,
    rung_for,
)
from contractile.reduced.membrane import MembraneScene
from contractile.reduced.path import trace_past_limit
from contractile.reduced.sheet_run import run_sheet
from contractile.reduced.steady import MembraneState, NoConvergence, _arguments, follow
from contractile.results import LimitPointReached, RunFailed, SceneNotModelled, versions

SHEET_RUNG = "sheet"  # the 2D rung: not on the 1D ladder's interface (reduced/sheet.py)

DEFAULT_NODES = 80  # elements along the radius of `contractile run --model reduced`


def rung_outputs(state: MembraneState, rung, field_scale: float = 1.0, q=None) -> dict:
    """The rung's outputs Function at the state, by OUTPUT_NAMES."""
    q = np.zeros(state.layout.viscous_states) if q is None else q
    y = rung.functions["outputs"](*_arguments(state.data, state.x, state.data.pressure, field_scale, q))
    return dict(zip(OUTPUT_NAMES, np.array(y).ravel()))


def state_quantities(state: MembraneState, y: dict) -> dict:
    """docs/theory.md §7 from a rung's state: peak, volume and smallest principal stress from its
    outputs there (y by OUTPUT_NAMES: rung_outputs, or the compiled model's, the same expressions);
    centerline and twist from its profile."""
    prof = state.profile()
    rho, z = prof["rho"], prof["z"]
    twist = np.degrees(prof["psi"])
    x_line = np.concatenate([-rho[::-1], rho[1:]])
    w_line = np.concatenate([z[::-1], z[1:]])
    slope, curvature = quantities.slope_and_curvature(x_line, w_line)
    return {
        "peak_deflection_m": float(y["peak_deflection"]),
        "volume_m3": float(y["volume"]),
        "twist_center_deg": quantities.twist_at(rho, twist, state.data.radius),
        "min_principal_stress_Pa": float(y["min_principal_stress"]),
        "centerline": {"x_m": x_line, "w_m": w_line, "slope": slope, "curvature_per_m": curvature},
        "twist_profile": {"rho_m": rho, "twist_deg": twist},
    }


def check_run(scene, rung: str = DEFAULT_RUNG, nodes: int = DEFAULT_NODES, past_limit: int = 0,
              orientation_average: bool = False) -> None:
    """SceneNotModelled naming what this run cannot do (both paths, run_scene and run_native, ask)."""
    families = FAMILIES if orientation_average else 1
    try:
        check_rung(rung, families)
        if orientation_average:
            check_averageable(scene)
    except (UnknownRung, ValueError) as err:
        raise SceneNotModelled(str(err)) from None
    if not scene.is_axisymmetric and not orientation_average:
        hint = (" (uniform fibers: --orientation-average runs them averaged over orientations, an "
                "approximation whose error is in docs/reduced.md)" if scene.fibers.architecture == "uniform"
                and scene.geometry.shape == "circle" else "")
        raise SceneNotModelled(
            f"the reduced model is axisymmetric; scene {scene.name!r} is not (geometry {scene.geometry.shape!r}, "
            f"fibers {scene.fibers.architecture!r}, zones {[z.region for z in scene.zones]}){hint}")
    refused = inputs.pressure_problem(scene.load.pressure_Pa, rung)
    if refused:
        raise SceneNotModelled(f"load.pressure_Pa = {scene.load.pressure_Pa:g} Pa {refused}")
    if not isinstance(nodes, int) or nodes < 4:
        raise SceneNotModelled(f"--nodes must be an integer >= 4, got {nodes!r}")
    if not isinstance(past_limit, int) or not 0 <= past_limit <= 1000:
        raise SceneNotModelled(f"--past-limit must be an integer from 0 to 1000 (points beyond a limit point), got {past_limit!r}")
    if not scene.protocol.steady and past_limit:
        raise SceneNotModelled("--past-limit continues a steady load path; this scene runs the time protocol "
                               "(use --set protocol.steady=true)")


def resolve_rung(scene, rung: str | None, orientation_average: bool = False) -> str:
    """The rung a run uses: the one asked for; else the sheet for a scene that is not axisymmetric
    (unless orientation-averaged), the default 1D rung for one that is."""
    if rung is not None:
        return rung
    return SHEET_RUNG if not (scene.is_axisymmetric or orientation_average) else DEFAULT_RUNG


def run_scene(scene, out_dir, rung: str | None = None, nodes: int | None = None, past_limit: int = 0,
              orientation_average: bool = False) -> dict:
    """orientation_average runs uniform fibers averaged over FAMILIES orientations (reduced/averaged.py,
    membrane or shell); the sheet rung takes nodes as its rings (disc) or cells along the half-length."""
    rung = resolve_rung(scene, rung, orientation_average)
    if rung == SHEET_RUNG:
        if past_limit or orientation_average:
            raise SceneNotModelled("--past-limit and --orientation-average are options of the 1D rungs, not of the sheet rung")
        return run_sheet(scene, nodes)
    nodes = DEFAULT_NODES if nodes is None else nodes
    check_run(scene, rung, nodes, past_limit, orientation_average)
    families = FAMILIES if orientation_average else 1
    start = time.perf_counter()
    if not scene.protocol.steady:
        return _run_transient(scene, rung, nodes, start, families)
    data = MembraneScene.from_scene(scene, relaxed=True)
    model = rung_for(rung, nodes, data.twist, families=families)
    layout = model.layout
    q = np.zeros(layout.viscous_states)
    stage, x, iterations = "pressure", None, 0
    try:
        x, its = follow(model, data, None, "pressure", q)
        iterations += its
        if scene.is_active:
            stage = "field"
            x, its = follow(model, data, x, "field", q)
            iterations += its
    except NoConvergence as stop:
        limit = _limit(scene, data, model, stage, stop)
        if past_limit and isinstance(limit, LimitPointReached):
            x_last, tau_last = stop.last
            limit.last_state["past_limit"] = trace_past_limit(model, data, stage, q, x_last, tau_last, past_limit)
        raise limit from None
    state = MembraneState(layout, data, x, iterations)
    return _steady_result(scene, rung, state, rung_outputs(state, model), families, start,
                          {"newton_iterations": iterations})


def _steady_result(scene, rung: str, state: MembraneState, y: dict, families: int, start: float, solver: dict) -> dict:
    result = {"scene": scene.name, "model": "reduced", **state_quantities(state, y)}
    result["warnings"] = _warnings(scene, rung, result, families)
    result.update({
        "time": None, "t63_s": None, "t90_s": None, "instant_fraction": None, "viscous_tau_s": None,
        "wall_s": time.perf_counter() - start,
        "size": {"count": state.layout.size, "unit": "states"},
        "versions": versions(),
        "solver": {"rung": rung, "nodes": None if rung == "cap" else state.layout.nodes, **solver},
    })
    return result


def run_native(scene, native, past_limit: int = 0, orientation_average: bool = False, initial=None) -> dict:
    """The steady result of run_scene from the compiled path (reduced.native.NativeModel `native`, built
    for the scene's structure, rung and nodes), from the runtime's cold start or from `initial`
    (NativeModel.relaxed_start), never from what the model solved before (docs/sweep.md):
    the same quantities from the state it reaches, to the agreement docs/sweep.md measures. A limit point raises NativeLimit (the runtime's last stable load;
    run_scene locates it and writes the limit point); so does a state the runtime cannot reach."""
    rung, nodes = native.rung, native.nodes
    check_run(scene, rung, nodes, past_limit, orientation_average)
    if not scene.protocol.steady:
        raise SceneNotModelled("run_native solves the steady state; the time protocol runs on run_scene")
    start = time.perf_counter()
    outputs = native.steady(scene, start=initial)
    x, _ = native.state()
    state = MembraneState(native.layout, MembraneScene.from_scene(scene, relaxed=True), x, 0)
    y = {name: outputs[key] for name, key in zip(OUTPUT_NAMES, OUTPUT_KEYS)}  # the generated C's, no rung built here
    counts = native.counters()
    return _steady_result(scene, rung, state, y, native.families, start,
                          {"path": "compiled", "factorizations": counts["factorizations"], "residuals": counts["residuals"]})


def _warnings(scene, rung: str, result: dict, families: int = 1) -> list[str]:
    out = []
    if families > 1:
        out.append(f"uniform fibers averaged over {families} orientations on an axisymmetric {rung}: an "
                   "approximation (the sheet's own non-axisymmetry is lost; its error against the full field is "
                   "in docs/reduced.md)")
    stress = result["min_principal_stress_Pa"]
    if stress < 0 and rung == "shell":
        out.append(f"min in-plane principal stress {stress:.4g} Pa < 0 on the mid-surface: the sheet is in compression "
                   "somewhere; the shell rung carries it by bending, axisymmetrically, but a real sheet may wrinkle "
                   "there (non-axisymmetric), which no reduced rung models")
    elif stress < 0:
        out.append(f"min in-plane principal stress {stress:.4g} Pa < 0: the membrane is in compression somewhere, where a "
                   f"real sheet wrinkles or bends; the {rung} rung is outside its validity there (use --rung shell)")
    if rung == "cap" and scene.fibers.architecture == "spiral":
        out.append("the cap rung has no twist: twist_center_deg is 0 (use --rung membrane)")
    return out + checked_range.warnings(scene)


def _run_transient(scene, rung: str, nodes: int, start: float, families: int = 1) -> dict:
    """The time protocol through the DAE and IDAS (reduced/dae.py)."""
    try:
        run = step_response(scene, nodes, rung=rung, families=families)
    except (NoConvergence, RuntimeError) as stop:
        raise RunFailed(f"reduced, time protocol: {stop}") from None
    data = MembraneScene.from_scene(scene, relaxed=False)
    model = run["model"]
    final = MembraneState(model.layout, data, run["z"], 0)
    result = {"scene": scene.name, "model": "reduced", **state_quantities(final, rung_outputs(final, model.rung, q=run["x"]))}
    result.update(run["metrics"])
    result.update({
        "time": {"t_s": run["t_s"], "peak_deflection_m": run["peak_m"]},
        "warnings": _warnings(scene, rung, result, families),
        "wall_s": time.perf_counter() - start,
        "size": {"count": model.n_z + model.n_x, "unit": "states"},
        "versions": versions(),
        "solver": {"rung": rung, "nodes": None if rung == "cap" else model.layout.nodes, "integrator": "idas",
                   "samples": len(run["t_s"]) - 3},
    })
    return result


def _limit(scene, data, rung, stage, stop: NoConvergence) -> Exception:
    last = getattr(stop, "last", None)
    if last is None:
        return stop
    x, tau = last
    state = MembraneState(rung.layout, data, x, 0)
    if stage == "pressure":
        pressure = tau * data.pressure
        data_at = MembraneScene(**{**data.__dict__, "pressure": pressure})
        at = MembraneState(rung.layout, data_at, x, 0)
        return LimitPointReached("snap-through", pressure, state_quantities(at, rung_outputs(at, rung, 0.0)),
                                 "the pressure path has no stable state beyond this load (pressure maximum)")
    if scene.load.field_mode == "nominal":
        return LimitPointReached("pull-in", np.sqrt(tau) * max(data.matrix_field, data.fiber_field),
                                 state_quantities(state, rung_outputs(state, rung, np.sqrt(tau))),
                                 "the field path has no stable state beyond this field (voltage pull-in)")
    return stop
