"""The sheet rung's compiled path (reduced/sheet_codegen.py, reduced/runtime/sparse.c,
reduced/native_sheet.py) against its Python path (reduced/sheet.py, reduced/sheet_steady.py)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csc_matrix
from scipy.sparse import random as sparse_random
from scipy.sparse.linalg import splu

from contractile.app.run_case import CompiledModels, run_case, run_case_compiled
from contractile.reduced.native import NativeLimit
from contractile.reduced.native_sheet import NativeSheet
from contractile.reduced.sheet import NODE_DOFS, SheetRung
from contractile.reduced.sheet_codegen import generate_sheet, sparse_pattern
from contractile.reduced.sheet_steady import solve_steady
from contractile.reduced.steady import NoConvergence
from contractile.scene import load_scene


@pytest.mark.consistency
@pytest.mark.parametrize("name, resolution", [("circle-zones-a", 8), ("rect-a", 9)])
def test_the_generated_residual_and_jacobian_are_the_sheet_rungs(name, resolution):
    """G = s∘r/(μHL²) and J = diag(s) K diag(s)/(μHL²) at a random state, s = L on displacements."""
    scene = load_scene(name)
    model = generate_sheet(scene, resolution)
    problem = model.problem
    rung = SheetRung(problem)
    L, mu, H = problem.mesh.half_length, scene.material.mu_Pa, scene.geometry.thickness_m
    position = (problem.free % NODE_DOFS) < 3
    x = np.random.default_rng(1).normal(size=problem.size) * np.where(position, 1e-4, 1e-2)
    r, K = rung.residual_and_jacobian(x)
    theta = model.theta_default.copy()
    theta[2] = 0.0  # relaxed: SheetProblem's law vector has μ̄_fneq = 0
    w = np.where(position, x / L, x)
    g = np.array(model.function("gen_residual")(w, [], 0, model.input_start, theta)[0]).ravel()
    J = model.function("gen_jacobian")(w, [], 0, model.input_start, theta).sparse()
    s = np.where(position, L, 1.0)
    g_ref = r * s / (mu * H * L * L)
    J_ref = K.multiply(s[:, None]).multiply(s[None, :]) / (mu * H * L * L)
    assert np.abs(g - g_ref).max() <= 1e-13 * np.abs(g_ref).max()
    assert abs(J - J_ref).max() <= 1e-13 * abs(J_ref).max()


def test_the_symbolic_fill_holds_superlus_factors():
    """The fill of sparse_pattern (an ordering, then the row-by-row elimination's rule) holds every
    nonzero of SuperLU's L and U of the same matrix in the same order, no pivoting."""
    n = 60
    A = sparse_random(n, n, density=0.06, random_state=2, format="coo")
    A = (A + A.T).tocoo()
    rows, cols = np.concatenate([A.row, np.arange(n)]), np.concatenate([A.col, np.arange(n)])
    pattern = sparse_pattern(rows, cols, n)
    P = np.zeros((n, n), dtype=bool)
    P[np.repeat(np.arange(n), np.diff(pattern.row_ptr)), pattern.columns] = True
    values = np.zeros((n, n))
    values[rows, cols] = 1.0
    values += n * np.eye(n)
    order = pattern.order
    lu = splu(csc_matrix(values[np.ix_(order, order)]), permc_spec="NATURAL", diag_pivot_thresh=0.0)
    found = (lu.L + lu.U).toarray() != 0
    assert not np.any(found & ~P)


@pytest.mark.consistency
@pytest.mark.slow
@pytest.mark.parametrize("name, resolution", [("circle-zones-a", 10), ("rect-a", 12)])
def test_the_compiled_steady_state_is_the_python_paths(name, resolution):
    """Both follow their load paths to the same stable state: the peak within 1e-8, every unknown
    within 1e-8 of the largest displacement."""
    scene = load_scene(name)
    compiled = NativeSheet(scene, resolution)
    x = compiled.steady()
    python = solve_steady(scene, resolution).x
    w = (compiled.problem.free % NODE_DOFS) == 2
    i = int(np.argmax(np.abs(python[w])))
    assert x[w][i] == pytest.approx(python[w][i], rel=1e-8)
    assert np.abs(x - python).max() <= 1e-8 * np.abs(python[w]).max()
    outputs = compiled.outputs()
    assert outputs["peak_deflection"] == pytest.approx(python[w][i], rel=1e-12)
    assert outputs["pullin_margin"] > 0


@pytest.mark.consistency
@pytest.mark.slow
def test_the_compiled_path_stops_at_the_voltage_pull_in_as_the_python_path_does():
    """circle-isotropic-matrix10-voltage (nominal field) has no stable state at its field: the compiled
    path's end is not verified stable, the verified path that follows it meets the limit point and says
    so, as the Python path's load path stalls on it (reduced/sheet_run.py reports it)."""
    scene = load_scene("circle-isotropic-matrix10-voltage")
    compiled = NativeSheet(scene, 10)
    with pytest.raises(NativeLimit, match="limit point"):
        compiled.steady()
    assert compiled.counters()["stability_checks"] > 1  # the verified path ran after the unverified one
    with pytest.raises(NoConvergence):
        solve_steady(scene, 10)


@pytest.mark.consistency
@pytest.mark.slow
def test_a_sweeps_sheet_case_runs_compiled_with_the_python_paths_quantities(tmp_path):
    """app/run_case.py: a non-axisymmetric scene's case takes the compiled sheet; its result.json has the
    Python path's peak, peak position, volume and slope at the centre to 1e-8."""
    scene = load_scene("circle-zones-a")
    kind, _, compiled, path = run_case_compiled(scene, tmp_path / "c", {"nodes": 10}, CompiledModels())
    assert kind == "result" and path == {"path": "compiled"} and compiled["solver"]["path"] == "compiled"
    _, _, python = run_case("reduced", scene, tmp_path / "p", {"nodes": 10})
    for key in ("peak_deflection_m", "volume_m3", "slope_center"):
        assert compiled[key] == pytest.approx(python[key], rel=1e-8, abs=1e-14)
    for axis in ("x", "y"):
        assert compiled["peak_position_m"][axis] == pytest.approx(python["peak_position_m"][axis], abs=1e-10)
