"""`contractile run --model fullfield` on coarse meshes: results, ParaView, limit points, refusals."""

import json
import platform
from pathlib import Path

import meshio
import numpy as np
import pytest

from contractile.app import cli, run_case
from contractile.results import read_result
from contractile.scene import load_scene
from contractile.reference import reference_dir
from classical_membrane import classical_pull_in_V_per_m

REFERENCE_DIR = reference_dir()
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def spiral_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("spiral")
    assert cli.main(["run", "circle-spiral45-fiber12", "--model", "fullfield", "--out", str(out)]) == 0
    return out


@pytest.mark.regression
def test_run_writes_a_valid_result_and_a_paraview_file(spiral_run):
    """The coarse 3D run writes its result and fields.vtu, whose mid-surface holds the result's peak.
    The peak is the one `contractile tradeoff` measured on this mesh (docs/tradeoff/, −9.5 % from
    the converged solid: a coarse mesh's own error), to the solver's tolerance."""
    result = read_result(spiral_run)
    assert result["model"] == "fullfield" and result["size"]["unit"] == "dofs"
    assert result["solver"]["mesh"] == "coarse" and result["solver"]["newton_iterations"] > 0
    trade = json.loads((ROOT / "docs" / "tradeoff" / "circle-spiral45-fiber12.json").read_text())
    (earlier,) = [e["values"]["peak_deflection_m"] for e in trade["entries"]
                  if e["model"] == "fullfield" and e["resolution"] == "coarse" and e["protocol"] == "steady"]
    assert result["peak_deflection_m"] == pytest.approx(earlier, rel=1e-6)
    vtu = meshio.read(spiral_run / "fields.vtu")
    u = vtu.point_data["displacement_m"]
    assert u.shape == (vtu.points.shape[0], 3)
    # The same state twice: result.json's peak is the mid-surface's (z = H/2, a node layer of the
    # coarse mesh's 2 layers), so the VTU's nodes there hold it exactly. Over all nodes the VTU's
    # maximum is larger (here by 0.6 %): the bottom node of the centre column, which the thinning
    # of the lower half-thickness lifts by about (H/2)(1 − λ3) above the mid-surface.
    thickness = load_scene("circle-spiral45-fiber12").geometry.thickness_m
    mid = np.isclose(vtu.points[:, 2], thickness / 2, rtol=0, atol=1e-12)
    assert result["solver"]["layers"] == 2 and mid.sum() == vtu.points.shape[0] // 3
    assert u[mid, 2].max() == pytest.approx(result["peak_deflection_m"], rel=1e-12)
    assert u[:, 2].max() > result["peak_deflection_m"]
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


@pytest.mark.validation
@pytest.mark.slow
def test_voltage_scene_meets_pull_in_and_reports_it(tmp_path, capsys):
    """The pull-in lies just above the classical membrane's 9.7174 MV/m (tests/classical_membrane.py):
    the solid also bends and the coarse 3D mesh is stiff (measured +1.7 %; axi-fine +0.69 %, 3D medium
    +0.96 %). 3 % is the bending allowance of the snap-through test below (the pressure maximum, where
    the bending matters most, is 2.3 % above the membrane's). Both lie below the free equibiaxial
    membrane's closed-form pull-in, 0.6874 sqrt(μ/ε) = 10.658 MV/m: the bias pressure's tension lowers it.

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law; the free equibiaxial sheet's closed-form pull-in 0.6874 sqrt(μ/ε)
    """
    status = cli.main(["run", "circle-isotropic-matrix10-voltage", "--model", "fullfield", "--out", str(tmp_path)])
    assert status == 3
    line = [l for l in capsys.readouterr().out.splitlines() if l.startswith("limit point:")]
    assert len(line) == 1 and line[0].startswith("limit point: pull-in at ")
    limit = json.loads((tmp_path / "limit.json").read_text())
    membrane = classical_pull_in_V_per_m()
    free = (0.75 * 4 ** (-1 / 3)) ** 0.5 * load_scene("circle-isotropic-matrix10-voltage").material.field_scale_V_per_m()
    assert membrane < limit["critical_load"] < 1.03 * membrane < free
    assert limit["last_state"]["peak_deflection_m"] > 3e-3
    assert not (tmp_path / "result.json").exists()


@pytest.mark.validation
@pytest.mark.slow
def test_a_stalled_pressure_path_is_the_snap_through_at_the_pressure_maximum(tmp_path, capsys):
    """circle-isotropic-passive at 1200 Pa passes the inflated sheet's pressure maximum. The
    apex-controlled walk (fullfield/limit.py) finds the pressure falling again: exit 3, the
    line, limit.json. The maximum lies within 3 % of the membrane's classical 939.59 Pa
    (the solid also bends: 964.15 Pa at axi-coarse, 961.24 at axi-medium).

    Source: the classical finite-strain membrane (Adkins & Rivlin 1952, in Yang & Feng 1970's form), shot by scipy in tests/classical_membrane.py, which imports nothing of contractile.law (its pressure maximum, 939.59 Pa)
    """
    status = cli.main(["run", "circle-isotropic-passive", "--model", "fullfield", "--mesh", "axi-coarse",
                       "--set", "load.pressure_Pa=1200", "--out", str(tmp_path)])
    assert status == 3
    assert "limit point: snap-through at" in capsys.readouterr().out
    limit = json.loads((tmp_path / "limit.json").read_text())
    assert limit["kind"] == "snap-through"
    assert 939.59 < limit["critical_load"] < 1.03 * 939.59
    assert limit["last_state"]["peak_deflection_m"] > 0.011  # beyond a pole stretch of 2: a balloon, not a dome


@pytest.mark.validation
def test_negative_pivots_count_negative_eigenvalues():
    """Sylvester's law of inertia on random sparse symmetric indefinite matrices, by both
    factorisations (SuperLU's unpivoted LDLᵀ, PARDISO's Bunch–Kaufman).

    Source: Sylvester's law of inertia, counted independently by LAPACK's eigvalsh (numpy.linalg)
    """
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


@pytest.fixture(scope="module")
def walk_past_the_pressure_maximum():
    """circle-isotropic-passive at axi-coarse (595 free dofs), converged at 900 Pa, then walked
    with the apex height prescribed and the pressure an unknown (fullfield/limit.py's Newton on
    (u, p)) in 20 steps of 2 % of its height: over the pressure maximum (964.15 Pa, at 1.32x)
    and down the other side. Returns the model and the (pressure, free dofs) of every state."""
    from contractile.fullfield.limit import _at_apex, apex_row
    from contractile.fullfield.steady import newton_options, solve_steady

    start = solve_steady(load_scene("circle-isotropic-passive", ["load.pressure_Pa=900"]), "axi-coarse")
    model = start.model
    u, p = start.u.reshape(-1)[model.free], 900.0
    row, force_scale = apex_row(model), newton_options(model)["force_scale"]
    height, path = float(row @ u), [(p, u)]
    for k in range(1, 21):
        solved = _at_apex(model, u, p, row, height * (1 + 0.02 * k), force_scale)
        assert solved is not None, f"the apex walk did not converge at step {k}"
        u, p = solved
        path.append((p, u))
    return model, path


@pytest.mark.validation
def test_past_the_pressure_maximum_the_tangent_has_exactly_one_negative_eigenvalue(walk_past_the_pressure_maximum):
    """The inertia's known answer: along an equilibrium path of a conservative system (the follower
    pressure on a clamped sheet is one: its stiffness is symmetric), one eigenvalue of the tangent
    passes through zero where the load has its maximum. So 0 negative eigenvalues up to the
    pressure maximum and exactly 1 beyond, counted by the code's LDLᵀ (both factorisations) and by
    LAPACK's eigvalsh on the dense symmetric part; stability() says unstable beyond it.

    Source: the stability of conservative systems at a load maximum (Thompson & Hunt, A General Theory of Elastic Stability, 1973): one eigenvalue crosses zero there; counted by LAPACK's eigvalsh
    """
    import scipy.sparse as sp

    from contractile.fullfield.build import make_model
    from contractile.fullfield.post import negative_eigenvalue_count, stability

    model, path = walk_past_the_pressure_maximum
    pressures = np.array([p for p, _ in path])
    top = int(np.argmax(pressures))
    assert 0 < top < len(path) - 3 and np.all(np.diff(pressures[:top + 1]) > 0) and np.all(np.diff(pressures[top:]) < 0)
    q = np.zeros((model.n_el, model.n_qp))
    solvers = ["superlu"] + (["pardiso"] if platform.machine() in ("x86_64", "AMD64") else [])
    for k, (p, u) in enumerate(path):
        _, K, _ = model.evaluate(u, q, 0.0, p, 0.0, True, relaxed=True)
        Ks = sp.csr_matrix(0.5 * (K + K.T))
        expected = 0 if k <= top else 1
        assert int(np.sum(np.linalg.eigvalsh(Ks.toarray()) < 0)) == expected, (k, p)
        for solver in solvers:
            assert negative_eigenvalue_count(Ks, solver) == expected, (k, p, solver)
    for k in (top, top + 1):  # stability() reads the pressure from the scene: a model of the same mesh at p
        p, u = path[k]
        at_p = make_model(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={float(p)!r}"]), "axi-coarse", relaxed=True)
        assert stability(at_p, at_p.full(u).reshape(-1, 3), q) == {
            "computed": True, "negative_pivots": k - top, "stable": k == top, "modes": "axisymmetric only"}


def test_an_unstable_converged_state_is_said_so(walk_past_the_pressure_maximum, tmp_path, capsys, monkeypatch):
    """The CLI prints an `unstable:` line with the count stability() gives, beside the result it
    writes, and none for a stable state (the states of the walk above, one on each side of the
    maximum; the rest of the result is the reference's circle-matrix10-voltage)."""
    from contractile.fullfield.build import make_model
    from contractile.fullfield.post import stability

    model, path = walk_past_the_pressure_maximum
    q = np.zeros((model.n_el, model.n_qp))
    top = int(np.argmax([p for p, _ in path]))
    template = json.loads((REFERENCE_DIR / "circle-matrix10-voltage.json").read_text())["data"]
    for k, said in ((top, False), (top + 1, True)):
        p, u = path[k]
        at_p = make_model(load_scene("circle-isotropic-passive", [f"load.pressure_Pa={float(p)!r}"]), "axi-coarse", relaxed=True)
        result = dict(template, stability=stability(at_p, at_p.full(u).reshape(-1, 3), q))
        monkeypatch.setattr(run_case, "run_model", lambda *args, result=result: result)
        out = tmp_path / str(k)
        assert cli.main(["run", "circle-matrix10-voltage", "--model", "fullfield", "--mesh", "paper", "--out", str(out)]) == 0
        lines = [l for l in capsys.readouterr().out.splitlines() if l.startswith("unstable:")]
        assert lines == (["unstable: the converged state has 1 negative eigenvalues of the tangent's symmetric "
                          "part (axisymmetric only); see result.json"] if said else [])
        assert read_result(out)["stability"]["stable"] is not said


@pytest.mark.validation
def test_at_zero_pressure_the_sheet_stays_flat_and_a_matrix_field_makes_it_unstable(tmp_path, capsys):
    """Without pressure the flat, undisplaced sheet is an equilibrium whatever the (uniform) field.
    A matrix field squeezes it through the thickness and, in plane stress with the rim pinned,
    compresses it equibiaxially by σ = −ε0 ε_mr E² (closed form for u = 0 and J = 1; κ = 10³ μ lets
    the sheet thin by O(εE²/κ), which moves σ by about μ εE²/κ ≈ 10 Pa): it must buckle, so its
    tangent has negative eigenvalues and the run says so. A fiber field pulls along the fibers
    only: across them the stress is zero, and the flat sheet is stable.

    Source: the closed-form flat state: plane-stress equibiaxial compression σ = −ε0 ε_mr E² with the rim pinned, which must buckle
    """
    flat = {}
    for name in ("circle-isotropic-passive", "circle-matrix10", "circle-fiber12"):
        assert cli.main(["run", name, "--model", "fullfield", "--set", "load.pressure_Pa=0",
                         "--out", str(tmp_path / name)]) == 0
        flat[name] = read_result(tmp_path / name)
        assert abs(flat[name]["peak_deflection_m"]) < 1e-12
    said = [l for l in capsys.readouterr().out.splitlines() if l.startswith("unstable:")]
    assert len(said) == 1 and flat["circle-matrix10"]["stability"]["negative_pivots"] > 0
    maxwell = load_scene("circle-matrix10").material.eps_matrix_F_per_m * (10e6) ** 2
    assert flat["circle-matrix10"]["min_principal_stress_Pa"] == pytest.approx(-maxwell, abs=20.0)  # measured −4153.4 Pa
    assert abs(flat["circle-fiber12"]["min_principal_stress_Pa"]) < 1e-6
    assert flat["circle-fiber12"]["stability"]["stable"] and flat["circle-isotropic-passive"]["stability"]["stable"]
