"""The FMU near its limit point, as hosts run it: refusals a host recovers from, and a margin it can trust.

Two scenes in nominal (voltage) mode, both meeting pull-in under a rising matrix field:
- quasi-static: circle-isotropic-matrix10-voltage (no viscous states), the membrane rung at N = 40;
- viscous: circle-circumferential-fiber12 with the field in nominal mode through the matrix
  (RAMP_V_PER_M_S from 0), the membrane rung at N = 20: its 20 viscous states creep as the field
  rises, so that the pull-in field depends on the ramp (11.45 MV/m at this one).

docs/fmu.md ("Statuses") says which status each refusal returns and which reading of the
standard that is.
"""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from contractile.fmu.host import open_fmu

QUASI_STATIC = ("circle-isotropic-matrix10-voltage", ())
VISCOUS = ("circle-circumferential-fiber12",
           ("load.field_mode=nominal", "zones.0.fiber_field_MV_per_m=0", "zones.0.matrix_field_MV_per_m=0"))
NODES = {QUASI_STATIC: 40, VISCOUS: 20}
RAMP_V_PER_M_S = 12e6
MATRIX, PEAK, MARGIN, STATE = 2, 11, 16, 1000
DISCARD = 2


def _fmu(built_fmu, scene, version):
    name, overrides = scene
    return built_fmu(name, version, nodes=NODES[scene], overrides=overrides)


class Host:
    """One instance behind the few calls these tests make, in FMI 2 or 3, CS or ME."""

    def __init__(self, path, version: int, model_exchange: bool = False):
        self.opened = open_fmu(path, "ModelExchange" if model_exchange else "CoSimulation", "host", instantiate=False)
        self.version, self.n, self.fmu = version, self.opened.description.numberOfContinuousStates, self.opened.slave
        self.fmu.instantiate(loggingOn=True)  # fmpy's logger prints "[DISCARD] message" to stdout

    def start(self, field: float = 0.0):
        self.set([MATRIX], [field])
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        return self

    def get(self, vrs):
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def set(self, vrs, values):
        return self.fmu.setReal(vrs, values) if self.version == 2 else self.fmu.setFloat64(vrs, values)

    def step(self, t: float, h: float) -> int:
        """doStep's status: 0, or the status of its refusal."""
        try:
            self.fmu.doStep(t, h)
            return 0
        except FMICallException as refused:
            return refused.status

    def last_successful_time(self) -> float:
        """fmi2GetRealStatus(fmi2LastSuccessfulTime); FMI 3 returns it from fmi3DoStep, which fmpy
        does not pass on, so the same number is read there as time (value reference 0)."""
        return self.fmu.getRealStatus(2) if self.version == 2 else self.fmu.getFloat64([0])[0]

    def states(self) -> np.ndarray:
        """The continuous states, as their variables (CS and ME alike; reading them solves nothing)."""
        return np.array(self.get([STATE + i for i in range(self.n)]))

    def end(self):
        """Terminate, free, and remove the unpacked folder (that even if terminate is refused)."""
        try:
            self.fmu.terminate()
        finally:
            self.opened.close()


def _ramp_to_the_limit(host: Host, h: float = 1e-3, shortest: float = 1e-7):
    """A master with step control: the field is the ramp's value at the end of each step (the source
    computed first, as in a Gauss-Seidel scheme); a Discard halves the step, a success lets it grow
    back. Returns the last accepted time and field and the number of Discards, once the step that
    would cross the limit is shorter than `shortest`. Every Discard must leave the state where it was."""
    t, step, discards = 0.0, h, 0
    while step >= shortest:
        before = host.get([PEAK, MARGIN])
        field = RAMP_V_PER_M_S * (t + step)
        host.set([MATRIX], [field])
        status = host.step(t, step)
        if status == 0:
            t += step
            step = min(h, 2 * step)
            continue
        assert status == DISCARD
        discards += 1
        assert host.last_successful_time() == t  # the state stays where the refused step began
        host.set([MATRIX], [RAMP_V_PER_M_S * t])  # the inputs it holds: reading them solves nothing
        assert host.get([PEAK, MARGIN]) == before  # bitwise: nothing moved
        step /= 2
    return t, RAMP_V_PER_M_S * t, discards


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_a_step_past_pullin_is_discarded_and_a_shorter_step_goes_on_to_the_end(built_fmu, version, capfd):
    """Quasi-static: the field ramps past pull-in. The step that crosses it returns Discard, the
    state stays, shorter steps succeed up to the limit; the host then holds the field there and
    the run reaches its end, and terminate and free follow."""
    host = Host(_fmu(built_fmu, QUASI_STATIC, version), version).start()
    t, field, discards = _ramp_to_the_limit(host)
    assert discards >= 10
    assert "[DISCARD] doStep from t = " in capfd.readouterr().out  # logged with its status, naming the limit
    from classical_membrane import classical_pull_in_V_per_m

    assert field == pytest.approx(classical_pull_in_V_per_m(), rel=2e-4)  # the membrane rung at N = 40 meets it
    end = t + 0.1
    while t < end - 1e-12:  # held at the limit (no creep here), to the end of the run
        assert host.step(t, min(1e-3, end - t)) == 0
        t += min(1e-3, end - t)
    assert host.get([MARGIN])[0] > 0
    host.end()


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_a_step_across_the_creeps_limit_is_discarded_and_a_shorter_one_succeeds(built_fmu, version, capfd):
    """Viscous: the field held where the creep carries the sheet to pull-in within 0.1 s. A 10 ms step
    across that instant returns Discard with the state kept; one ending before it succeeds."""
    host = Host(_fmu(built_fmu, VISCOUS, version), version).start()
    t = 0.0
    for _ in range(90):  # the ramp to 10.8 MV/m in 0.9 s
        host.set([MATRIX], [RAMP_V_PER_M_S * (t + 1e-2)])
        assert host.step(t, 1e-2) == 0
        t += 1e-2
    held, before = host.get([MATRIX])[0], host.get([PEAK, MARGIN, STATE])
    h, statuses = 0.2, []
    while True:  # 11.39 MV/m from t on (not read before the step): below the instant pull-in, above the relaxed one
        host.set([MATRIX], [held * 1.055])
        status = host.step(t, h)
        statuses.append(status)
        if status == 0:
            break
        assert status == DISCARD and host.last_successful_time() == t
        host.set([MATRIX], [held])  # the inputs the kept state holds: reading solves nothing
        assert host.get([PEAK, MARGIN, STATE]) == before  # bitwise
        h /= 2
    assert statuses[0] == DISCARD and statuses[-1] == 0 and h < 0.2
    logged = capfd.readouterr().out  # the creep meets the limit: an unstable check, or a stage that cannot converge
    assert "the state returns to t = 0.9 s, where this step began" in logged, logged
    host.end()


def _me_ramp(path, version, stop_time):
    """fmpy's own Model Exchange loop (CVode) on the field ramp, with an instance of ours, so that
    it can be inspected (and freed) after a refusal. Returns (result or the exception, host)."""
    host = Host(path, version, model_exchange=True)
    t = np.linspace(0.0, 1.5, 15001)
    signal = np.array(list(zip(t, RAMP_V_PER_M_S * t)), dtype=[("time", float), ("matrix_field", float)])
    try:
        # the unpacked folder, not the .fmu: fmpy would unpack it again and, when the run raises, leave that
        result = fmpy.simulate_fmu(host.opened.unpacked, fmi_type="ModelExchange", input=signal, stop_time=stop_time,
                                   output_interval=1e-4, output=["peak_deflection", "pullin_margin"],
                                   fmu_instance=host.fmu, terminate=False)
    except (FMICallException, RuntimeError) as refused:  # the FMU's Discard, or CVode stopping on it
        result = refused
    return result, host


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the Discard raised in CVode's callback
def test_model_exchange_under_cvode_meets_pullin_named_and_completes_just_below_it(built_fmu, version, capfd):
    """Past pull-in, the FMU returns Discard from the call that finds no equilibrium (GetDerivatives
    at a trial state of CVode's, or a read at the field fmpy sets), the run stops with the limit
    named, and the instance is alive: its states read, it terminates and frees. fmpy's right-hand
    side raises on the Discard inside CVode's callback, where ctypes turns it into a failed
    evaluation, so CVode stops there (it would retry a shorter step on a recoverable flag, which
    fmpy does not return); or a read outside it stops the run first. A ramp ending at 0.999 of
    that limit completes."""
    path = _fmu(built_fmu, VISCOUS, version)
    past, host = _me_ramp(path, version, stop_time=1.2)
    assert isinstance(past, RuntimeError) or past.status == DISCARD, past
    message = next(line for line in capfd.readouterr().out.splitlines() if line.startswith("[DISCARD]"))
    limit = float(message.split("no equilibrium of the sheet beyond pressure = 100 Pa, matrix_field = ")[1]
                  .split(" V/m")[0])
    assert 11.3e6 < limit < 11.6e6  # the creep's pull-in on this ramp (CS finds the same: the test above)
    assert np.all(np.isfinite(host.states()))
    host.end()

    below, host = _me_ramp(path, version, stop_time=0.999 * limit / RAMP_V_PER_M_S)
    assert not isinstance(below, Exception), below
    assert below["time"][-1] == pytest.approx(0.999 * limit / RAMP_V_PER_M_S, abs=1e-4)
    assert 0 < below["pullin_margin"][-1] < 0.3 * below["pullin_margin"][0]
    host.end()


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_terminate_and_free_work_from_every_phase(built_fmu, version):
    """Instantiated, in initialization, running, after a Discard, after an Error (an initialization
    that fails), terminated already: terminate returns OK and free leaves the host alive."""
    path = _fmu(built_fmu, QUASI_STATIC, version)
    phases = {
        "instantiated": lambda h: None,
        "initialization": lambda h: h.fmu.setupExperiment(startTime=0.0) or h.fmu.enterInitializationMode()
        if version == 2 else h.fmu.enterInitializationMode(startTime=0.0),
        "running": lambda h: h.start(),
        "discarded": lambda h: (h.start(), h.set([MATRIX], [11e6]), h.step(0.0, 1e-3) == DISCARD or pytest.fail()),
        "failed": lambda h: _fail_initialization(h),
        "terminated": lambda h: (h.start(), h.fmu.terminate()),
    }
    for name, reach in phases.items():
        host = Host(path, version)
        reach(host)
        host.end()


def _fail_initialization(host):
    host.set([MATRIX], [11e6])  # past pull-in from the start: no initial state
    with pytest.raises(FMICallException) as refused:
        host.start(11e6)
    assert refused.value.status == 3  # Error: there is no state to go on from


def _equilibrium_solver(model):
    """z solving alg(x, z, u) = 0 from a guess (CasADi's Newton to 1e-13): the exact equilibrium at
    given states and inputs, computed with none of the FMU's runtime."""
    import casadi as ca

    g = model.alg
    x, z, u = (ca.MX.sym(name, g.size1_in(k)) for k, name in enumerate(("x", "z", "u")))
    return ca.rootfinder("exact", "newton", ca.Function("g", [z, x, u], [g(x, z, u)]), {"abstol": 1e-13})


@pytest.mark.slow
@pytest.mark.consistency
@pytest.mark.parametrize("scene", [QUASI_STATIC, VISCOUS], ids=["quasi-static", "viscous"])
def test_the_margin_after_every_step_is_within_ten_percent_of_the_exact_equilibriums(built_fmu, scene):
    """The field ramped in 1 ms doSteps to 0.999 of the pull-in field of the same ramp (found first by
    the stepping master above). After every doStep, pullin_margin against the margin of the exact
    equilibrium at the FMU's own states and inputs (reduced.dae, CasADi's Newton from the last one,
    numpy's generalized eigensolve): within 10 %, checked at every step and reported at 0.9, 0.99 and
    0.999 of pull-in. The same comparison checks that every accepted state is converged to the FMU's
    tolerance (1e-6, its default): its peak equals the exact equilibrium's to 1e-6 relative. (The
    stage solves aim at 1e-2 of it; near pull-in their error estimate is optimistic, docs/fmu.md.)"""
    from contractile.reduced.dae import build as build_reduced
    from contractile.scene import load_scene

    path = _fmu(built_fmu, scene, 2)
    ramped = Host(path, 2).start()
    limit = _ramp_to_the_limit(ramped)[1]
    ramped.end()
    active = [*scene[1], "zones.0.matrix_field_MV_per_m=1"]  # reduced.dae takes field inputs for an active scene
    model = build_reduced(load_scene(scene[0], active), nodes=NODES[scene], steady=False, rung="membrane")
    solve = _equilibrium_solver(model)
    host = Host(path, 2).start()
    z, t, end = model.z0, 0.0, 0.999 * limit / RAMP_V_PER_M_S
    errors, peaks, at = [], [], {}
    while t < end - 1e-12:
        h = min(1e-3, end - t)
        u = np.array([100.0, RAMP_V_PER_M_S * (t + h), 0.0])
        host.set([MATRIX], [u[1]])
        assert host.step(t, h) == 0
        t += h
        q = host.states() if host.n else np.zeros(0)
        z = np.array(solve(z, q, u)).ravel()
        exact, (peak, margin) = model.pullin_margin(q, z, u), host.get([PEAK, MARGIN])
        errors.append(margin / exact - 1)
        peaks.append(peak / float(np.array(model.outputs(q, z, u)).ravel()[0]) - 1)
        for fraction in (0.9, 0.99):
            if fraction not in at and u[1] >= fraction * limit:
                at[fraction] = (margin, exact)
    at[0.999] = (margin, exact)
    assert max(abs(e) for e in errors) < 0.10, (max(errors, key=abs), at)
    assert max(abs(p) for p in peaks) < 1e-6, max(peaks, key=abs)
    assert at[0.999][1] < 0.3 * at[0.9][1]  # the ramp really approaches the limit: the margin collapses
    host.end()
