"""The law against closed-form homogeneous solutions (docs/theory.md §2–§4)."""

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from scipy.optimize import minimize_scalar

from contractile import verification

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.validation
def test_free_equibiaxial_membrane_pulls_in_at_0_6874():
    """Derived here, not read from verification.py: Ψ = μ/2 (2λ² + λ⁻⁴ − 3) − ε/2 Ẽ² λ⁴
    (incompressible, nominal mode: E = Ẽ λ²), ∂Ψ/∂λ = 0 gives ε Ẽ²/μ = λ⁻² − λ⁻⁸, whose
    maximum (found numerically here) is the pull-in. The law's value (AD of
    contractile.law.membrane_energy) and verification's closed form must both meet it.

    Source: the free equibiaxial membrane's energy derived by hand in this docstring (Zhao & Suo, Appl. Phys. Lett. 91, 061921, 2007, give the same pull-in stretch 4^(1/6))
    """
    best = minimize_scalar(lambda lam: -(lam**-2 - lam**-8), bounds=(1.01, 2.0), method="bounded",
                           options={"xatol": 1e-12})
    field, stretch = math.sqrt(-best.fun), best.x
    check = verification.check_pull_in_equibiaxial()
    assert check.expected == pytest.approx(field, rel=1e-12)  # verification's sqrt(3/4 · 4^(-1/3))
    assert check.value == pytest.approx(field, rel=1e-9)  # the law; flat at the maximum, so tight
    assert stretch == pytest.approx(4 ** (1 / 6), rel=1e-6)
    assert check.passed, check


@pytest.mark.validation
def test_uniaxial_along_fibers_matches_hand_derived_nominal_stress():
    """Uniaxial tension along the fibers: the law's nominal stress is the hand-derived one.

    Source: the nominal stress of uniaxial tension along the fibers, derived by hand for the neo-Hookean matrix plus the fiber term (contractile.verification holds the hand derivation, not the law's AD)
    """
    assert verification.check_uniaxial_along_fibers().passed


@pytest.mark.validation
def test_uniaxial_across_fibers_matches_hand_derived_nominal_stress():
    """Uniaxial tension across the fibers: the law's nominal stress is the hand-derived one.

    Source: the nominal stress of uniaxial tension across the fibers, derived by hand (contractile.verification)
    """
    assert verification.check_uniaxial_across_fibers().passed


@pytest.mark.validation
@pytest.mark.parametrize("stretch", [0.8, 1.2, 2.0])
def test_uniaxial_checks_hold_off_the_default_stretch(stretch):
    """The hand-derived uniaxial checks hold at other stretches than the default one.

    Source: the hand-derived uniaxial stresses (contractile.verification) at other stretches
    """
    assert verification.check_uniaxial_along_fibers(stretch=stretch, fiber_field=6e6).passed
    assert verification.check_uniaxial_across_fibers(stretch=stretch, fiber_field=6e6).passed


@pytest.mark.validation
def test_nominal_mode_matrix_term_is_the_maxwell_stress_for_any_deformation():
    """Nominal mode: the matrix term is the Maxwell stress for any deformation.

    Source: the Maxwell stress of a dielectric, ε(E⊗E − ½|E|² I) (Suo, Acta Mech. Solida Sin. 23, 2010), in nominal form
    """
    assert verification.check_maxwell_nominal(seed=10).passed


@pytest.mark.validation
def test_true_mode_matrix_term_is_eps_E2_n_n_up_to_a_pressure():
    """True mode: the matrix term is ε|E|² n⊗n up to a pressure.

    Source: the Maxwell stress ε|E|² n⊗n of a field along n, up to the incompressibility pressure (Suo 2010)
    """
    assert verification.check_true_mode_normal_stress(seed=11).passed


@pytest.mark.validation
def test_fiber_term_is_T0_a_a_over_J():
    """The fiber term's Cauchy stress is T0 a⊗a/J.

    Source: the active-stress form of a contractile fiber, σ = T0 a⊗a/J (as in active cardiac mechanics; docs/theory.md §4)
    """
    assert verification.check_fiber_active_stress(seed=12).passed


def test_the_checks_can_fail(monkeypatch):
    """A check whose law is wrong must not pass: the law's stress of the uniaxial check is
    made 0.1 % too large (10x the check's tolerance of 1e-4), and Check.passed must say so.
    A non-finite error never passes, and the tolerance is a strict bound."""
    assert verification.check_uniaxial_along_fibers().passed
    law_state = verification.uniaxial_state
    monkeypatch.setattr(verification, "uniaxial_state", lambda *a, **k: (law_state(*a, **k)[0], 1.001 * law_state(*a, **k)[1]))
    wrong = verification.check_uniaxial_along_fibers()
    assert wrong.error == pytest.approx(1e-3, abs=1e-6)  # 1e-3 plus the unmodified law's own error (~1e-7)
    assert not wrong.passed
    assert not verification.Check("nan", math.nan, 1.0, math.nan, 1e-4).passed
    assert not verification.Check("inf", math.inf, 1.0, math.inf, 1e-4).passed
    assert not verification.Check("at the tolerance", 1.0, 1.0, 1e-4, 1e-4).passed
    assert verification.Check("below the tolerance", 1.0, 1.0, 0.99e-4, 1e-4).passed


@pytest.mark.validation
def test_pull_in_example_runs_and_agrees_with_the_closed_form(tmp_path):
    """The example is a test too: run as a user runs it, from a folder outside the clone, its law column
    is its closed-form column on every row, and its pull-in is the closed form's maximum.

    Source: the free equibiaxial sheet's closed-form pull-in, sqrt(3/4 · 4^(−1/3)) at λ = 4^(1/6)
    """
    proc = subprocess.run([sys.executable, str(EXAMPLES / "equibiaxial_pull_in.py")], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines() if re.fullmatch(r"\s*\d\.\d\d(\s+[\d.]+){3}", line)]
    assert len(rows) == 11
    for lam, _, law, closed in ([float(v) for v in row] for row in rows):
        assert closed == pytest.approx(math.sqrt(lam**-2 - lam**-8), abs=1e-6)
        assert law == pytest.approx(closed, abs=1e-6)
    pull_in = float(re.search(r"pull-in from the law: (\d\.\d+)", proc.stdout)[1])
    assert pull_in == pytest.approx(math.sqrt(0.75 * 4 ** (-1 / 3)), abs=1e-6)