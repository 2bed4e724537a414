"""`contractile run --model fullfield` on coarse meshes: results, ParaView, limit points, refusals."""

import json
import platform

import meshio
import numpy as np
import pytest

from contractile import cli
from contractile.results import read_result
from contractile.fullfield.reference import REFERENCE_DIR


@pytest.fixture(scope="module")
def spiral_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("spiral")
    assert cli.main(["run", "circle-spiral45-fiber12", "--model", "fullfield", "--out", str(out)]) == 0
    return out


def test_run_writes_a_valid_result_and_a_paraview_file(spiral_run):
    result = read_result(spiral_run)
    assert result["model"] == "fullfield" and result["size"]["unit"] == "dofs"
    assert 0.5e-3 < result["peak_deflection_m"] < 5e-3
    assert result["solver"]["newton_iterations"] > 0
    vtu = meshio.read(spiral_run / "fields.vtu")
    assert vtu.point_data["displacement_m"].shape == (vtu.points.shape[0], 3)
    assert np.isclose(vtu.point_data["displacement_m"][:, 2].max(), result["peak_deflection_m"], rtol=0.05)
    assert {"cauchy_stress_Pa", "fiber_direction", "fiber_stretch", "thickness_stretch"} <= set(vtu.cell_data)
    assert 0.5 < vtu.cell_data["thickness_stretch"][0].min() < 1.0  # the inflated sheet thins


def test_spiral_fibers_twist_and_activation_twists_more(spiral_run, tmp_path):
    active = read_result(spiral_run)["twist_center_deg"]
    assert cli.main(["run", "circle-spiral45-passive", "--model", "fullfield", "--out", str(tmp_path)]) == 0
    passive = read_result(tmp_path)["twist_center_deg"]
    assert passive > 0.5
    assert active > 2 * passive


def test_radial_and_circumferential_fibers_bend_the_centerline_differently(tmp_path):
    curvature = {}
    for arch in ("radial", "circumferential"):
        assert cli.main(["run", f"circle-{arch}-fiber12", "--model", "fullfield", "--out", str(tmp_path / arch)]) == 0
        line = read_result(tmp_path / arch)["centerline"]
        x, k = np.array(line["x_m"]), np.array(line["curvature_per_m"])
        curvature[arch] = k[np.argmin(np.abs(x))]  # curvature at the centre
    # the circumferential sheet is a cone (nearly straight flanks, sharp apex): more centre curvature
    assert curvature["circumferential"] < 1.5 * curvature["radial"] < 0


def test_zone_activation_breaks_the_symmetry(tmp_path):
    assert cli.main(["run", "circle-zones-c", "--model", "fullfield", "--out", str(tmp_path)]) == 0
    line = read_result(tmp_path)["centerline"]
    x, w = np.array(line["x_m"]), np.array(line["w_m"])
    assert x[np.argmax(w)] < -1e-4  # matrix activation on x < 0 moves the peak there
    assert w[x < -1e-3].mean() > w[x > 1e-3].mean() * 1.05


def test_voltage_scene_meets_pull_in_and_reports_it(tmp_path, capsys):
    status = cli.main(["run", "circle-isotropic-matrix10-voltage", "--model", "fullfield", "--out", str(tmp_path)])
    assert status == 3
    line = [l for l in capsys.readouterr().out.splitlines() if l.startswith("limit point:")]
    assert len(line) == 1 and line[0].startswith("limit point: pull-in at ")
    limit = json.loads((tmp_path / "limit.json").read_text())
    assert 5e6 < limit["critical_load"] < 10e6
    assert limit["last_state"]["peak_deflection_m"] > 3e-3
    assert not (tmp_path / "result.json").exists()


def test_a_stalled_pressure_path_is_the_snap_through_at_the_pressure_maximum(tmp_path, capsys):
    """circle-isotropic-passive at 1200 Pa passes the inflated sheet's pressure maximum. The
    apex-controlled walk (fullfield/limit.py) finds the pressure falling again: exit 3, the
    line, limit.json. The maximum lies within 3 % of the membrane's classical 939.59 Pa
    (the solid also bends: 964.15 Pa at axi-coarse, 961.24 at axi-medium)."""
    status = cli.main(["run", "circle-isotropic-passive", "--model", "fullfield", "--mesh", "axi-coarse",
                       "--set", "load.pressure_Pa=1200", "--out", str(tmp_path)])
    assert status == 3
    assert "limit point: snap-through at" in capsys.readouterr().out
    limit = json.loads((tmp_path / "limit.json").read_text())
    assert limit["kind"] == "snap-through"
    assert 939.59 < limit["critical_load"] < 1.03 * 939.59
    assert limit["last_state"]["peak_deflection_m"] > 0.011  # beyond a pole stretch of 2: a balloon, not a dome


@pytest.mark.parametrize("override, message", [("protocol.inertia=true", "quasi-static"),
                                               ("protocol.pressure_ramp_s=0.2", "relaxed passive state only")])
def test_what_is_not_modelled_is_refused(override, message, tmp_path, capsys):
    args = ["run", "circle-fiber12", "--model", "fullfield", "--set", override, "--set", "protocol.steady=false"]
    assert cli.main(args + ["--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "result.json").exists()


def test_negative_pivots_count_negative_eigenvalues():
    """Sylvester's law of inertia on random sparse symmetric indefinite matrices, by both
    factorisations (SuperLU's unpivoted LDLᵀ, PARDISO's Bunch–Kaufman)."""
    import scipy.sparse as sp

    from contractile.fullfield.post import negative_eigenvalue_count

    rng = np.random.default_rng(4)
    for shift in (0.0, 0.5, 1.5):
        A = sp.random(120, 120, density=0.05, random_state=rng, format="csr")
        A = A + A.T + sp.diags(rng.standard_normal(120) - shift)
        exact = int(np.sum(np.linalg.eigvalsh(A.toarray()) < 0))
        assert negative_eigenvalue_count(A, "superlu") == exact
        if platform.machine() in ("x86_64", "AMD64"):  # where pyproject.toml installs pypardiso
            assert negative_eigenvalue_count(A, "pardiso") == exact


def test_converged_states_report_their_stability(spiral_run):
    stability = read_result(spiral_run)["stability"]
    assert stability["computed"] and stability["stable"] and stability["negative_pivots"] == 0


def test_an_unstable_converged_state_is_said_so(tmp_path, capsys, monkeypatch):
    """circle-matrix10-voltage at 3D paper converges on a state with 4 negative eigenvalues
    (reference/fullfield/); the CLI says so beside the result it writes."""
    reference = json.loads((REFERENCE_DIR / "circle-matrix10-voltage.json").read_text())["data"]
    assert reference["stability"]["stable"] is False and reference["stability"]["negative_pivots"] > 0
    monkeypatch.setattr(cli, "run_model", lambda *args: reference)
    assert cli.main(["run", "circle-matrix10-voltage", "--model", "fullfield", "--mesh", "paper", "--out", str(tmp_path)]) == 0
    assert "unstable: the converged state has 4 negative eigenvalues" in capsys.readouterr().out
