"""The committed full-field reference dataset (reference/fullfield): complete,
converged where it claims to be, and physically consistent. Tests read it;
they never rebuild it (that is `contractile reference build`)."""

import json
import math

import pytest

from contractile.results import validate_result
from contractile.scene import load_scene
from contractile.app.reference_build import TOLERANCE, TRANSIENT_SCENES, richardson
from contractile.reference import reference_dir

REFERENCE_DIR = reference_dir()
from classical_membrane import classical_pull_in_V_per_m

MANIFEST = REFERENCE_DIR / "manifest.json"
TIME_TOLERANCE = 1e-3  # the transient references' t90, t63 and instant fraction, each to 0.1 % (issue 25)


@pytest.mark.validation
def test_richardson_recovers_order_and_limit_of_a_known_sequence():
    """Richardson extrapolation recovers the order and limit of a sequence built with them.

    Source: a sequence f_i = f* − C h_i^p built here with known order and limit
    """
    h = [0.4, 0.2, 0.1]
    values = [1.0 + 0.3 * x**2 for x in h]
    study = richardson(values)
    assert study["observed_order"] == pytest.approx(2.0)
    assert study["extrapolated"] == pytest.approx(1.0)
    assert study["estimated_error"] == pytest.approx(0.3 * 0.01, rel=1e-6)
    assert richardson([1.0, 1.1, 1.05])["observed_order"] is None  # oscillating: no order claimed
    uneven = richardson([1.0 + 0.3 * x**1.5 for x in (0.6, 0.3, 0.1)], ratios=(2.0, 3.0))  # the 3D study's ratios
    assert uneven["observed_order"] == pytest.approx(1.5) and uneven["extrapolated"] == pytest.approx(1.0)


def entries():
    return json.loads(MANIFEST.read_text())["entries"]


def load(name, protocol="steady"):
    return json.loads((REFERENCE_DIR / (f"{name}.json" if protocol == "steady" else f"{name}-{protocol}.json")).read_text())


def test_manifest_lists_files_that_exist_with_versions():
    manifest = json.loads(MANIFEST.read_text())
    assert manifest["versions"]["contractile"]
    for entry in manifest["entries"]:
        assert (REFERENCE_DIR / entry["file"]).is_file(), entry
        assert entry["wall_s"] > 0


@pytest.mark.regression
def test_every_catalog_scene_is_in_the_reference_and_converged():
    """Axisymmetric scenes from the axisymmetric solid (axi-coarse … axi-fine), the others
    from the 3D solid (medium, fine, paper); each within 0.3 % by its own Richardson estimate."""
    built = {e["scene"]: e for e in entries() if e["protocol"] == "steady"}
    from contractile.scene import catalog_names

    for name in catalog_names():
        assert name in built, name
        assert built[name]["meets_tolerance"] and built[name]["estimated_error"] <= TOLERANCE, built[name]
        assert built[name]["level"] == ("axi-fine" if load_scene(name).is_axisymmetric else "paper"), built[name]


@pytest.mark.consistency
@pytest.mark.regression
def test_the_3d_paper_level_meets_the_axisymmetric_solid_on_the_isotropic_sheet():
    """The bridge between the two solids: 3D at paper (reference/fullfield-3d/, `contractile run
    circle-isotropic-passive --model fullfield --mesh paper`) against the axisymmetric
    reference's Richardson value, −0.071 % measured."""
    solid = json.loads((REFERENCE_DIR.parent / "fullfield-3d" / "circle-isotropic-passive-paper.json").read_text())
    assert solid["solver"]["mesh"] == "paper" and solid["solver"]["elements"] >= 40460
    axi = load("circle-isotropic-passive")["study"]["extrapolated"]
    assert abs(solid["peak_deflection_m"] / axi - 1) < TOLERANCE


@pytest.mark.regression
def test_the_3d_mesh_study_of_circle_passive_converges_over_four_levels():
    """coarse (solved here, 1 s) and the committed medium, fine, paper: the differences shrink
    and the observed order is that of Q1/P0 in the plane (about 1.5)."""
    from contractile.fullfield.steady import solve_steady

    study = load("circle-passive")["study"]
    assert study["levels"] == ["medium", "fine", "paper"]
    peaks = [solve_steady(load_scene("circle-passive"), "coarse").peak_deflection_m] + study["peak_deflection_m"]
    steps = [b - a for a, b in zip(peaks, peaks[1:])]
    assert all(d > 0 for d in steps) and steps[0] > steps[1] > steps[2]
    assert 1.0 < study["observed_order"] < 2.5
    assert study["extrapolated"] > peaks[-1] and study["estimated_error"] < TOLERANCE


def test_reference_results_follow_the_result_format():
    for entry in entries():
        data = load(entry["scene"], entry["protocol"])
        if data["kind"] == "result":
            validate_result(data["data"])


def peak(name):
    return load(name)["data"]["peak_deflection_m"]


@pytest.mark.regression
def test_reference_physics_fiber_orientation():
    assert peak("circle-radial-fiber12") < peak("circle-radial-passive")
    assert peak("circle-circumferential-fiber12") > peak("circle-circumferential-passive")
    for angle in (15, 30, 45, 60, 75):
        active = load(f"circle-spiral{angle}-fiber12")["data"]["twist_center_deg"]
        passive = load(f"circle-spiral{angle}-passive")["data"]["twist_center_deg"]
        assert active > passive > 0, angle


@pytest.mark.validation
@pytest.mark.regression
def test_reference_voltage_scene_pulls_in_just_above_the_classical_membrane():
    """Two independent estimates. The free equibiaxial membrane in nominal mode pulls in at
    Ẽ sqrt(ε/μ) = sqrt(3/4 · 4^(-1/3)) = 0.6874 (docs/theory.md, examples/equibiaxial_pull_in.py),
    10.658 MV/m here; a tension lowers that maximum (a dead tension s adds −(s/μ)λ⁻³ to
    ε Ẽ²/μ = λ⁻² − λ⁻⁸), so the inflated sheet pulls in below it. The classical inflated
    membrane of the same law and bias pressure, shot here (tests/classical_membrane.py),
    pulls in at 9.7174 MV/m; the solid is stiffer by its bending: measured +0.69 % at axi-fine
    (the three axisymmetric levels agree to 1e-4). 3 % is the bending allowance of the
    snap-through (tests/test_fullfield_run.py: the solid's pressure maximum is 2.3 % above the
    membrane's), the largest bending effect met near a limit point of this sheet.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law; the free equibiaxial sheet's closed form
    """
    data = load("circle-isotropic-matrix10-voltage")
    assert data["kind"] == "limit" and data["data"]["kind"] == "pull-in"
    critical = data["data"]["critical_load"]
    free = math.sqrt(0.75 * 4 ** (-1 / 3)) * load_scene("circle-isotropic-matrix10-voltage").material.field_scale_V_per_m()
    assert critical < free
    membrane = classical_pull_in_V_per_m()
    assert membrane < critical < 1.03 * membrane


@pytest.mark.regression
def test_reference_transients_are_step_responses():
    for entry in entries():
        if entry["protocol"] != "transient":
            continue
        assert entry["scene"] in TRANSIENT_SCENES
        d = load(entry["scene"], "transient")["data"]
        assert 0 < d["instant_fraction"] <= 1
        assert d["t90_s"] >= d["t63_s"] >= 0
        assert math.isclose(d["time"]["peak_deflection_m"][-1], d["final_relaxed_peak_deflection_m"], rel_tol=1e-4)


@pytest.mark.regression
def test_every_transient_reference_has_its_three_level_time_study_within_a_tenth_of_a_percent():
    """Each scene with a transient reference carries the time study of the second-order scheme (the
    steps doubled, as scheduled, halved: `steps_halved` −1, 0, 1), and the estimated time-step error of
    t90, t63 and the instant fraction is at most 0.1 %."""
    transients = [e["scene"] for e in entries() if e["protocol"] == "transient"]
    assert sorted(transients) == sorted(TRANSIENT_SCENES)
    for scene in transients:
        study = load(scene, "transient")["data"]["time_study"]
        assert study["steps_halved"] == [-1, 0, 1], scene
        for key in ("t90_s", "t63_s", "instant_fraction"):
            assert len(study[key]["values"]) == 3, (scene, key)
            assert study[key]["estimated_error"] <= TIME_TOLERANCE, (scene, key, study[key])
