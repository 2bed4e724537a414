"""The reduced rungs against the committed full-field reference (docs/validation.md).

The shell rung, the default, meets the issue's goals on every axisymmetric
catalog scene: steady peak within 1 %, twist within 1°, t90 of the time
responses within 3 %. The membrane rung meets the twist and the spiral time
response and shows the overestimate a sheet without bending stiffness must."""

import json

import pytest

from contractile.scene import load_scene
from contractile.reference import reference_dir
from contractile.reduced.run import run_scene
from contractile.app.accuracy import reference_time, result_time_errors
from contractile.tolerances import tolerance, within

pytestmark = pytest.mark.slow  # every rung at the validated N = 80: each structure is compiled first (minutes from a cold cache)

REFERENCE_DIR = reference_dir()


MANIFEST = json.loads((REFERENCE_DIR / "manifest.json").read_text())["entries"]
STEADY = sorted(e["scene"] for e in MANIFEST if e["protocol"] == "steady" and e["kind"] == "result"
                and load_scene(e["scene"]).is_axisymmetric)
TRANSIENT = sorted(e["scene"] for e in MANIFEST if e["protocol"] == "transient" and load_scene(e["scene"]).is_axisymmetric)


def reference(name, protocol="steady"):
    return json.loads((REFERENCE_DIR / (f"{name}.json" if protocol == "steady" else f"{name}-{protocol}.json")).read_text())["data"]


@pytest.mark.validation
@pytest.mark.parametrize("angle", [15, 30, 45, 60, 75])
def test_membrane_twist_is_within_1_degree_of_the_full_field(angle):
    """The membrane rung's twist at R/10 on the spiral scenes is within 1° of the full field's.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    for kind in ("passive", "fiber12"):
        name = f"circle-spiral{angle}-{kind}"
        ours = run_scene(load_scene(name), None, rung="membrane", nodes=80)["twist_center_deg"]
        assert ours == pytest.approx(reference(name)["twist_center_deg"], abs=tolerance("membrane", "twist_center_deg")), name


@pytest.mark.validation
def test_membrane_spiral_time_response_is_within_3_percent():
    """The membrane rung's t90 on circle-spiral45-fiber12 is within 3 % of the full field's.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    name = "circle-spiral45-fiber12"
    ours = run_scene(load_scene(name, ["protocol.steady=false"]), None, rung="membrane", nodes=80)
    ref = reference(name, "transient")
    assert ours["t90_s"] == pytest.approx(ref["t90_s"], rel=tolerance("membrane", "t90_s"))
    assert ours["instant_fraction"] == pytest.approx(ref["instant_fraction"], abs=0.01)
    errors = result_time_errors(ours, reference_time(ref))
    for quantity in ("viscous_tau_s", "instant_fraction", "response_distance"):
        assert within("membrane", quantity, errors[quantity]), (quantity, errors)


@pytest.mark.validation
def test_a_membrane_overestimates_the_peak_because_it_has_no_bending_stiffness():
    """The membrane rung, without bending stiffness, lies above the full field's peak on every scene.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    for name in ("circle-isotropic-passive", "circle-radial-fiber12", "circle-circumferential-fiber12"):
        ours = run_scene(load_scene(name), None, rung="membrane", nodes=80)["peak_deflection_m"]
        assert ours > reference(name)["peak_deflection_m"], name
    isotropic = run_scene(load_scene("circle-isotropic-passive"), None, rung="membrane", nodes=80)["peak_deflection_m"]
    assert isotropic == pytest.approx(reference("circle-isotropic-passive")["peak_deflection_m"], rel=0.02)


@pytest.mark.validation
def test_shell_peak_and_twist_meet_the_full_field_on_every_axisymmetric_scene():
    """The shell rung's peak is within its documented 1 % and its twist within 1° of the full field on every axisymmetric scene.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    assert len(STEADY) == 15
    for name in STEADY:
        ours, ref = run_scene(load_scene(name), None, rung="shell", nodes=80), reference(name)
        assert ours["peak_deflection_m"] == pytest.approx(ref["peak_deflection_m"], rel=tolerance("shell", "peak_deflection_m")), name
        assert ours["twist_center_deg"] == pytest.approx(ref["twist_center_deg"], abs=tolerance("shell", "twist_center_deg")), name


@pytest.mark.validation
@pytest.mark.parametrize("name", TRANSIENT)
def test_shell_time_responses_meet_the_full_field(name):
    """The shell rung's t90 is within its documented 3 % of the full field's on the time responses, its peak within 1 %.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    ours = run_scene(load_scene(name, ["protocol.steady=false"]), None, rung="shell", nodes=80)
    ref = reference(name, "transient")
    assert ours["t90_s"] == pytest.approx(ref["t90_s"], rel=tolerance("shell", "t90_s"))
    assert ours["t63_s"] == pytest.approx(ref["t63_s"], rel=0.03, abs=1e-3)  # 0 in both: over 63 % at the instant
    assert ours["instant_fraction"] == pytest.approx(ref["instant_fraction"], abs=0.01)
    assert ours["peak_deflection_m"] == pytest.approx(ref["peak_deflection_m"], rel=tolerance("shell", "peak_deflection_m"))
    errors = result_time_errors(ours, reference_time(ref))
    assert errors["t90_poorly_conditioned"] is False  # 66 and 76 % instantaneous: t90 is judged here
    for quantity in ("viscous_tau_s", "instant_fraction", "response_distance"):
        assert within("shell", quantity, errors[quantity]), (quantity, errors)


@pytest.mark.validation
@pytest.mark.parametrize("name", ["circle-matrix10", "circle-fiber12"])
def test_the_averaged_shell_time_response_meets_the_3d_solid_where_t90_cannot_say(name):
    """On the 3D scenes (uniform fibers) the orientation-averaged shell's viscous time constant is within
    its documented 3 %, its instantaneous fraction and its normalized response within 0.01 of the 3D
    solid's, where t90 (87 and 92 % instantaneous) is poorly conditioned and only reported.

    Source: the full-field solid (another method: 3D finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    ours = run_scene(load_scene(name, ["protocol.steady=false"]), None, rung="shell", nodes=80, orientation_average=True)
    errors = result_time_errors(ours, reference_time(reference(name, "transient")))
    assert errors["t90_poorly_conditioned"] is True
    for quantity in ("viscous_tau_s", "instant_fraction", "response_distance"):
        assert within("shell", quantity, errors[quantity]), (quantity, errors)
