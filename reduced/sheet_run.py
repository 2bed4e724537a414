"""`contractile run SCENE --model reduced` on the sheet rung: result.json and limit points.

The quantities of docs/theory.md §7 from the sheet's nodes and elements: the
peak is the nodal out-of-plane displacement of largest magnitude, its position
(reference x, y) the stationary point of the least-squares quadratic through
the nodes within three element sizes of it (the nodal maximum alone moves by
a node where the dome is flat); the centerline is the nodes on y = 0 (a
quarter mesh mirrored); the twist the material rotation of its points x > 0
read at x = L/10; the smallest principal Cauchy stress over the element
centroids of the mid-surface; the volume under the mid-surface. A stalled
pressure path is the snap-through, a stalled nominal-mode field path the
pull-in (reduced/sheet_steady.py), reported as the 1D rungs report them. The
time protocol runs by backward Euler (reduced/sheet_transient.py).
"""

from __future__ import annotations

import time

import numpy as np

from contractile import checked_range, quantities
from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet import SheetProblem, SheetRung
from contractile.reduced.sheet_outputs import centerline, peak_position, slope_center
from contractile.reduced.sheet_steady import NoConvergence, SheetState, follow
from contractile.reduced.sheet_transient import step_response
from contractile.results import LimitPointReached, RunFailed, SceneNotModelled, versions

DEFAULT_RESOLUTION = {"circle": 40, "rectangle": 24}  # rings of the disc; cells along the rectangle's half-length


def sheet_quantities(state: SheetState, pressure_scale: float = 1.0, field_scale: float = 1.0, q=None) -> dict:
    rung, mesh = state.rung, state.problem.mesh
    out = rung.outputs(state.x, pressure_scale, field_scale, q)
    u = out["u"]
    w = u[:, 2]
    line = mesh.centerline()
    ux_line, uy_line = u[line, 0], u[line, 1]
    x_line, w_line = centerline(mesh, w)
    slope, curvature = quantities.slope_and_curvature(x_line, w_line)
    positive = mesh.nodes[line, 0] > 0
    ref = np.column_stack([mesh.nodes[line, 0][positive], np.zeros(positive.sum())])
    cur = ref + np.column_stack([ux_line[positive], uy_line[positive]])
    twist = np.degrees(np.arctan2(ref[:, 0] * cur[:, 1] - ref[:, 1] * cur[:, 0], np.sum(ref * cur, axis=1)))
    rho, twist = np.concatenate([[0.0], ref[:, 0]]), np.concatenate([[0.0], twist])
    position = peak_position(mesh, w)
    return {
        "peak_deflection_m": quantities.peak_deflection(w),
        "peak_position_m": {"x": float(position[0]), "y": float(position[1])},
        "volume_m3": out["volume"] * mesh.copies,
        "twist_center_deg": quantities.twist_at(rho, twist, mesh.half_length),
        "min_principal_stress_Pa": float(out["min_principal_stress"].min()),
        "slope_center": slope_center(mesh, w),
        "centerline": {"x_m": x_line, "w_m": w_line, "slope": slope, "curvature_per_m": curvature},
        "twist_profile": {"rho_m": rho, "twist_deg": twist},
    }


def check_sheet(scene, resolution: int) -> None:
    if not isinstance(resolution, int) or resolution < 4:
        raise SceneNotModelled(f"--nodes (the sheet rung's rings, or cells along the half-length) must be an integer "
                               f">= 4, got {resolution!r}")


def run_sheet(scene, resolution: int | None = None) -> dict:
    """The steady result of `scene` on the sheet rung; LimitPointReached where its load path stalls."""
    resolution = DEFAULT_RESOLUTION[scene.geometry.shape] if resolution is None else resolution
    check_sheet(scene, resolution)
    start = time.perf_counter()
    if not scene.protocol.steady:
        return _run_transient(scene, resolution, start)
    rung = SheetRung(SheetProblem.from_scene(scene, resolution, relaxed=True))
    stage, x, iterations = "pressure", None, 0
    try:
        x, iterations = follow(rung, None, "pressure")
        if scene.is_active:
            stage = "field"
            x, more = follow(rung, x, "field")
            iterations += more
    except NoConvergence as stop:
        raise _limit(scene, rung, stage, stop) from None
    return _steady_result(scene, rung, resolution, x, start, {"newton_iterations": iterations})


def run_sheet_native(scene, native: NativeSheet) -> dict:
    """The steady result of run_sheet from the compiled path (reduced/native_sheet.py, built for the
    scene's structure and resolution): the same quantities from the state the runtime reaches. A
    limit point on its load path raises NativeLimit (run_sheet locates it)."""
    check_sheet(scene, native.resolution)
    if not scene.protocol.steady:
        raise SceneNotModelled("run_sheet_native solves the steady state; the time protocol runs on run_sheet")
    start = time.perf_counter()
    x = native.steady(scene)
    counts = native.counters()
    return _steady_result(scene, SheetRung(native.problem_for(scene)), native.resolution, x, start,
                          {"path": "compiled", "factorizations": counts["factorizations"],
                           "residuals": counts["residuals"], "jacobians": counts["jacobians"]})


def _steady_result(scene, rung: SheetRung, resolution: int, x, start: float, solver: dict) -> dict:
    result = {"scene": scene.name, "model": "reduced", **sheet_quantities(SheetState(rung, x, 0))}
    mesh = rung.problem.mesh
    result.update({
        "warnings": _warnings(scene, result),
        "time": None, "t63_s": None, "t90_s": None, "instant_fraction": None,
        "wall_s": time.perf_counter() - start,
        "size": {"count": rung.problem.size, "unit": "states"},
        "versions": versions(),
        "solver": {"rung": "sheet", "nodes": resolution, "mesh": {"part": mesh.part, "nodes": len(mesh.nodes),
                                                                  "triangles": len(mesh.triangles)}, **solver},
    })
    return result


def _run_transient(scene, resolution: int, start: float) -> dict:
    """The time protocol (reduced/sheet_transient.py); the quantities of the state at its end."""
    try:
        run = step_response(scene, resolution)
    except NoConvergence as stop:
        raise RunFailed(f"reduced (sheet rung), time protocol: {stop}") from None
    rung = run["rung"]
    result = {"scene": scene.name, "model": "reduced", **sheet_quantities(SheetState(rung, run["x"], 0), q=run["q"])}
    mesh = rung.problem.mesh
    result.update({
        "time": {"t_s": run["t_s"], "peak_deflection_m": run["peak_m"]},
        "t63_s": run["t63_s"], "t90_s": run["t90_s"], "instant_fraction": run["instant_fraction"],
        "final_relaxed_peak_deflection_m": run["w_final_m"],
        "warnings": _warnings(scene, result),
        "wall_s": time.perf_counter() - start,
        "size": {"count": rung.problem.size + rung.problem.viscous_states, "unit": "states"},
        "versions": versions(),
        "solver": {"rung": "sheet", "nodes": resolution, "integrator": "backward Euler", "steps": run["steps"],
                   "mesh": {"part": mesh.part, "nodes": len(mesh.nodes), "triangles": len(mesh.triangles)}},
    })
    return result


def _warnings(scene, result: dict) -> list[str]:
    stress = result["min_principal_stress_Pa"]
    out = []
    if stress < 0:
        out.append(f"min in-plane principal stress {stress:.4g} Pa < 0 on the mid-surface: the sheet is in compression "
                   "somewhere and carries it by bending; a wrinkle shorter than the mesh's elements is not resolved")
    return out + checked_range.warnings(scene)


def _limit(scene, rung: SheetRung, stage: str, stop: NoConvergence) -> Exception:
    if stop.last is None or (stage == "field" and scene.load.field_mode != "nominal"):
        return RunFailed(f"reduced (sheet rung): {stop}")
    x, tau = stop.last
    fields = [max(z.matrix_field_V_per_m, z.fiber_field_V_per_m) for z in scene.zones]
    if stage == "pressure":
        state = sheet_quantities(SheetState(rung, x, 0), tau, 0.0)
        return LimitPointReached("snap-through", tau * scene.load.pressure_Pa, state,
                                 "the pressure path has no stable state beyond this load (pressure maximum)")
    state = sheet_quantities(SheetState(rung, x, 0), 1.0, np.sqrt(tau))
    return LimitPointReached("pull-in", np.sqrt(tau) * max(fields), state,
                             "the field path has no stable state beyond this field (voltage pull-in)")
