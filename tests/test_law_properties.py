"""Structural properties of the law: stress-free reference, symmetry, objectivity,
exact tangent, κ-insensitivity."""

import casadi as ca
import numpy as np
import pytest

from contractile import law, verification
from contractile.kernels import Kernel
from contractile.law import membrane_point_function, solid_point_function
from contractile.params import Material
from contractile.verification import E_Z, random_deformation, stresses


@pytest.mark.parametrize("mode", ["true", "nominal"])
def test_reference_state_is_stress_free(mode):
    out = stresses(Material(), np.eye(3), [0.0, 1.0, 0.0], mode)
    assert np.abs(out["P"]).max() < 1e-9 * Material().mu_Pa
    assert out["psi"] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("mode", ["true", "nominal"])
def test_second_piola_kirchhoff_stress_is_symmetric(mode):
    rng = np.random.default_rng(5)
    for _ in range(10):
        F = random_deformation(rng)
        S = stresses(Material(), F, [0.6, 0.8, 0.0], mode, Em=7e6, Ef=9e6, q=0.05)["S"]
        assert np.abs(S - S.T).max() < 1e-9 * np.abs(S).max()


@pytest.mark.parametrize("mode", ["true", "nominal"])
def test_cauchy_stress_is_objective(mode):
    rng = np.random.default_rng(6)
    for _ in range(10):
        F = random_deformation(rng)
        Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        Q *= np.sign(np.linalg.det(Q))
        kwargs = dict(field_mode=mode, Em=7e6, Ef=9e6, q=-0.03)
        s = stresses(Material(), F, [0.0, 1.0, 0.0], **kwargs)["sigma"]
        s_rot = stresses(Material(), Q @ F, [0.0, 1.0, 0.0], **kwargs)["sigma"]
        assert np.abs(s_rot - Q @ s @ Q.T).max() < 1e-9 * np.abs(s).max()


def test_consistent_tangent_matches_central_differences():
    check = verification.check_tangent_finite_differences(seed=21)
    assert check.error < 1e-6, check


def test_tangent_without_viscous_flow_is_the_plain_hessian():
    """h = 0 (q held): A must equal the FD derivative of P at fixed q."""
    check = verification.check_tangent_finite_differences(seed=22, h=0.0)
    assert check.error < 1e-6, check


def test_results_change_less_than_0_2_percent_from_kappa_1e3_to_1e4():
    assert verification.check_kappa_insensitivity().passed


def test_relaxed_parameters_remove_the_viscous_stress():
    F = np.diag([1.3, 0.9, 1 / 1.17])
    relaxed = stresses(Material(), F, [1.0, 0, 0], relaxed=True)["P"]
    no_branch = stresses(Material(mu_fneq_ratio=0.0), F, [1.0, 0, 0])["P"]
    assert np.allclose(relaxed, no_branch, rtol=0, atol=1e-9)


def test_membrane_energy_equals_solid_energy_at_unit_jacobian():
    """One law: the membrane's Ψ(C2) is the solid's Ψ(F) for F = diag(F2, 1/det F2)."""
    rng = np.random.default_rng(7)
    p = Material().law_vector("true")
    for _ in range(5):
        F2 = np.eye(2) + 0.2 * rng.standard_normal((2, 2))
        if np.linalg.det(F2) < 0.3:
            continue
        F = np.zeros((3, 3))
        F[:2, :2] = F2
        F[2, 2] = 1 / np.linalg.det(F2)
        C2 = F2.T @ F2
        psi_m = float(membrane_point_function()([C2[0, 0], C2[1, 1], C2[0, 1]], [0.6, 0.8], 0.02, 5e6, 8e6, p)[0])
        psi_s = stresses(Material(), F, [0.6, 0.8, 0.0], "true", Em=5e6, Ef=8e6, q=0.02)["psi"]
        assert psi_m == pytest.approx(psi_s, rel=1e-10, abs=1e-9)


def test_membrane_stress_is_twice_the_energy_gradient():
    f = membrane_point_function()
    p = Material().law_vector("nominal")
    c = np.array([1.4, 1.1, 0.2])
    psi, S2 = f(c, [1.0, 0.0], 0.0, 6e6, 4e6, p)
    step = 1e-7
    for i, weight in enumerate([2.0, 2.0, 1.0]):
        dc = np.zeros(3)
        dc[i] = step
        fd = (float(f(c + dc, [1.0, 0.0], 0.0, 6e6, 4e6, p)[0]) - float(f(c - dc, [1.0, 0.0], 0.0, 6e6, 4e6, p)[0])) / (2 * step)
        assert float(S2[i]) == pytest.approx(weight * fd, rel=1e-6)


def test_solid_kernel_psi_matches_stress_function():
    rng = np.random.default_rng(8)
    F = np.array([random_deformation(rng).ravel() for _ in range(4)])
    p = Material().law_vector("true")
    P, _, psi = Kernel(solid_point_function())(F, [0, 1.0, 0], E_Z, 0.0, 0.0, 3e6, 2e6, p)
    for k in range(4):
        ref = stresses(Material(), F[k].reshape(3, 3), [0, 1.0, 0], "true", Em=3e6, Ef=2e6)
        assert np.allclose(P[k], ref["P"].ravel(), rtol=1e-12, atol=1e-8)
        assert psi[k, 0] == pytest.approx(ref["psi"], rel=1e-12)


def test_isochoric_energy_equals_solid_energy_with_its_derivatives_when_det_f_is_one_by_construction():
    """The shell's layers build F = [g1, g2, g3/det G] (det F ≡ 1): the isochoric form drops
    J^(−2/3) and J⁻², and must give the solid's Ψ and its gradient and Hessian in G."""
    G = ca.SX.sym("G", 3, 3)
    F = ca.horzcat(G[:, 0], G[:, 1], G[:, 2] / ca.det(G))
    a0, normal = ca.DM([0.6, 0.8, 0.0]), ca.DM([0.0, 0.0, 1.0])
    q, Em, Ef, p = 0.03, 4e6, 7e6, Material().law_vector("nominal")
    forms = []
    for energy in (law.solid_energy, law.isochoric_energy):
        psi = energy(F, a0, normal, q, Em, Ef, p)
        g = ca.gradient(psi, ca.vec(G))
        forms.append(ca.Function("psi", [G], [psi, g, ca.jacobian(g, ca.vec(G))]))
    rng = np.random.default_rng(11)
    for _ in range(5):
        value = np.eye(3) + 0.25 * rng.standard_normal((3, 3))
        if np.linalg.det(value) < 0.3:
            continue
        for a, b in zip(*(f(value) for f in forms)):
            a, b = np.array(a), np.array(b)
            assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()
