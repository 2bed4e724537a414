"""The compiled reduced model (reduced.native) gives the CasADi model's numbers.

It runs the generated C with the FMU's integrator: the load path from the
closed-form guess, the stability check, TR-BDF2. Each check compares it
with the CasADi objects (reduced.steady, reduced.dae) on the same rung.
"""

import numpy as np
import pytest

from contractile import inputs

from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.reduced.dae import step_response
from contractile.reduced import native as native_module
from contractile.reduced.codegen import generate
from contractile.reduced.native import NativeLimit, NativeModel, source_key
from contractile.reduced.steady import solve_steady

SPIRAL = "circle-spiral45-fiber12"
NODES = {"cap": 1, "membrane": 12, "shell": 6}


@pytest.fixture(scope="module", params=["cap", "membrane", "shell"])
def compiled(request):
    rung = request.param
    scene = load_scene(SPIRAL, ["protocol.steady=false"])
    return rung, scene, NativeModel(scene, NODES[rung], rung)


@pytest.mark.slow
def test_the_steady_state_is_the_casadi_models(compiled):
    rung, scene, model = compiled
    native = model.steady()
    state = solve_steady(scene, NODES[rung], rung=rung)
    assert native["peak_deflection_m"] == pytest.approx(state.profile()["z"][0], rel=1e-8)
    assert native["pullin_margin"] > 0


@pytest.mark.slow
def test_other_parameters_of_the_same_structure_continue_from_the_compiled_ones(compiled):
    """Geometry, material and loads are inputs: the load path continues θ from the compiled defaults."""
    rung, _, model = compiled
    other = load_scene(SPIRAL, ["geometry.thickness_mm=0.7", "material.mu_kPa=14", "load.pressure_Pa=160",
                                "zones.0.fiber_field_MV_per_m=9", "protocol.steady=false"])
    assert model.steady(other)["peak_deflection_m"] == pytest.approx(
        solve_steady(other, NODES[rung], rung=rung).profile()["z"][0], rel=1e-8)


@pytest.mark.consistency
@pytest.mark.slow
def test_the_time_response_is_the_casadi_models(compiled):
    """The compiled path's time response is the CasADi model's.
    """
    rung, scene, model = compiled
    native = model.step_response()["metrics"]
    idas = step_response(scene, NODES[rung], rung=rung)["metrics"]
    assert native["instant_fraction"] == pytest.approx(idas["instant_fraction"], abs=1e-6)
    for key in ("t63_s", "t90_s"):
        assert native[key] == pytest.approx(idas[key], rel=1e-3, abs=1e-6)
    assert native["final_relaxed_peak_deflection_m"] == pytest.approx(idas["final_relaxed_peak_deflection_m"], rel=1e-8)


@pytest.mark.slow
def test_a_warm_steady_state_is_the_cold_one(compiled):
    """steady(warm=True) continues from the last steady state (a host's next case): the same
    equilibrium as the load path from its start, for other parameters, loads and spiral angles."""
    rung, _, model = compiled
    others = [load_scene(SPIRAL, [f"fibers.angle_deg={angle}", f"material.mu_feq_ratio={ratio}", f"load.pressure_Pa={p}"])
              for angle, ratio, p in ((45, 1, 100), (20, 3, 120), (70, 0.5, 80), (0, 5, 100))]
    cold = [model.steady(scene)["peak_deflection_m"] for scene in others]
    model.steady(others[0])
    warm = [model.steady(scene, warm=True)["peak_deflection_m"] for scene in others]
    assert warm == pytest.approx(cold, rel=1e-8)
    assert len(set(cold)) == len(cold)  # four different states


@pytest.mark.slow
def test_a_steady_state_from_a_kept_start_depends_on_the_start_alone(compiled):
    """steady(start=relaxed_start()) (a sweep's case): bit for bit the same whatever the model solved
    before, the cold equilibrium to 1e-8, and its counts its own (the start's left out)."""
    rung, _, model = compiled
    others = [load_scene(SPIRAL, [f"fibers.angle_deg={angle}", f"material.mu_feq_ratio={ratio}", f"load.pressure_Pa={p}"])
              for angle, ratio, p in ((45, 1, 100), (20, 3, 120), (70, 0.5, 80), (0, 5, 100))]
    start = model.relaxed_start()
    cold = [model.steady(scene)["peak_deflection_m"] for scene in others]
    first = [(model.steady(scene, start=start), model.counters()) for scene in others]
    model.steady(others[2])
    again = [(model.steady(scene, start=start), model.counters()) for scene in reversed(others)][::-1]
    assert first == again
    assert all(counts["residuals"] > 0 for _, counts in first)
    model.steady(start=start)  # its own scene: no way to go, so the counts are the move's, not the start's
    assert model.counters()["residuals"] < start.counts["residuals"]
    assert [o["peak_deflection_m"] for o, _ in first] == pytest.approx(cold, rel=1e-8)


@pytest.mark.slow
def test_another_structure_is_refused_by_name(compiled):
    _, _, model = compiled
    with pytest.raises(ValueError, match="circle-radial-fiber12.*another structure"):
        model.steady(load_scene("circle-radial-fiber12"))


def test_a_cached_model_is_found_without_generating_its_c(compiled, monkeypatch):
    """The cache finds the library by source_key: a model of the same scene (another protocol) generates
    nothing and gives the same steady state; the key follows the scene's material, not its protocol; and
    the state is laid out as the generated C lays it out."""
    rung, scene, model = compiled
    generated = generate(scene, NODES[rung], rung, angle_parameter=True)
    assert list(model.order) == list(generated.order) and model.n_w == generated.n_w
    monkeypatch.setattr(native_module, "generate", lambda *args, **kwargs: pytest.fail("generated a cached model's C"))
    steady = load_scene(SPIRAL)
    assert NativeModel(steady, NODES[rung], rung).steady()["peak_deflection_m"] == model.steady()["peak_deflection_m"]
    assert source_key(steady, NODES[rung], rung, 1) == source_key(scene, NODES[rung], rung, 1)
    assert source_key(load_scene(SPIRAL, ["material.mu_feq_ratio=2"]), NODES[rung], rung, 1) != \
        source_key(scene, NODES[rung], rung, 1)


@pytest.mark.slow
def test_beyond_pullin_the_runtime_names_the_last_stable_field():
    scene = load_scene("circle-isotropic-matrix10-voltage")
    model = NativeModel(scene, 12, "membrane")
    with pytest.raises(NativeLimit, match=r"matrix_field = 9\.\d+e\+06 V/m.*limit point"):
        model.steady()
    below = load_scene("circle-isotropic-matrix10-voltage", ["zones.0.matrix_field_MV_per_m=8"])
    assert model.steady(below)["peak_deflection_m"] == pytest.approx(
        solve_steady(below, 12, rung="membrane").profile()["z"][0], rel=1e-8)


@pytest.mark.slow
def test_parameters_outside_the_compiled_range_are_refused_by_name(compiled):
    _, _, model = compiled
    with pytest.raises(ValueError, match="eta_bar = 1e-06 s is outside"):
        model.steady(load_scene(SPIRAL, ["material.eta_bar_s=1e-6"]))
    rung = model.rung
    if inputs.pressure_rule(rung):  # contractile.inputs: the CLI's and the FMU's rule and words
        with pytest.raises(ValueError, match=f"pressure = 0 Pa must be >= 1e-06 Pa for the {rung} rung"):
            model.steady(load_scene(SPIRAL, ["load.pressure_Pa=0"]))
    with pytest.raises(ValueError, match="fiber_field = -1 V/m must lie in"):
        model.follow([0.0, 1e-3], [[100.0, 0.0, -1.0]] * 2)


@pytest.mark.slow
def test_the_averaged_uniform_sheet_is_the_casadi_models_in_time():
    """Six fiber families, two layers each: the viscous states are not in the stage order (the
    case that found the generator pairing them wrongly)."""
    scene = load_scene("circle-fiber12", ["protocol.steady=false"])
    native = NativeModel(scene, 6, "shell", families=6).step_response()["metrics"]
    idas = step_response(scene, 6, rung="shell", families=6)["metrics"]
    assert native["instant_fraction"] == pytest.approx(idas["instant_fraction"], abs=1e-6)
    assert native["final_relaxed_peak_deflection_m"] == pytest.approx(idas["final_relaxed_peak_deflection_m"], rel=1e-8)


def test_a_hosts_first_input_change_is_a_guess_not_a_continuation():
    """The fiber sine sampled at 1 ms from its start: the loop's first input change, a small
    fraction of the initialization's jump to the start inputs and along it, starts from that
    fraction of its state change (a guess, corrected with the kept factorization), with no stage
    Jacobian and no factorization of its own, as the changes after it (docs/fmu.md, "Where the time
    goes", item 9). The counts of the loop with that step less those of the loop without it."""
    model = NativeModel(load_scene(DEFAULT_SCENE), 12, "shell")
    t = np.arange(3) * 1e-3
    u = np.column_stack([np.full(3, 100.0), np.zeros(3), 6e6 + 6e6 * np.sin(2 * np.pi * 2 * t)])
    model.follow(t[:2], u[:2])
    without = model.counters()
    model.follow(t, u)
    step = {key: count - without[key] for key, count in model.counters().items()}
    assert step["steps"] == 1 and step["stability_checks"] == 0
    assert step["jacobians"] == 0 and step["factorizations"] == 0
