"""The reduced rungs at the extremes of their parameters: each converges or gives its clear error.

Stiff and slow viscosity (η̄ = 1e-4 s and 1e4 s), μ̄_feq from 0 to 100, the field
up to pull-in, thickness/radius from 0.01 to 0.2.
"""

from __future__ import annotations

import numpy as np
import pytest

from contractile.results import LimitPointReached
from contractile.scene import load_scene
from contractile.reduced.dae import step_response
from contractile.reduced.run import run_scene
from contractile.reduced.steady import solve_steady

SPIRAL = "circle-spiral45-fiber12"


@pytest.mark.slow
def test_stiff_viscosity_relaxes_within_the_step_and_slow_viscosity_freezes():
    """η̄ = 1e-4 s: relaxed long before the first sample (the peak is the relaxed steady
    value to 1e-6); η̄ = 1e4 s: frozen over the 3 s protocol (the peak stays at the instant)."""
    fast = step_response(load_scene(SPIRAL, ["protocol.steady=false", "material.eta_bar_s=1e-4"]), nodes=20, rung="membrane")
    assert fast["peak_m"][-1] == pytest.approx(fast["metrics"]["final_relaxed_peak_deflection_m"], rel=1e-6)
    assert fast["metrics"]["t90_s"] < 1e-2
    slow = step_response(load_scene(SPIRAL, ["protocol.steady=false", "material.eta_bar_s=1e4"]), nodes=20, rung="membrane")
    instant, before, final = slow["peak_m"][2], slow["peak_m"][0], slow["metrics"]["final_relaxed_peak_deflection_m"]
    assert abs(slow["peak_m"][-1] - instant) < 1e-3 * abs(final - before)
    assert slow["metrics"]["t90_s"] is None  # not reached within the protocol: said so, not invented
    assert all(np.isfinite(slow["peak_m"]))


@pytest.mark.parametrize("rung", ["membrane", "shell"])
@pytest.mark.slow
def test_fiber_stiffness_from_zero_to_one_hundred(rung):
    """Stiffer fibers: a passive sheet bulges less, and the active fiber stress (a fixed
    T0 pulling the fibers shorter) flattens it less, because the fibers resist it
    (membrane: 0.74, 0.49, 0.014 mm of flattening at μ̄_feq = 0, 1, 100)."""
    ratios = (0, 1, 100)
    passive = [solve_steady(load_scene("circle-spiral45-passive", [f"material.mu_feq_ratio={r}"]), 20, rung=rung).x[0]
               for r in ratios]
    active = [solve_steady(load_scene(SPIRAL, [f"material.mu_feq_ratio={r}"]), 20, rung=rung).x[0] for r in ratios]
    assert all(np.isfinite(passive + active)) and min(passive + active) > 0
    assert passive[0] > passive[1] > passive[2]
    flattening = [p - a for p, a in zip(passive, active)]
    assert flattening[0] > flattening[1] > flattening[2] > 0


@pytest.mark.parametrize("rung", ["membrane", "shell"])
@pytest.mark.slow
def test_thickness_over_radius_from_one_to_twenty_percent(rung):
    """H/R = 0.01 and 0.2 at the same p R/H: a thin sheet and a thick plate both converge; the
    thick one bends more than it stretches, so it deflects less than the membrane predicts."""
    thin = solve_steady(load_scene(SPIRAL, ["geometry.thickness_mm=0.1", "load.pressure_Pa=20"]), 20, rung=rung).x[0]
    thick = solve_steady(load_scene(SPIRAL, ["geometry.thickness_mm=2", "load.pressure_Pa=400"]), 20, rung=rung).x[0]
    assert np.isfinite(thin) and np.isfinite(thick) and thin > 0 and thick > 0
    if rung == "shell":
        membrane = solve_steady(load_scene(SPIRAL, ["geometry.thickness_mm=2", "load.pressure_Pa=400"]), 20,
                                rung="membrane").x[0]
        assert thick < 0.95 * membrane


@pytest.mark.parametrize("rung", ["cap", "membrane", "shell"])
@pytest.mark.slow
def test_the_field_up_to_pullin_converges_and_beyond_is_the_limit_point(rung, tmp_path):
    scene = "circle-isotropic-matrix10-voltage"
    with pytest.raises(LimitPointReached) as limit:
        run_scene(load_scene(scene), tmp_path, rung=rung, nodes=20)
    critical = limit.value.critical_load
    below = run_scene(load_scene(scene, [f"zones.0.matrix_field_MV_per_m={0.99 * critical / 1e6}"]), tmp_path,
                      rung=rung, nodes=20)
    assert np.isfinite(below["peak_deflection_m"]) and below["peak_deflection_m"] > 0
    assert 8e6 < critical < 10.5e6


@pytest.mark.parametrize("rung", ["membrane", "shell"])
@pytest.mark.slow
def test_past_pullin_the_path_continues_as_asked_with_the_field_falling(rung, tmp_path, capsys):
    """`--past-limit 8`: the run still stops at pull-in (exit 3, the line, limit.json), and
    limit.json carries 8 states beyond it by arc length. They leave the limit state
    continuously, at fields below the critical one, every one unstable under voltage control."""
    import json

    from contractile.app import cli

    status = cli.main(["run", "circle-isotropic-matrix10-voltage", "--model", "reduced", "--rung", rung, "--nodes", "20",
                       "--past-limit", "8", "--out", str(tmp_path)])
    assert status == 3 and "limit point: pull-in at" in capsys.readouterr().out
    limit = json.loads((tmp_path / "limit.json").read_text())
    path, critical = limit["last_state"]["past_limit"], limit["critical_load"]
    fields = np.array(path["load"])
    assert path["load_unit"] == "V/m" and len(fields) == 8 and not any(path["stable_under_load_control"])
    assert fields[0] == pytest.approx(critical, rel=1e-3)
    assert np.all(fields < critical) and fields[-1] < 0.999 * critical


def test_past_limit_is_refused_for_the_time_protocol(tmp_path):
    from contractile.results import SceneNotModelled

    with pytest.raises(SceneNotModelled, match="--past-limit continues a steady load path"):
        run_scene(load_scene(SPIRAL, ["protocol.steady=false"]), tmp_path, rung="membrane", nodes=10, past_limit=3)
