"""The orientation-averaged approximation of uniform fibers (reduced/averaged.py)."""

import json

import numpy as np
import pytest

from contractile.params import Material
from contractile.quantities import step_response
from contractile.results import SceneNotModelled
from contractile.scene import load_scene
from contractile.reference import reference_dir
from contractile.reduced.ladder import rung_for
from contractile.reduced.run import run_scene
from contractile.reduced.steady import solve_steady

REFERENCE_DIR = reference_dir()



@pytest.mark.validation
@pytest.mark.slow
def test_the_averaged_fiber_energy_is_the_closed_form_mean_over_directions():
    """With I4(α) = a + b cos 2α (no twist: C_ρθ = 0), the mean of μ_f/4 (I4 − 1)² over α is
    μ_f/4 ((a − 1)² + b²/2), a = (C_ρρ + C_θθ)/2, b = (C_ρρ − C_θθ)/2, element by element.

    Source: the mean of (a + b cos 2α − 1)² over α, (a − 1)² + b²/2, integrated by hand
    """
    N, R, H = 8, 0.01, 5e-4
    rung = rung_for("membrane", N, False, families=6)
    rng = np.random.default_rng(3)
    x = rung.layout.initial_guess(type("Data", (), {"radius": R, "thickness": H, "params": [1e4]})(), 100.0)
    x = x * (1 + 0.05 * rng.standard_normal(x.size))
    fiber, matrix_only = (Material(mu_feq_ratio=m, mu_fneq_ratio=0.0).law_vector("true") for m in (2.0, 0.0))
    energy = rung.functions["energy"]
    args = (x, R, H, 0.0, [0.0, 0.0], 0.0, 0.0, np.zeros(rung.layout.viscous_states))
    numeric = float(energy(*args, fiber)) - float(energy(*args, matrix_only))
    rho = R * np.arange(N + 1) / N
    r = np.concatenate([[0.0], x[N:2 * N - 1], [R]])
    z = np.concatenate([x[:N], [0.0]])
    d_rho, rho_m, r_m = np.diff(rho), (rho[1:] + rho[:-1]) / 2, (r[1:] + r[:-1]) / 2
    C_rr, C_tt = (np.diff(r) / d_rho) ** 2 + (np.diff(z) / d_rho) ** 2, (r_m / rho_m) ** 2
    a, b = (C_rr + C_tt) / 2, (C_rr - C_tt) / 2
    closed = np.sum(2 * np.pi * H * rho_m * d_rho * fiber[1] / 4 * ((a - 1) ** 2 + b**2 / 2))
    assert numeric == pytest.approx(closed, rel=1e-10)


@pytest.mark.parametrize("rung", ["membrane", "shell"])
@pytest.mark.slow
def test_the_steady_state_does_not_depend_on_the_number_of_families(rung):
    """Relaxed (q = 0), the fiber energy is a degree-2 trigonometric polynomial in 2α: exact from K = 3."""
    scene = load_scene("circle-fiber12")
    peaks = [solve_steady(scene, 12, rung=rung, families=k).profile()["z"][0] for k in (3, 6)]
    assert peaks[0] == pytest.approx(peaks[1], rel=1e-10)


@pytest.mark.slow
def test_uniform_fibers_are_refused_on_the_1d_shell_unless_the_average_is_asked_for(tmp_path):
    scene = load_scene("circle-fiber12")
    with pytest.raises(SceneNotModelled, match="--orientation-average"):
        run_scene(scene, tmp_path, rung="shell", nodes=12)
    with pytest.raises(SceneNotModelled, match="membrane and shell rungs, not the cap"):
        run_scene(scene, tmp_path, rung="cap", orientation_average=True)
    with pytest.raises(SceneNotModelled, match="needs one zone"):
        run_scene(load_scene("circle-zones-a"), tmp_path, nodes=12, orientation_average=True)
    result = run_scene(scene, tmp_path, nodes=12, orientation_average=True)
    assert result["solver"]["rung"] == "shell" and "averaged over 6 orientations" in result["warnings"][0]


@pytest.mark.slow
def test_the_averaged_time_response_relaxes_to_its_steady_state(tmp_path):
    scene = load_scene("circle-fiber12", ["protocol.steady=false"])
    result = run_scene(scene, tmp_path, rung="membrane", nodes=12, orientation_average=True)
    steady = solve_steady(load_scene("circle-fiber12"), 12, rung="membrane", families=6).profile()["z"][0]
    assert result["final_relaxed_peak_deflection_m"] == pytest.approx(steady, rel=1e-10)
    assert 0 < result["instant_fraction"] < 1
    assert result["time"]["peak_deflection_m"][-1] == pytest.approx(steady, rel=2e-3)  # 12 η̄ after the step


@pytest.mark.regression
@pytest.mark.parametrize("rung, nodes, scene, documented", [
    ("membrane", 40, "circle-passive", 0.0187), ("membrane", 40, "circle-fiber12", 0.0484),
    ("membrane", 40, "circle-matrix10", -0.0215),
    ("shell", 40, "circle-passive", 0.0027), ("shell", 40, "circle-fiber12", -0.0021), ("shell", 40, "circle-matrix10", 0.0107)])
@pytest.mark.slow
def test_the_error_against_the_3d_full_field_is_the_documented_one(rung, nodes, scene, documented):
    """Against the 3D reference at `paper` (reference/fullfield/, within 0.1 % of converged), at
    N = 40, each error is the one docs/reduced.md records, to 0.1 point: membrane +1.9 %, +4.8 %,
    −2.2 %; shell +0.27 %, −0.21 %, +1.07 %. The shell's last misses the 1 % goal: the
    bottom-face load's closure at the rim moved it from +0.89 % (docs/reduced.md)."""
    solid = json.loads((REFERENCE_DIR / f"{scene}.json").read_text())["data"]["peak_deflection_m"]
    averaged = solve_steady(load_scene(scene), nodes, rung=rung, families=6).profile()["z"][0]
    assert averaged / solid - 1 == pytest.approx(documented, abs=1e-3)


def delayed_t63_s(data, t_on_s):
    """t63 [s] of the part of the step response the jump leaves to the viscous branch: the
    response from just after the jump (the last sample at t_on) to the relaxed state."""
    t, w = np.array(data["time"]["t_s"]), np.array(data["time"]["peak_deflection_m"])
    jump = np.nonzero(t == t_on_s)[0][-1]
    return step_response(t[jump:], w[jump:], t_on_s, w[jump], data["final_relaxed_peak_deflection_m"])["t63_s"]


@pytest.mark.validation
@pytest.mark.slow
def test_the_averaged_instant_fraction_and_relaxation_are_the_3d_solids(tmp_path):
    """The averaged shell at N = 40 against the 3D default protocol at `paper` (reference/fullfield/):
    the instant fraction to 2.5e-3 and the relaxation to 3 %. t63 and t90 are 0 in both (the
    instant part passes 90 %), so the relaxation is compared on what the jump leaves: the time
    that part takes to reach 63 % of its change. The averaged fibers only approximate uniform
    ones (their peak is within 1 %, above); a wrong η̄ or viscous branch moves it by tens of %
    (docs/reduced.md gives the figures).

    Source: the 3D full-field solid at `paper` (another method: uniform fibers resolved in 3D, not averaged), reference/fullfield/
    """
    scene = load_scene("circle-fiber12", ["protocol.steady=false"])
    solid = json.loads((REFERENCE_DIR / "circle-fiber12-transient.json").read_text())["data"]
    result = run_scene(scene, tmp_path, nodes=40, orientation_average=True)
    assert result["instant_fraction"] == pytest.approx(solid["instant_fraction"], abs=2.5e-3)
    t_on = scene.protocol.activation_on_s
    assert delayed_t63_s(result, t_on) == pytest.approx(delayed_t63_s(solid, t_on), rel=0.03)
