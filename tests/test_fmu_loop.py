"""The default FMU under moving inputs, as a host runs it, against the CasADi model integrated by IDAS
at a tight tolerance (consistency: the same DAE, another integrator). The FMU runs at its default
tolerance; every input is held over a communication step (zero-order hold) in both.

Protocols: the fiber field 6 + 6 sin(2π 2 t) MV/m, and the pressure ramped from 100 Pa by
1,100 Pa per 3 s (towards the limit point), set at every step of 1 ms or 10 ms (Co-Simulation),
or fed to fmpy's Model Exchange loop (CVode) as the same held samples.
"""

from __future__ import annotations

import casadi as ca
import fmpy
import numpy as np
import pytest

from contractile.fmu.build import build
from contractile.fmu.host import open_fmu
from contractile.reduced.dae import build as build_reduced
from contractile.reduced.dae import instant_state
from contractile.reduced.ladder import OUTPUT_NAMES
from contractile.scene import DEFAULT_SCENE, load_scene

DURATION_S = 0.5
PROTOCOLS = {
    "sine": lambda t: np.column_stack([np.full_like(t, 100.0), np.zeros_like(t), 6e6 + 6e6 * np.sin(4 * np.pi * t)]),
    "ramp": lambda t: np.column_stack([100.0 + 1100.0 * t / 3.0, np.zeros_like(t), np.full_like(t, 12e6)]),
}
PEAK = OUTPUT_NAMES.index("peak_deflection")


@pytest.fixture(scope="module")
def default_fmu(tmp_path_factory):
    return build(load_scene(DEFAULT_SCENE), tmp_path_factory.mktemp("loop") / "default.fmu")


@pytest.fixture(scope="module")
def casadi_model():
    from contractile.fmu.build import DEFAULT_NODES
    from contractile.reduced.ladder import DEFAULT_RUNG

    return build_reduced(load_scene(DEFAULT_SCENE), nodes=DEFAULT_NODES[DEFAULT_RUNG], steady=False, rung=DEFAULT_RUNG)


def held_reference(model, t, u) -> np.ndarray:
    """The peak at t[1:] with u[k] held over [t[k], t[k+1]]: each change followed by continuation
    of the equilibrium (q held), then IDAS at rtol 1e-11."""
    alg = ca.Function("g", [model.dae["z"], model.dae["x"], model.dae["p"]], [model.dae["alg"]])
    solve = ca.rootfinder("jump", "newton", alg, {"abstol": 1e-13})
    x, z = model.x0, instant_state(load_scene(DEFAULT_SCENE), model)
    step = model.integrator([0.0, t[1] - t[0]], {"abstol": 1e-12, "reltol": 1e-11})
    current, peaks = np.asarray(model.u0, dtype=float), []
    for k in range(len(t) - 1):
        for tau in (np.linspace(0.25, 1.0, 4) if np.any(u[k] != current) else ()):
            z = np.array(solve(z, x, current + tau * (u[k] - current))).ravel()
        current = u[k]
        out = step(x0=x, z0=z, p=current)
        x, z = np.array(out["xf"]).ravel(), np.array(out["zf"]).ravel()
        peaks.append(float(np.array(model.outputs(x, z, current)).ravel()[PEAK]))
    return np.array(peaks)


def co_simulation(path, t, u) -> np.ndarray:
    with open_fmu(path, instance="loop") as opened:
        fmu = opened.slave
        fmu.setupExperiment(startTime=0.0)  # the FMU's default tolerance, as hosts run it
        fmu.setReal([1, 2, 3], list(u[0]))
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        peaks = []
        for k in range(len(t) - 1):
            fmu.setReal([1, 2, 3], list(u[k]))
            fmu.doStep(t[k], t[k + 1] - t[k])
            peaks.append(fmu.getReal([11, 12, 13, 14, 15, 16])[0])
        fmu.terminate()
    return np.array(peaks)


def model_exchange(path, t, u) -> np.ndarray:
    """fmpy's ME loop with CVode; the samples held: each value repeated at the next time stamp.
    fmpy records both sides of an input's switch; the row before it is the held value's end."""
    rows = [(t[0], *u[0])]
    for k in range(1, len(t)):
        rows += [(t[k], *u[k - 1]), (t[k], *u[k])]
    signal = np.array(rows, dtype=[("time", float), ("pressure", float), ("matrix_field", float), ("fiber_field", float)])
    result = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", input=signal, stop_time=t[-1],
                               output_interval=t[1] - t[0], output=["peak_deflection"])
    before = np.searchsorted(result["time"], t[1:] - 1e-12 * t[-1], side="right")
    assert np.allclose(result["time"][before], t[1:])
    return result["peak_deflection"][before]


@pytest.mark.slow
@pytest.mark.parametrize("protocol", sorted(PROTOCOLS))
@pytest.mark.parametrize("interface, h", [("CoSimulation", 1e-3), ("CoSimulation", 1e-2), ("ModelExchange", 1e-2)])
def test_the_fmu_follows_moving_inputs_within_1e_4_of_idas(default_fmu, casadi_model, protocol, interface, h):
    t = np.arange(round(DURATION_S / h) + 1) * h
    u = PROTOCOLS[protocol](t)
    expected = held_reference(casadi_model, t, u)
    got = (co_simulation if interface == "CoSimulation" else model_exchange)(default_fmu, t, u)
    relative = np.abs(got - expected) / np.abs(expected)
    assert relative.max() < 1e-4, (relative.max(), int(relative.argmax()))
    assert np.ptp(expected) > 0.02 * np.abs(expected).max()  # the inputs do move the sheet


@pytest.mark.slow
def test_reduced_native_follows_the_same_inputs_as_the_fmu(default_fmu, casadi_model):
    """contractile.reduced.native.follow, the FMU's C from Python, with the inputs as samples and as a
    function of time: the FMU's numbers, and IDAS's to 1e-4."""
    from contractile.fmu.build import DEFAULT_NODES
    from contractile.reduced.ladder import DEFAULT_RUNG
    from contractile.reduced.native import NativeModel

    h = 1e-2
    t = np.arange(round(DURATION_S / h) + 1) * h
    u = PROTOCOLS["sine"](t)
    model = NativeModel(load_scene(DEFAULT_SCENE), nodes=DEFAULT_NODES[DEFAULT_RUNG])
    sampled = model.follow(t, u)["peak_deflection_m"]
    called = model.follow(t, lambda time: PROTOCOLS["sine"](np.array([time]))[0])["peak_deflection_m"]
    assert np.array_equal(sampled, called)
    assert np.allclose(sampled, co_simulation(default_fmu, t, u), rtol=1e-12, atol=0)
    assert np.abs(sampled / held_reference(casadi_model, t, u) - 1).max() < 1e-4
