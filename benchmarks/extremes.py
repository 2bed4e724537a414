"""The extremes suite: every model walked through the corners of its inputs.

    python benchmarks/extremes.py [--markdown docs/validation.md [--from-record]] [--only MODEL]

A corner is one run as a user makes it: `contractile run` in-process for the
full field (axi-coarse) and the three reduced rungs (20 nodes), fmpy's FMI 2
co-simulation for the FMU (the default build, and the membrane's). Each ends
in one of three ways, and the corner says which it must be:

- converged, to an answer a stated check supports (a bound, a trend, an asymptote);
- a limit point, reported as such (exit 3, limit.json; an FMU error naming it);
- refused, with an error that names the input (exit 2; an FMU error).

Anything else (a failed run, a NaN, a traceback, a hang) fails the corner.
Every corner has a wall-time bound; tests/test_extremes.py runs the same corners
and holds each outcome, check and bound. A full run writes docs/data/extremes.json
(benchmarks/record.py: the outcomes, the machine, the command); `--markdown`
writes the table of docs/validation.md from that file. Where a time corner makes the model
take viscous steps h = Δt/η̄ far beyond 1, the seed paper's explicit Euler
update is driven by the same steps at a fiber held at I4 = 1.44 and is shown
diverging there (`baseline`).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib.util
import io
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from contractile.app import cli
from contractile.params import Material
from contractile.scene import DEFAULT_SCENE
from contractile.viscous import explicit_euler_log_viscous_stretch, update_log_viscous_stretch

def _load_classical():
    """tests/classical_membrane.py, the independent membrane solution, loaded by path (it is not installed)."""
    path = Path(__file__).resolve().parents[1] / "tests" / "classical_membrane.py"
    spec = importlib.util.spec_from_file_location("_classical_membrane", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


CLASSICAL = _load_classical()
CLI_MODELS = {"fullfield": ["--model", "fullfield", "--mesh", "axi-coarse"],
              "fullfield-3d": ["--model", "fullfield", "--mesh", "coarse"],
              "cap": ["--model", "reduced", "--rung", "cap"],
              "membrane": ["--model", "reduced", "--rung", "membrane", "--nodes", "20"],
              "shell": ["--model", "reduced", "--rung", "shell", "--nodes", "20"]}
FMU_MODELS = {"fmu": "shell", "fmu-membrane": "membrane"}  # the default build, and a rung without bending
BOUND_S = {"fullfield": 60.0, "fullfield-3d": 120.0, "cap": 20.0, "membrane": 20.0, "shell": 30.0, "fmu": 30.0, "fmu-membrane": 30.0}
PASSIVE, ACTIVE, ISOTROPIC, VOLTAGE = ("circle-spiral45-passive", "circle-spiral45-fiber12", "circle-isotropic-passive",
                                       "circle-isotropic-matrix10-voltage")
TRANSIENT = ("protocol.steady=false",)
BASELINE_I4 = 1.2 ** 2


@dataclass
class Run:
    """One model run: how it ended, what it wrote or said, and how long it took."""
    status: str  # "converged", "limit point", "refused" or "failed"
    result: dict | None = None  # result.json (converged) or limit.json (limit point)
    message: str = ""
    wall_s: float = 0.0


@dataclass
class Outcome:
    status: str
    check: str  # what the answer was held against, with the numbers
    answered: bool  # it ended as expected, to an answer its check supports
    wall_s: float  # of the corner's own run (the runs it is compared with are timed in their own corners)
    bound_s: float  # the corner's wall-time bound (BOUND_S)
    baseline: str = ""  # the explicit Euler update under the same viscous steps, where the corner has them
    figures: dict = field(default_factory=dict)  # numbers docs/ quotes from the check, by name

    @property
    def passed(self) -> bool:
        """The answer held and the bound kept: a bound broken is a failure, whatever the answer."""
        return self.answered and self.wall_s <= self.bound_s


@dataclass
class Corner:
    model: str
    input: str  # the extreme input, as the table names it
    expect: str
    judge: Callable[[str], tuple] = field(repr=False)  # (run, check, passed[, figures])
    steps: Callable[[Run], np.ndarray | None] = field(default=lambda run: None, repr=False)
    in_suite: bool = True  # False: too heavy for the test suite; this benchmark alone runs it

    @property
    def id(self) -> str:
        return f"{self.model}: {self.input}"

    def run(self) -> Outcome:
        run, check, passed, *figures = self.judge(self.model)
        h = self.steps(run) if run.status == "converged" else None
        return Outcome(run.status, check, passed and run.status == self.expect, run.wall_s, BOUND_S[self.model],
                       "" if h is None else explicit_baseline(h), figures[0] if figures else {})


# --- running the models ----------------------------------------------------

@functools.cache
def cli_run(model: str, scene: str, overrides: tuple[str, ...] = (), options: tuple[str, ...] = ()) -> Run:
    """`contractile run` in-process, with the model's options (`options` replace those of CLI_MODELS);
    cached, since several corners compare against the same run."""
    with tempfile.TemporaryDirectory() as out:
        args = ["run", scene, *CLI_MODELS[model], *options, "--out", out] + [a for o in overrides for a in ("--set", o)]
        stdout, stderr = io.StringIO(), io.StringIO()
        start = time.perf_counter()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = cli.main(args)
        wall = time.perf_counter() - start
        said = (stderr.getvalue() + stdout.getvalue()).strip().splitlines()
        message = said[-1] if said else ""
        if code == 0:
            return Run("converged", json.loads(Path(out, "result.json").read_text()), message, wall)
        if code == 3:
            return Run("limit point", json.loads(Path(out, "limit.json").read_text()), message, wall)
        return Run("refused" if code == 2 else "failed", None, message, wall)


@functools.cache
def fmu_unpacked(rung: str, scene: str):
    """`contractile fmu build` of the rung (default options otherwise) for the scene: the FMU's path,
    the folder it is unpacked in, and the temporary folder holding both (the cache keeps it; it is
    removed when the process ends)."""
    from fmpy import extract

    from contractile.fmu.build import build
    from contractile.scene import load_scene

    work = tempfile.TemporaryDirectory(prefix="contractile_extremes_")
    path = build(load_scene(scene), Path(work.name) / f"{rung}.fmu", 2, rung=rung)
    return path, extract(str(path), str(Path(work.name) / "unpacked")), work


def fmu_run(model: str, parameters: dict | None = None, inputs: dict | None = None, steps=((1e-3, {}),) * 10,
            scene: str = DEFAULT_SCENE) -> Run:
    """Co-simulate the FMU through fmpy: parameters and start inputs, then (step size, inputs set before it)
    per step, every output read after every step. A refused call ends the run as "refused" or, when its
    message names a limit point, as "limit point"."""
    from fmpy.fmi1 import FMICallException

    from contractile.fmu.host import open_fmu

    path, unpacked, _ = fmu_unpacked(FMU_MODELS[model], scene)
    opened = open_fmu(path, instance="extremes", unpacked=unpacked, instantiate=False)
    md, fmu = opened.description, opened.slave
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    log: list[str] = []
    start = time.perf_counter()
    fmu.instantiate(loggingOn=True)
    t, history = 0.0, []
    try:
        with _captured_log(log):
            fmu.setupExperiment(startTime=0.0)
            fmu.setReal([vr[k] for k in parameters or {}], list((parameters or {}).values()))
            fmu.setReal([vr[k] for k in inputs or {}], list((inputs or {}).values()))
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            history.append([t, *fmu.getReal([vr[k] for k in outputs])])
            for h, changes in steps:
                fmu.setReal([vr[k] for k in changes], list(changes.values()))
                fmu.doStep(t, h)
                t += h
                history.append([t, *fmu.getReal([vr[k] for k in outputs])])
        status, message = "converged", ""
    except FMICallException:
        message = next((line for line in reversed(log) if "[ERROR]" in line), log[-1] if log else "")
        status = "limit point" if "limit point" in message else "refused"
    finally:
        opened.close()  # the instance: the unpacked folder (ours, not open_fmu's) serves the next run
    wall = time.perf_counter() - start
    table = np.array(history)
    result = {"names": ["t", *outputs], "history": table.tolist()}
    if status == "converged" and not np.all(np.isfinite(table)):
        status, message = "failed", "a NaN in the outputs"
    return Run(status, result, message, wall)


@contextlib.contextmanager
def _captured_log(lines: list[str]):
    """fmpy's default logger prints the FMU's messages to stdout; keep them as lines."""
    buffer = io.StringIO()
    try:
        with contextlib.redirect_stdout(buffer):
            yield
    finally:
        lines.extend(buffer.getvalue().splitlines())


def fmu_output(run: Run, name: str, row: int = -1) -> float:
    """An output after step `row` (0: after initialization), in the FMU's SI units."""
    return run.result["history"][row][run.result["names"].index(name)]


# --- the explicit baseline ------------------------------------------------

def explicit_baseline(h) -> str:
    """The seed paper's explicit Euler update against ours, under the model's own viscous steps h = Δt/η̄,
    at a fiber held at I4 = 1.44 from rest (q = 0). It fails when it diverges, or when it ends farther
    from the relaxed state than 1e-3 of it and 100 times farther than ours (a bounded oscillation)."""
    q_exp, q_imp = 0.0, np.zeros(1)
    relaxed = math.log(BASELINE_I4) / 2
    with np.errstate(over="ignore", invalid="ignore"):
        for k, hk in enumerate(h):
            q_exp = float(explicit_euler_log_viscous_stretch(BASELINE_I4, q_exp, hk))
            q_imp = update_log_viscous_stretch(np.array([BASELINE_I4]), q_imp, hk)
            if not (math.isfinite(q_exp) and abs(q_exp - relaxed) < 1.0):
                return (f"explicit Euler fails: diverges at step {k + 1} of {len(h)} (h = {hk:.3g}; q = {q_exp:.3g}), "
                        f"where ours stays within [0, {relaxed:.4f}] (q = {q_imp[0]:.4f})")
    off_exp, off_imp = abs(q_exp - relaxed), abs(q_imp[0] - relaxed)
    if off_exp > 1e-3 * relaxed and off_exp > 100 * off_imp:
        return (f"explicit Euler fails: after {len(h)} steps (largest h = {max(h):.3g}) it is {off_exp:.3g} from the "
                f"relaxed q = {relaxed:.4f}, ours {off_imp:.1e}")
    return f"explicit Euler holds over {len(h)} steps (largest h = {max(h):.3g}): {off_exp:.1e} from relaxed, ours {off_imp:.1e}"


def time_steps(eta: float) -> Callable[[Run], np.ndarray]:
    """h = Δt/η̄ of a full-field run's time steps, from its time series (it samples every step)."""
    def steps(run: Run) -> np.ndarray:
        dt = np.diff(np.asarray(run.result["time"]["t_s"]))
        return dt[dt > 0] / eta
    return steps


# --- the corners ------------------------------------------------------------

def _peak(run: Run) -> float:
    return run.result["peak_deflection_m"]


def _free_pullin_V_per_m() -> float:
    """The free equibiaxial sheet's pull-in in nominal mode, Ẽ √(ε0 ε_mr/μ) = √(3/4 · 4^(−1/3)) = 0.6874
    (docs/theory.md §4; contractile.verification checks the law against it)."""
    return Material().field_scale_V_per_m() * math.sqrt(0.75 * 4 ** (-1 / 3))


def fiber_modulus(ratio: float):
    def judge(model):
        run, at_one = cli_run(model, PASSIVE, (f"material.mu_feq_ratio={ratio}",)), cli_run(model, PASSIVE)
        if run.status != "converged":
            return run, run.message, False
        peak, default = _peak(run), _peak(at_one)
        if ratio < 1:
            return run, f"bulges more than at mu_feq/mu = 1: {peak * 1e3:.4f} > {default * 1e3:.4f} mm", peak > default
        return run, f"bulges less than at mu_feq/mu = 1, and up: 0 < {peak * 1e3:.4f} < {default * 1e3:.4f} mm", \
            0 < peak < default
    return judge


def viscosity(eta: float):
    def judge(model):
        run = cli_run(model, ACTIVE, (*TRANSIENT, f"material.eta_bar_s={eta}"))
        if run.status != "converged":
            return run, run.message, False
        r = run.result
        peaks = np.asarray(r["time"]["peak_deflection_m"])
        before, final = peaks[0], r["final_relaxed_peak_deflection_m"]
        if eta < 1:
            default = cli_run(model, ACTIVE, TRANSIENT).result
            if not default["t90_s"]:  # the cap: 93 % instantaneous, t90 at the step itself
                ok = abs(peaks[-1] - final) <= 1e-6 * abs(final)
                return run, f"relaxed at the end: {peaks[-1] * 1e3:.6f} mm, relaxed {final * 1e3:.6f} mm", ok
            fast, slow = r["t90_s"] / eta, default["t90_s"] / Material().eta_bar_s
            check = (f"time scales with eta: t90/eta = {fast:.5f}, {slow:.5f} at the default eta "
                     f"({100 * (fast / slow - 1):+.2f} %, held to 2 %)")
            passed = abs(fast / slow - 1) < 0.02
            figures = {"t90_over_eta": fast, "default_t90_over_eta": slow, "wall_s": run.wall_s}
            if model.startswith("fullfield"):  # it samples every time step (time_steps)
                figures["time_steps"] = int(np.count_nonzero(np.diff(r["time"]["t_s"]) > 0))
            if model == "fullfield":  # the reduced shell at the same eta: the model that is to reproduce it
                shell = cli_run("shell", ACTIVE, (*TRANSIENT, f"material.eta_bar_s={eta}")).result["t90_s"] / eta
                check += f"; the shell's {shell:.5f} ({100 * (shell / fast - 1):+.2f} %, held to 2 %)"
                passed &= abs(shell / fast - 1) < 0.02
                figures |= {"shell_t90_over_eta": shell, "shell_vs_fullfield": shell / fast - 1}
            return run, check, passed, {f"eta_{eta:g}": figures}
        instant = before + r["instant_fraction"] * (final - before)
        drift = abs(peaks[-1] - instant) / abs(final - before)
        t90_said = r["t90_s"] is None or (r["t90_s"] == 0 and r["instant_fraction"] >= 0.9)
        return run, (f"frozen over the protocol: the end differs from the instant by {drift:.1e} of the relaxation "
                     f"(held to 1e-3); t90 = {r['t90_s']} (not reached; 0: reached at the step, "
                     f"{100 * r['instant_fraction']:.0f} % instantaneous)"), drift < 1e-3 and t90_said
    return judge


def past_pullin(model):
    run = cli_run(model, VOLTAGE)
    if run.status != "limit point":
        return run, run.message, False
    ratio = run.result["critical_load"] / _free_pullin_V_per_m()
    return run, (f"pull-in at {run.result['critical_load'] / 1e6:.4f} MV/m, {ratio:.4f} of the free equibiaxial "
                 "sheet's closed form (held to [0.80, 1.00]: the clamped rim stiffens)"), 0.80 <= ratio <= 1.0


def below_pullin(model):
    limit = cli_run(model, VOLTAGE)
    field = 0.99 * limit.result["critical_load"] / 1e6 if limit.status == "limit point" else 9.0
    run, passive = cli_run(model, VOLTAGE, (f"zones.0.matrix_field_MV_per_m={field:.6f}",)), cli_run(model, ISOTROPIC)
    if run.status != "converged":
        return run, run.message, False
    return run, (f"at {field:.4f} MV/m the sheet bulges more than passive: {_peak(run) * 1e3:.4f} > "
                 f"{_peak(passive) * 1e3:.4f} mm"), _peak(run) > _peak(passive)


def past_pressure_maximum(model):
    """The snap-through against the classical membrane's pressure maximum p_max (tests/classical_membrane.py):
    the membrane within 1e-3 of it; a model with bending at or above it, by at most 10 %; the cap, a
    lumped model held to its own closed form in tests/test_reduced_cap.py, only inside the path."""
    asked = 3000.0
    # Near the snap-through the sheet is deep: the shell needs 80 elements (20 put it 3.1 % low,
    # 910.1 Pa), the 3D solid the medium mesh (coarse: 17 % high, 1099.9 Pa; docs/extremes.md).
    options = {"shell": ("--nodes", "80"), "fullfield-3d": ("--mesh", "medium")}.get(model, ())
    run = cli_run(model, ISOTROPIC, (f"load.pressure_Pa={asked}",), options)
    if run.status != "limit point":
        return run, run.message, False
    p, p_max = run.result["critical_load"], CLASSICAL.classical_pressure_maximum_Pa()
    ratio = p / p_max
    figures = {"snap_through": {"pressure_Pa": p, "of_classical": ratio, "classical_Pa": p_max}}
    if model == "membrane":
        return run, f"snap-through at {p:.2f} Pa, {ratio - 1:+.1e} from the classical {p_max:.2f} Pa (held to 1e-3)", \
            abs(ratio - 1) < 1e-3, figures
    if model == "cap":
        return run, f"snap-through at {p:.2f} Pa ({ratio - 1:+.1%} from the classical membrane's; a lumped model)", \
            100 < p < asked, figures
    return run, (f"snap-through at {p:.2f} Pa, {ratio:.4f} x the classical membrane's {p_max:.2f} Pa "
                 "(held to [1, 1.1]: bending stiffens)"), 1.0 <= ratio <= 1.1, figures


def slenderness(ratio: float):
    thickness_mm, pressure = 10 * ratio, 100 * (10 * ratio) / 0.5  # the same p R/(mu H) as the catalog's 100 Pa
    overrides = (f"geometry.thickness_mm={thickness_mm:g}", f"load.pressure_Pa={pressure:g}")

    def judge(model):
        run = cli_run(model, ACTIVE, overrides)
        if run.status != "converged":
            return run, run.message, False
        membrane = cli_run("membrane", ACTIVE, overrides)
        w, wm = _peak(run) / 0.01, _peak(membrane) / 0.01
        if model in ("membrane", "cap"):
            return run, f"w/R = {w:.4f}: bulged, and below the radius", 0 < w < 1
        if ratio < 0.05 and model == "fullfield-3d":  # 128 hexahedra: its own mesh error dominates
            w5, wm5 = _peak(cli_run(model, ACTIVE)), _peak(cli_run("membrane", ACTIVE))
            return run, (f"towards the thin limit: w/R = {w:.5f} is {100 * (w / wm - 1):+.2f} % from the membrane "
                         f"rung's, closer than at H/R = 0.05 ({100 * (w5 / wm5 - 1):+.2f} %)"), \
                abs(w / wm - 1) < abs(w5 / wm5 - 1)
        if ratio < 0.05:
            return run, (f"thin limit: w/R = {w:.5f} within 3 % of the membrane rung's {wm:.5f} "
                         f"({100 * (w / wm - 1):+.2f} %)"), abs(w / wm - 1) < 0.03
        return run, (f"thick: bending carries load, w/R = {w:.4f} below the membrane rung's {wm:.4f} "
                     f"({100 * (w / wm - 1):+.1f} %)"), 0 < w < wm
    return judge


def pressure_sign(pressure: float):
    def judge(model):
        run = cli_run(model, ISOTROPIC, (f"load.pressure_Pa={pressure:g}",))
        if model in ("cap", "membrane"):
            said = f"must be >= 1e-06 Pa for the {model} rung"
            return run, f"refused by name: {run.message[:120]}...", run.status == "refused" and said in run.message
        if run.status != "converged":
            return run, run.message, False
        if pressure == 0:
            return run, f"flat: peak {_peak(run):.2e} m (held to 1e-12 m)", abs(_peak(run)) < 1e-12
        up = _peak(cli_run(model, ISOTROPIC, (f"load.pressure_Pa={-pressure:g}",)))
        asym = -_peak(run) / up - 1
        tol, why = (0.005, "order (H kappa)^2 on a shell") if model == "shell" else (1e-3, "the solid's faces keep J = 1")
        return run, (f"bulges down {-_peak(run) * 1e3:.5f} mm, as far as up ({up * 1e3:.5f} mm) to {100 * asym:+.4f} % "
                     f"(held to {100 * tol:g} %: {why})"), _peak(run) < 0 and abs(asym) < tol, \
            {f"pressure_{pressure:g}": {"asymmetry": asym}}
    return judge


def cli_corners(model: str) -> list[Corner]:
    bending = model.startswith("fullfield") or model == "shell"
    time_steps_of = time_steps(1e-4) if model == "fullfield" else (lambda run: None)
    return [
        Corner(model, "mu_feq/mu = 0 (no equilibrium fiber)", "converged", fiber_modulus(0.0)),
        Corner(model, "mu_feq/mu = 100", "converged", fiber_modulus(100.0)),
        Corner(model, "eta_bar = 1e-4 s, time protocol", "converged", viscosity(1e-4), time_steps_of),
        Corner(model, "eta_bar = 1e4 s, time protocol", "converged", viscosity(1e4)),
        Corner(model, "matrix field 0.99 x its pull-in (nominal)", "converged", below_pullin),
        Corner(model, "matrix field 10 MV/m, past pull-in (nominal)", "limit point", past_pullin),
        Corner(model, "pressure 3000 Pa, past the pressure maximum", "limit point", past_pressure_maximum,
               in_suite=model != "fullfield-3d"),  # 3D medium: about 100 s
        Corner(model, "H/R = 0.01 (p R/(mu H) of the catalog)", "converged", slenderness(0.01)),
        Corner(model, "H/R = 0.2 (p R/(mu H) of the catalog)", "converged", slenderness(0.2)),
        Corner(model, "pressure -10 Pa", "converged" if bending else "refused", pressure_sign(-10.0)),
        Corner(model, "pressure 0", "converged" if bending else "refused", pressure_sign(0.0)),
    ]


# --- the FMU's corners -------------------------------------------------------

def fmu_relaxed_step(model):
    """One communication step of 100 eta_bar after a fiber-field step: the relaxed state at once."""
    eta = 0.01
    run = fmu_run(model, {"eta_bar": eta}, {"fiber_field": 0.0}, [(1e-3, {"fiber_field": 12e6}), (100 * eta, {})]
                  + [(100 * eta, {})] * 3)
    if run.status != "converged":
        return run, run.message, False
    after, later = fmu_output(run, "peak_deflection", 2), fmu_output(run, "peak_deflection", -1)
    return run, (f"a step of 100 eta lands on the relaxed state: {after * 1e3:.6f} mm, three more give "
                 f"{later * 1e3:.6f} mm (held to 1e-6 relative)"), abs(after - later) <= 1e-6 * abs(later)


def fmu_viscosity(eta: float):
    def judge(model):
        steps = [(1e-3, {"fiber_field": 12e6})] + [(1e-3, {})] * 20
        run = fmu_run(model, {"eta_bar": eta}, {"fiber_field": 0.0}, steps)
        if run.status != "converged":
            return run, run.message, False
        peaks = np.array([row[run.result["names"].index("peak_deflection")] for row in run.result["history"]])
        change, later = abs(peaks[1] - peaks[0]), abs(peaks[-1] - peaks[1])
        if eta < 1:
            return run, (f"relaxed within the first 1 ms step (10 eta): the next 20 move the peak by {later:.1e} m, "
                         f"{later / change:.1e} of the step's change (held to 1e-3; e^-10 = 4.5e-5 at small strain)"), \
                later < 1e-3 * change
        return run, (f"frozen: after the instant {change * 1e3:.4f} mm, 20 ms move it by {later:.1e} m "
                     "(held to 1e-4 of the instant)"), later < 1e-4 * change
    return judge


def fmu_jump(input_name: str, value: float, scene: str, start: dict | None = None):
    def judge(model):
        run = fmu_run(model, None, start, [(1e-3, {})] * 3 + [(1e-3, {input_name: value})], scene=scene)
        said = "on the way to pressure"
        return run, f"an error that names the inputs and the limit: {run.message[:150]}...", \
            run.status == "limit point" and said in run.message and f"{input_name} = {value:g}" in run.message
    return judge


def fmu_pressure(pressure: float, fiber_field: float = 0.0):
    def judge(model):
        run = fmu_run(model, None, {"pressure": pressure, "fiber_field": fiber_field})
        rung = FMU_MODELS[model]
        if rung in ("cap", "membrane"):
            cli = cli_run(rung, ISOTROPIC, (f"load.pressure_Pa={pressure:g}",)).message
            rule = cli[cli.index("must be"):]
            return run, f"refused in the CLI's words: {run.message[:120]}...", run.status == "refused" and rule in run.message
        if run.status != "converged":
            return run, run.message, False
        peak = fmu_output(run, "peak_deflection")
        if pressure == 0:
            return run, f"flat: peak {peak:.1e} m (held to 1e-12 m)", abs(peak) < 1e-12
        up = fmu_output(fmu_run(model, None, {"pressure": -pressure, "fiber_field": fiber_field}), "peak_deflection")
        asym = -peak / up - 1
        return run, (f"bulges down {-peak * 1e3:.5f} mm, as far as up ({up * 1e3:.5f} mm) to {100 * asym:+.3f} % "
                     "(held to 0.5 %, as the shell rung)"), peak < 0 and abs(asym) < 0.005
    return judge


def fmu_flat_and_pulled(model):
    """A flat sheet whose circumferential fibers contract goes into radial compression: the shell
    reports the instability on the way to the asked field, the membrane refuses the pressure."""
    run = fmu_run(model, None, {"pressure": 0.0, "fiber_field": 12e6})
    if FMU_MODELS[model] in ("cap", "membrane"):
        return run, f"refused: {run.message[:100]}...", run.status == "refused" and "must be >= 1e-06 Pa" in run.message
    return run, f"an error at initialization naming the compression: {run.message[:170]}...", \
        run.status == "limit point" and "smallest principal stress there -" in run.message


def fmu_corners(model: str) -> list[Corner]:
    bending = FMU_MODELS[model] == "shell"
    relaxed_steps = lambda run: np.array([1e-3, 1.0, 1.0, 1.0, 1.0]) / 0.01  # noqa: E731 (the steps fmu_relaxed_step takes)
    return [
        Corner(model, "communication step 100 eta_bar", "converged", fmu_relaxed_step, relaxed_steps),
        Corner(model, "eta_bar = 1e-4 s, 1 ms steps", "converged", fmu_viscosity(1e-4),
               lambda run: np.full(21, 1e-3 / 1e-4)),
        Corner(model, "eta_bar = 1e4 s, 1 ms steps", "converged", fmu_viscosity(1e4)),
        Corner(model, f"matrix field 5 -> 20 MV/m in one step, past pull-in ({VOLTAGE})", "limit point",
               fmu_jump("matrix_field", 20e6, VOLTAGE, {"matrix_field": 5e6})),
        Corner(model, "pressure 100 -> 3000 Pa in one step, past the maximum", "limit point",
               fmu_jump("pressure", 3000.0, DEFAULT_SCENE)),
        Corner(model, "pressure -10 Pa, fiber field 0", "converged" if bending else "refused", fmu_pressure(-10.0)),
        Corner(model, "pressure 0, fiber field 0", "converged" if bending else "refused", fmu_pressure(0.0)),
        Corner(model, "pressure 0, fiber field 12 MV/m", "limit point" if bending else "refused",
               fmu_flat_and_pulled),
    ]


def corners(only: str | None = None) -> list[Corner]:
    out = [c for m in CLI_MODELS for c in cli_corners(m)] + [c for m in FMU_MODELS for c in fmu_corners(m)]
    return [c for c in out if only is None or c.model == only]


# --- the table ----------------------------------------------------------------

BEGIN, END = "<!-- extremes: begin -->", "<!-- extremes: end -->"
RECORD = "extremes"  # docs/data/extremes.json: the outcomes, the machine and the command
DATA_DIR = Path(__file__).resolve().parents[1] / "docs" / "data"


def record_data(rows: list[tuple[Corner, Outcome]]) -> dict:
    """What the record holds: every corner's outcome, and the figures docs/ quotes, by model."""
    figures: dict = {}
    for corner, outcome in rows:
        figures.setdefault(corner.model, {}).update(outcome.figures)
    return {"corners": [{"model": c.model, "input": c.input, "expect": c.expect, "status": o.status, "check": o.check,
                         "baseline": o.baseline, "passed": o.passed, "wall_s": o.wall_s, "bound_s": o.bound_s}
                        for c, o in rows],
            "figures": figures}


def markdown(record: dict) -> str:
    """The table of docs/validation.md, from the record (docs/data/extremes.json)."""
    machine = record["machine"]
    lines = [BEGIN, "", f"Generated by `python benchmarks/extremes.py --markdown docs/validation.md` from "
             f"docs/data/{RECORD}.json ({record['date']}); held by `tests/test_extremes.py`. Wall time of the corner's "
             f"own run on {machine['cpu']} ({machine['cores']} cores, shared: load average "
             f"{machine['load_average_1min']:.1f} at the end of the run), its bound beside it; the first run of a "
             "model includes its imports and code generation, an FMU's build is not timed.", "",
             "| model | input | outcome | check | wall [s] (bound) |", "|---|---|---|---|---|"]
    for row in record["data"]["corners"]:
        check = row["check"].replace("|", "/") + (f"; **baseline**: {row['baseline']}" if row["baseline"] else "")
        mark = "" if row["passed"] else " **(FAILS)**"
        lines.append(f"| {row['model']} | {row['input']} | {row['status']}{mark} | {check} | "
                     f"{row['wall_s']:.2f} ({row['bound_s']:g}) |")
    return "\n".join(lines + ["", END])


def write_markdown(path: Path, record: dict) -> None:
    """Replace the extremes table in `path` (or append it) with the record's."""
    text, table = path.read_text(), markdown(record)
    text = text[:text.index(BEGIN)] + table + text[text.index(END) + len(END):] if BEGIN in text else \
        text.rstrip() + "\n\n## The extremes suite\n\n" + table + "\n"
    path.write_text(text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", help="replace the extremes table in this file")
    parser.add_argument("--only", choices=[*CLI_MODELS, *FMU_MODELS], help="run one model's corners (no record)")
    parser.add_argument("--from-record", action="store_true",
                        help="run nothing: write --markdown's table from the committed docs/data/extremes.json")
    args = parser.parse_args(argv)
    if args.from_record:
        write_markdown(Path(args.markdown), json.loads((DATA_DIR / f"{RECORD}.json").read_text()))
        return 0
    rows = []
    for corner in corners(args.only):
        outcome = corner.run()
        rows.append((corner, outcome))
        print(f"{corner.id:75s} {outcome.status:12s} {'ok  ' if outcome.passed else 'FAIL'} {outcome.wall_s:6.2f} s  "
              f"{outcome.check}{'  | ' + outcome.baseline if outcome.baseline else ''}", flush=True)
    if args.only is None:
        from record import write_record

        path = write_record(RECORD, record_data(rows))
        print(f"wrote {path}")
        if args.markdown:
            write_markdown(Path(args.markdown), json.loads(path.read_text()))
    return 0 if all(outcome.passed for _, outcome in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
