"""The sparse solvers agree; the choice can be forced and is checked."""

import platform

import numpy as np
import pytest
import scipy.sparse as sp

from contractile.fullfield import linsolve
from contractile.fullfield.solver import first_forcing


def test_solvers_agree_on_a_nonsymmetric_system():
    rng = np.random.default_rng(0)
    n = 200
    K = sp.random(n, n, density=0.05, random_state=1, format="csr") + sp.eye(n, format="csr") * 5
    b = rng.standard_normal(n)
    x = linsolve.solve(K, b, "superlu")
    assert np.allclose(K @ x, b, atol=1e-10)
    if linsolve.available_solver() == "pardiso":
        assert np.allclose(linsolve.solve(K, b, "pardiso"), x, atol=1e-10)


def test_forced_solver_is_checked(monkeypatch):
    monkeypatch.setenv("CONTRACTILE_SOLVER", "mumps")
    with pytest.raises(ValueError, match="CONTRACTILE_SOLVER"):
        linsolve.available_solver()
    monkeypatch.setenv("CONTRACTILE_SOLVER", "superlu")
    assert linsolve.available_solver() == "superlu"


def test_pardiso_reuses_its_analysis_only_while_the_pattern_repeats():
    """A sequence of matrices as a Newton loop makes them: same pattern with new values (phase 23),
    then another pattern (analysed again), then the first again. Each answer is SuperLU's."""
    if platform.machine() not in ("x86_64", "AMD64"):  # pyproject.toml installs pypardiso there only
        assert linsolve.available_solver() == "superlu"
        return
    assert linsolve.available_solver() == "pardiso", "pypardiso is part of the install on x86_64 (pyproject.toml)"
    rng = np.random.default_rng(5)
    n = 300
    first = sp.random(n, n, density=0.03, random_state=2, format="csr") + sp.eye(n, format="csr") * 4
    other = sp.random(n, n, density=0.02, random_state=3, format="csr") + sp.eye(n, format="csr") * 4
    for K in (first, first * 1.7 + sp.eye(n, format="csr"), other, first * 0.3 + sp.eye(n, format="csr") * 2):
        K = K.tocsr()
        b = rng.standard_normal(n)
        assert np.allclose(linsolve.solve(K, b, "pardiso"), linsolve.solve(K, b, "superlu"), rtol=0, atol=1e-9)


def test_the_symmetric_path_answers_as_superlu_and_follows_the_pattern():
    """PARDISO's LDLᵀ of the upper triangle, on symmetric indefinite matrices whose pattern repeats
    and then changes (the kept analysis and upper-triangle mask must follow); SuperLU of the whole
    matrix gives each answer."""
    if linsolve.available_solver() != "pardiso":
        return
    rng = np.random.default_rng(7)
    n = 300
    A = sp.random(n, n, density=0.03, random_state=4, format="csr")
    B = sp.random(n, n, density=0.02, random_state=6, format="csr")
    shift = sp.diags(rng.choice([-6.0, 6.0], n), format="csr")  # indefinite
    for K in (A + A.T + shift, 2 * (A + A.T) + shift, B + B.T + shift, A + A.T - shift):
        K = K.tocsr()
        b = rng.standard_normal(n)
        assert np.allclose(linsolve.solve(K, b, "pardiso", symmetric=True), linsolve.solve(K, b, "superlu"),
                           rtol=0, atol=1e-9)


def test_the_relaxed_tangent_is_symmetric_where_the_loaded_face_is_pinned_all_round():
    """circle-passive (rim pinned): the relaxed tangent under pressure equals its transpose to
    round-off, so the symmetric path serves it; the rectangles' free edges make the follower
    pressure nonconservative, and their model says so."""
    from contractile.scene import load_scene
    from contractile.fullfield.build import make_model
    from contractile.fullfield.steady import membrane_guess

    scene = load_scene("circle-passive")
    model = make_model(scene, "coarse", relaxed=True)
    assert model.symmetric_tangent
    u = membrane_guess(model, scene.load.pressure_Pa)
    _, K, _ = model.evaluate(u, np.zeros((model.n_el, model.n_qp)), 0.0, scene.load.pressure_Pa, 0.0, True)
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()
    assert not make_model(load_scene("rect-a"), "coarse", relaxed=True).symmetric_tangent


def test_threads_are_checked_and_reach_mkl(monkeypatch):
    """`contractile run --threads N`: a count below 1 is refused by name; a valid one is what MKL is told."""
    with pytest.raises(ValueError, match="threads must be >= 1"):
        linsolve.use_threads(0)
    monkeypatch.setenv("MKL_NUM_THREADS", "7")
    linsolve.use_threads(1)
    import os

    assert os.environ["MKL_NUM_THREADS"] == "1"


@pytest.mark.parametrize("symmetric", [True, False], ids=["cg", "gmres"])
def test_the_tangent_solver_reuses_its_factorization_only_while_the_krylov_solve_converges(symmetric):
    """A tangent near the factored one is solved by the preconditioned Krylov method to its
    tolerance without a new factorization; a distant one, or one asked without a tolerance, is
    factored anew and solved directly (each answer against SuperLU's)."""
    rng = np.random.default_rng(11)
    n = 400
    A = sp.random(n, n, density=0.02, random_state=8, format="csr")
    base = (A @ A.T if symmetric else A) + sp.eye(n, format="csr") * 3
    nudge = sp.random(n, n, density=0.01, random_state=9, format="csr")
    nudge = 1e-4 * (nudge + nudge.T if symmetric else nudge)
    far = sp.random(n, n, density=0.02, random_state=10, format="csr")
    far = base + 2 * (far + far.T if symmetric else far)
    tangent = linsolve.TangentSolver(symmetric)
    b = rng.standard_normal(n)
    exact = lambda K: linsolve.solve(K.tocsr(), b, "superlu")  # noqa: E731
    assert np.allclose(tangent.solve(base, b, 1e-8), exact(base), atol=1e-10)  # the first is factored
    assert tangent.factorizations == 1
    near = (base + nudge).tocsr()
    x = tangent.solve(near, b, 1e-8)
    assert tangent.factorizations == 1 and 0 < tangent.krylov_iterations[-1] <= linsolve.KRYLOV_BUDGET
    assert np.linalg.norm(near @ x - b) <= 1e-8 * np.linalg.norm(b)
    x = tangent.solve(far.tocsr(), b, 1e-12)
    assert tangent.factorizations == 2 and tangent.krylov_iterations[-1] < 0
    assert np.allclose(x, exact(far), atol=1e-9)
    tangent.solve(near, b)  # no tolerance: a factorization
    assert tangent.factorizations == 3


def test_the_krylov_solve_meets_its_tolerance_on_the_true_residual_of_a_badly_scaled_tangent():
    """Rows scaled over eight decades (the near-incompressible solid's tangent): preconditioned with
    the factorization of a nearby tangent, the GMRES path reaches its tolerance on K x − b itself in a
    few iterations, without a new factorization. (scipy's left-preconditioned gmres, `M=`, gives up
    here with a residual larger than b: the time protocol factored a tangent at nearly every Newton
    iteration for it, docs/fullfield.md.)"""
    rng = np.random.default_rng(3)
    n = 600
    scale = sp.diags(np.geomspace(1.0, 1e8, n))
    base = (scale @ (sp.random(n, n, density=0.02, random_state=8) + 3 * sp.eye(n))).tocsr()
    near = (base + scale @ (1e-3 * sp.random(n, n, density=0.02, random_state=9))).tocsr()
    b = rng.standard_normal(n)
    tangent = linsolve.TangentSolver(False)
    tangent.solve(base, b, 1e-6)
    x = tangent.solve(near, b, 1e-6)
    assert tangent.factorizations == 1 and 0 < tangent.krylov_iterations[-1] <= linsolve.KRYLOV_BUDGET
    assert np.linalg.norm(near @ x - b) <= 2e-6 * np.linalg.norm(b)


def test_a_tangent_kept_across_solves_preconditions_the_next_solves_first_correction():
    """across_solves (the time protocol's keep_factorization): Newton's first correction of a new solve
    is the Krylov solve on the last factorization, to solver.first_forcing's tolerance."""
    assert first_forcing([1.0], 1e-9) == 1e-6  # what reaches the target, never below 1e-6
    assert first_forcing([1e-9], 1e-9) == 0.1
    assert linsolve.TangentSolver(False, across_solves=True).across_solves


def test_a_nonsymmetric_tangent_preconditioned_by_its_symmetric_parts_ldlt_is_solved_to_the_asked_residual():
    """symmetric_part (the 3D time protocol's stages): the LDLᵀ of (K + Kᵀ)/2 preconditions GMRES on
    K, to the asked relative residual, or to KRYLOV_EXACT where a direct solve was asked (rtol None);
    a K far from symmetric falls back to its own LU (one more factorization)."""
    if linsolve.available_solver() != "pardiso":
        assert not linsolve.TangentSolver(False, symmetric_part=True).symmetric_part  # PARDISO only
        return
    rng = np.random.default_rng(4)
    n = 400
    S = sp.random(n, n, density=0.02, random_state=5)
    spd = (S @ S.T + 4 * sp.eye(n)).tocsr()
    skew = sp.random(n, n, density=0.02, random_state=6)
    near = (spd + 0.05 * (skew - skew.T)).tocsr()  # a small antisymmetric part: the viscous coupling's
    b = rng.standard_normal(n)
    tangent = linsolve.TangentSolver(False, symmetric_part=True)
    assert tangent.factorization.kind == "symmetric"
    x = tangent.solve(near, b)
    assert tangent.factorizations == 1 and tangent.krylov_iterations[-1] > 0
    assert np.linalg.norm(near @ x - b) <= 2 * linsolve.KRYLOV_EXACT * np.linalg.norm(b)
    x = tangent.solve(near, b, 1e-6)  # the kept LDLᵀ serves the next solve
    assert tangent.factorizations == 1 and np.linalg.norm(near @ x - b) <= 2e-6 * np.linalg.norm(b)
    far = (spd + 30 * (skew - skew.T)).tocsr()
    x = linsolve.TangentSolver(False, symmetric_part=True).solve(far, b)
    assert np.allclose(far @ x, b, atol=1e-8 * np.abs(b).max())
