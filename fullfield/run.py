"""`contractile run SCENE --model fullfield [--mesh LEVEL]`: steady state or time protocol.

Writes fields.vtu (steady) or fields.xdmf (transient time series) for
ParaView into the output folder and returns the result dict that the CLI
writes as result.json. A transient result's scalar quantities are those of
the state at end_s; `final_relaxed_peak_deflection_m` is the fully relaxed
value t63/t90 refer to.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from contractile import checked_range
from contractile.results import LimitPointReached, RunFailed, SceneNotModelled, versions
from contractile.fullfield.build import mesh_levels
from contractile.fullfield.limit import RAISE, pressure_maximum
from contractile.fullfield.linsolve import available_solver
from contractile.fullfield.output import write_vtu, write_xdmf_series
from contractile.fullfield.post import stability, state_quantities
from contractile.fullfield.steady import LoadNotReached, newton_options, solve_steady
from contractile.fullfield.transient import TimeStepFailure, solve_transient


DEFAULT_MESH = "coarse"  # of `contractile run --model fullfield`


def run_scene(scene, out_dir: Path, mesh: str = DEFAULT_MESH, time_refinement: int = 0) -> dict:
    if mesh not in mesh_levels(scene):
        raise SceneNotModelled(f"--mesh {mesh!r} does not serve scene {scene.name!r}; choose one of {', '.join(mesh_levels(scene))}")
    start = time.perf_counter()
    if not scene.protocol.steady:
        return _run_transient(scene, Path(out_dir), mesh, start, time_refinement)
    bar = tqdm(total=200, desc=f"{scene.name} [{mesh}]", unit="%", leave=False, disable=None, bar_format="{desc}: {bar} {postfix}")

    shown = {"level": mesh}

    def progress(level, stage, tau, history):  # one pass of the bar per level of the mesh sequence
        if level != shown["level"]:
            shown["level"] = level
            bar.reset()
            bar.set_description(f"{scene.name} [{level}]")
        done = 200 if stage == "full load" else 100 * tau + (100 if stage == "field" else 0)
        bar.update(done - bar.n)
        bar.set_postfix_str(f"{level} {stage} {tau:.3f}, Newton {len(history) - 1}, |R| {history[-1]:.1e} N")

    try:
        state = solve_steady(scene, mesh, progress=progress)
    except LoadNotReached as stop:
        raise _limit_or_failure(scene, stop) from None
    finally:
        bar.close()
    model, q = state.model, np.zeros((state.model.n_el, state.model.n_qp))
    result = {"scene": scene.name, "model": "fullfield", **state_quantities(model, state.u, q)}
    result["stability"] = stability(model, state.u, q)
    result["warnings"] = checked_range.warnings(scene)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_vtu(out_dir / "fields.vtu", model, state.u, q)
    iterations = [n for stats in state.stats for n in stats.iterations]
    result.update({"time": None, "t63_s": None, "t90_s": None, "instant_fraction": None, "viscous_tau_s": None})
    result.update(_run_metadata(model, mesh, start, load_steps=len(iterations), newton_iterations=int(sum(iterations)),
                                step_cuts=int(sum(stats.cuts for stats in state.stats)),
                                levels=[asdict(level) for level in state.levels]))
    return result


def _run_metadata(model, mesh: str, start: float, **solver) -> dict:
    return {
        "wall_s": time.perf_counter() - start,
        "size": {"count": model.n_free, "unit": "dofs"},
        "versions": versions(),
        "solver": {"mesh": mesh, "elements": model.n_el, "layers": model.sheet.layers,
                   "geometry": "axisymmetric" if mesh.startswith("axi-") else "3d",
                   "linear_solver": available_solver(), **solver},
    }


def _run_transient(scene, out_dir: Path, mesh: str, start: float, refinement: int = 0) -> dict:
    protocol = scene.protocol
    with tqdm(total=protocol.end_s, desc=f"{scene.name} [{mesh}]", unit="s", leave=False, disable=None) as bar:
        try:
            run = solve_transient(scene, mesh, progress=lambda t: bar.update(t - bar.n), refinement=refinement)
        except (LoadNotReached, TimeStepFailure) as stop:
            raise RunFailed(f"full field, time protocol: {stop}") from None
    model = run.model
    result = {"scene": scene.name, "model": "fullfield", **state_quantities(model, run.u_final, run.q_final)}
    out_dir.mkdir(parents=True, exist_ok=True)
    write_xdmf_series(out_dir / "fields.xdmf", model, run.snapshots)
    result["time"] = {"t_s": run.t_s, "peak_deflection_m": run.peak_m}
    result["warnings"] = checked_range.warnings(scene)
    result.update(run.metrics)
    result.update(_run_metadata(model, mesh, start, time_steps=run.time_steps, newton_iterations=run.newton_iterations))
    return result


def _limit_or_failure(scene, stop: LoadNotReached) -> Exception:
    """A stalled field stage in nominal mode is the voltage pull-in (the field's
    equilibrium path has a maximum, docs/theory.md §4). A stalled pressure stage is the
    snap-through when the apex-controlled step past it needs less pressure
    (fullfield/limit.py). Anything else is a failure."""
    model = stop.state.model
    if stop.stage == "pressure":
        u_free = stop.state.u.reshape(-1)[model.free]
        pressure = stop.tau * scene.load.pressure_Pa
        maximum = pressure_maximum(model, u_free, pressure, newton_options(model)["force_scale"])
        if maximum is not None:
            last = state_quantities(model, stop.state.u, np.zeros((model.n_el, model.n_qp)), 0.0)
            return LimitPointReached("snap-through", maximum, last,
                                     f"pressure control stalled at {pressure:.6g} Pa; with the apex raised in steps of "
                                     f"{100 * RAISE:g} % the pressure peaks at {maximum:.6g} Pa and falls (the last "
                                     f"state is the stalled one)")
    if stop.stage == "field" and scene.load.field_mode == "nominal":
        last = state_quantities(model, stop.state.u, np.zeros((model.n_el, model.n_qp)), stop.field_scale)
        last["field_fraction"] = stop.field_scale
        critical = stop.field_scale * max(z.matrix_field_V_per_m for z in scene.zones)
        return LimitPointReached("pull-in", critical, last, "the field continuation cannot pass this load: its step fell "
                                 "below 1e-4 of the load (the equilibrium path turns back)")
    return RunFailed(f"full field: {stop}")
