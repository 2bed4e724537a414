"""The measurements of the trade, one model at one resolution and one protocol each.

Each job runs in a fresh process (`measure`), so that its peak resident memory is its own
(the process's, interpreter and libraries included: `baseline` is that of a process that only
imports them) and one job's caches do not speed up the next. A job returns the quantities
(contractile.app.tradeoff.truth.QUANTITIES) in SI units (a rung's steady state its smallest principal
stress too, which docs/validation.md's rung tables show), the wall time, the size, and the peak
memory; a model that does not model the scene returns the reason instead.

What each job times is what its user runs:
- the full field: `contractile run --model fullfield` (mesh sequence and load path included);
- the reduced rungs: the compiled path (contractile.reduced.native, compilation left out), the
  median of REPEATS; the pull-in field: the Python path, which locates the limit point;
- the sheet rung: its Python path (`contractile run --model reduced --nodes n`, reduced/sheet_run.py;
  the time protocol reduced/sheet_transient.py), one solve, its element kernels compiled first;
- the FMU: fmpy's `simulate_fmu` through the scene's step, from the unpacked FMU, at a
  Co-Simulation step h or in Model Exchange (fmpy's CVODE, output every millisecond).
"""

from __future__ import annotations

import math
import multiprocessing
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from contractile.app.accuracy import record_curve, response_curve
from contractile.app.tradeoff.truth import steady_values, time_values
from contractile.fullfield import run as fullfield_run
from contractile.quantities import step_response
from contractile.reduced import run as reduced_run
from contractile.reduced.native import NativeModel
from contractile.reduced.sheet import element_kernel, step_kernel
from contractile.reduced.sheet_run import run_sheet
from contractile.reduced.sheet_transient import step_response as sheet_step_response
from contractile.results import LimitPointReached, SceneNotModelled
from contractile.scene import load_scene

REPEATS = 3
ME_OUTPUT_INTERVAL_S = 1e-3


def measure(job, *args) -> dict:
    """job(*args) in a fresh (spawned) process; its result with the process's peak resident memory [MB].
    A process and a pipe, not a ProcessPoolExecutor: an executor's queues hold five named semaphores,
    which the resource tracker reports as leaked at exit ("There appear to be 5 leaked semaphore
    objects") whenever their finalizers do not run; a pipe holds none. The job's exception is raised
    here; a process that dies without an answer is a RuntimeError naming its exit code."""
    context = multiprocessing.get_context("spawn")
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_with_memory, args=(sender, job, *args))
    process.start()
    sender.close()  # ours: the child holds its own end, so recv() sees EOF if the child dies
    try:
        kind, value = receiver.recv()
    except EOFError:
        kind, value = None, None
    finally:
        receiver.close()
        process.join()
    if kind is None:
        raise RuntimeError(f"the job {job.__name__}{args} ended without an answer (exit code {process.exitcode})")
    if kind == "error":
        raise value
    return value


def _with_memory(sender, job, *args) -> None:
    """In the child: job(*args) with the peak memory, or the exception it raised, sent back."""
    try:
        out = job(*args)
        out["memory_MB"] = peak_memory_MB()
        sender.send(("result", out))
    except Exception as err:  # raised in the parent by measure
        sender.send(("error", err))
    finally:
        sender.close()


def peak_memory_MB() -> float | None:
    """This process's peak resident size (VmHWM, Linux; None elsewhere). Not getrusage's ru_maxrss:
    Linux carries that across exec, so a spawned child would report at least its parent's."""
    status = Path("/proc/self/status")
    if not status.is_file():
        return None
    line = next(line for line in status.read_text().splitlines() if line.startswith("VmHWM:"))
    return int(line.split()[1]) / 1024  # kB


def baseline() -> dict:
    """A process that imports what the jobs use (this module's imports, and fmpy) and runs nothing."""
    import fmpy  # noqa: F401

    return {}


def _scene(name: str, steady: bool):
    return load_scene(name, [f"protocol.steady={'true' if steady else 'false'}"])


def _refusal(err: Exception) -> dict:
    return {"refused": str(err)}


# --- the full field ----------------------------------------------------------

def fullfield(scene_name: str, level: str, protocol: str) -> dict:
    """`contractile run --model fullfield --mesh level`: the steady state, the time protocol, or
    the load path up to pull-in."""
    scene = _scene(scene_name, protocol != "time")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        try:
            result = fullfield_run.run_scene(scene, out, mesh=level)
        except SceneNotModelled as err:
            return _refusal(err)
        except LimitPointReached as limit:
            if protocol != "pull-in":
                return _refusal(limit)
            return {"values": {"critical_field_V_per_m": limit.critical_load}, "wall_s": time.perf_counter() - start,
                    "size": ""}
    if protocol == "pull-in":
        return _refusal(RuntimeError("no pull-in before the scene's field"))
    values = time_values(result) if protocol == "time" else steady_values(result)
    out = {"values": values, "wall_s": result["wall_s"], "size": f"{result['size']['count']} {result['size']['unit']}"}
    if protocol == "time" and result.get("time"):
        out["curve"] = record_curve(result["time"], result["final_relaxed_peak_deflection_m"])[1]
    return out


# --- the reduced rungs -------------------------------------------------------

def _native(scene, rung: str, nodes: int, families: int):
    return NativeModel(scene, nodes=nodes, rung=rung, families=families)


def median_wall(call, repeats: int = REPEATS) -> tuple[float, object]:
    """The median wall time of `repeats` calls [s], and the last call's result."""
    walls, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = call()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), out


def reduced(scene_name: str, rung: str, nodes: int, families: int, protocol: str) -> dict:
    """A rung, compiled, at `nodes`: its steady state or its time protocol (the median of REPEATS,
    the first solve, which loads the library, left out); the pull-in field from the Python path."""
    if protocol == "pull-in":
        return _reduced_pullin(scene_name, rung, nodes, families)
    scene = _scene(scene_name, protocol == "steady")
    try:
        model = _native(scene, rung, nodes, families)
    except ValueError as err:
        return _refusal(err)
    size = f"{model.n_w} unknowns"
    if protocol == "steady":
        model.steady()
        wall, y = median_wall(model.steady)
        values = {"peak_deflection_m": y["peak_deflection_m"], "volume_m3": y["volume_m3"],
                  "twist_center_deg": math.degrees(y["twist_center_rad"]),
                  "min_principal_stress_Pa": y["min_principal_stress_Pa"]}  # not judged: the wrinkling flag
        return {"values": values, "wall_s": wall, "size": size}
    model.step_response()
    wall, run = median_wall(model.step_response)
    metrics = run["metrics"]
    values = {"t90_s": metrics["t90_s"], "t63_s": metrics["t63_s"], "instant_fraction": metrics["instant_fraction"],
              "viscous_tau_s": metrics["viscous_tau_s"], "peak_deflection_m": metrics["final_relaxed_peak_deflection_m"]}
    curve = record_curve({"t_s": run["t_s"], "peak_deflection_m": run["peak_m"]}, metrics["final_relaxed_peak_deflection_m"])[1]
    return {"values": values, "wall_s": wall, "size": size, "curve": curve}


def _reduced_pullin(scene_name: str, rung: str, nodes: int, families: int) -> dict:
    scene = _scene(scene_name, True)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as out:
        try:
            sizes = {} if rung == "cap" else {"nodes": nodes}  # the cap has no element count
            reduced_run.run_scene(scene, out, rung=rung, orientation_average=families > 1, **sizes)
        except SceneNotModelled as err:
            return _refusal(err)
        except LimitPointReached as limit:
            return {"values": {"critical_field_V_per_m": limit.critical_load}, "wall_s": time.perf_counter() - start,
                    "size": ""}
    return _refusal(RuntimeError("no pull-in before the scene's field"))


# --- the sheet rung ------------------------------------------------------------

def sheet(scene_name: str, resolution: int, protocol: str) -> dict:
    """The sheet rung's Python path at `resolution` (rings of the disc, cells along the rectangle's
    half-length): one steady solve or one time protocol, timed after the element kernels it uses
    are compiled or loaded (each built once per process)."""
    scene = _scene(scene_name, protocol == "steady")
    element_kernel()
    if protocol != "steady":
        step_kernel()
    start = time.perf_counter()
    if protocol == "steady":
        try:
            result = run_sheet(scene, resolution)
        except (SceneNotModelled, LimitPointReached) as err:
            return _refusal(err)
        values = steady_values(result) | {"min_principal_stress_Pa": result["min_principal_stress_Pa"]}
        return {"values": values, "wall_s": time.perf_counter() - start,
                "size": f"{result['size']['count']} {result['size']['unit']}"}
    run = sheet_step_response(scene, resolution)
    wall = time.perf_counter() - start
    values = {"t90_s": run["t90_s"], "t63_s": run["t63_s"], "instant_fraction": run["instant_fraction"],
              "viscous_tau_s": run["viscous_tau_s"], "peak_deflection_m": run["w_final_m"]}
    curve = record_curve({"t_s": run["t_s"], "peak_deflection_m": run["peak_m"]}, run["w_final_m"])[1]
    return {"values": values, "wall_s": wall, "size": f"{run['rung'].problem.size} states", "curve": curve}


# --- the FMU -----------------------------------------------------------------

def step_input(scene) -> np.ndarray:
    """fmpy's input table for the scene's protocol: the inputs of its zone, the fields stepped on at
    activation_on_s (a repeated time is a step)."""
    p, t_on, end = scene.load.pressure_Pa, scene.protocol.activation_on_s, scene.protocol.end_s
    zone = scene.zones[0]
    on = (p, 1e6 * zone.matrix_field_MV_per_m, 1e6 * zone.fiber_field_MV_per_m)
    rows = [(0.0, p, 0.0, 0.0), (t_on, p, 0.0, 0.0), (t_on, *on), (end, *on)]
    return np.array(rows, dtype=[("time", float), ("pressure", float), ("matrix_field", float), ("fiber_field", float)])


def fmu(scene_name: str, unpacked: str, interface: str, step_s: float | None) -> dict:
    """The FMU through the scene's step in fmpy, every output recorded at every communication
    point (CS) or millisecond (ME). In CS the state is seen only at communication points: t63 and
    t90 are the first such point past the fraction, and the instantaneous fraction is not seen."""
    import fmpy

    scene = _scene(scene_name, False)
    t_on = scene.protocol.activation_on_s
    options = dict(fmi_type=interface, input=step_input(scene), stop_time=scene.protocol.end_s,
                   output=["peak_deflection"], start_values={"fiber_field": 0.0, "matrix_field": 0.0})
    if interface == "CoSimulation":
        options.update(step_size=step_s, output_interval=step_s)
    else:
        options.update(output_interval=ME_OUTPUT_INTERVAL_S)
    wall, run = median_wall(lambda: fmpy.simulate_fmu(unpacked, **options))
    t, w = run["time"], run["peak_deflection"]
    before, final = w[t < t_on][-1], w[-1]
    if interface == "CoSimulation":  # at t_on the record is the old input's state; the first point after is t_on + h
        after = t > t_on + 1e-12
        fraction = (w[after] - before) / (final - before)
        reached = {name: float(t[after][np.argmax(fraction >= level)] - t_on) if np.any(fraction >= level) else None
                   for name, level in (("t63_s", 0.63), ("t90_s", 0.90))}
        metrics = {**reached, "instant_fraction": None, "viscous_tau_s": None}
        curve = response_curve(t[after], w[after], t_on, before, final)  # from t_on + h: the instant is not seen
    else:  # ME records the state just after the input's event at t_on
        first = np.nonzero(t >= t_on)[0]
        first = first[1] if t[first[0] + 1] == t_on else first[0]  # the record after the event
        times = np.concatenate([[t_on], t[first + 1:]])
        metrics = step_response(times, w[first:], t_on, before, final)
        curve = response_curve(times, w[first:], t_on, before, final)
    values = {"t90_s": metrics["t90_s"], "t63_s": metrics["t63_s"], "instant_fraction": metrics["instant_fraction"],
              "viscous_tau_s": metrics["viscous_tau_s"], "peak_deflection_m": float(final)}
    return {"values": values, "wall_s": wall, "size": "", "curve": curve}
