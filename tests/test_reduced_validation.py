"""The membrane rung against the committed full-field reference: what it meets
(twist, the spiral time response) and the overestimate it must show (docs/validation.md)."""

import json

import pytest

from contractile.scene import load_scene
from fullfield.reference import REFERENCE_DIR
from reduced.run import run_scene


def reference(name, protocol="steady"):
    return json.loads((REFERENCE_DIR / (f"{name}.json" if protocol == "steady" else f"{name}-{protocol}.json")).read_text())["data"]


@pytest.mark.parametrize("angle", [15, 30, 45, 60, 75])
def test_membrane_twist_is_within_1_degree_of_the_full_field(angle):
    for kind in ("passive", "fiber12"):
        name = f"circle-spiral{angle}-{kind}"
        ours = run_scene(load_scene(name), None, nodes=80)["twist_center_deg"]
        assert ours == pytest.approx(reference(name)["twist_center_deg"], abs=1.0), name


def test_membrane_spiral_time_response_is_within_3_percent():
    name = "circle-spiral45-fiber12"
    ours = run_scene(load_scene(name, ["protocol.steady=false"]), None, nodes=80)
    ref = reference(name, "transient")
    assert ours["t90_s"] == pytest.approx(ref["t90_s"], rel=0.03)
    assert ours["instant_fraction"] == pytest.approx(ref["instant_fraction"], abs=0.01)


def test_a_membrane_overestimates_the_peak_because_it_has_no_bending_stiffness():
    for name in ("circle-isotropic-passive", "circle-radial-fiber12", "circle-circumferential-fiber12"):
        ours = run_scene(load_scene(name), None, nodes=80)["peak_deflection_m"]
        assert ours > reference(name)["peak_deflection_m"], name
    isotropic = run_scene(load_scene("circle-isotropic-passive"), None, nodes=80)["peak_deflection_m"]
    assert isotropic == pytest.approx(reference("circle-isotropic-passive")["peak_deflection_m"], rel=0.02)
