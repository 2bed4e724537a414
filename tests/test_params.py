"""Material parameters: Table 1 defaults, validation that names the parameter."""

import math

import pytest

from contractile.params import Material, ParameterError


def test_table_1_defaults():
    m = Material()
    assert (m.mu_Pa, m.mu_feq_Pa, m.mu_fneq_Pa, m.eta_bar_s) == (10e3, 10e3, 10e3, 0.25)
    assert (m.eps0_F_per_m, m.eps_mr, m.eps_fr) == (8.85e-12, 4.7, 2.7)
    assert m.kappa_Pa == 1e3 * m.mu_Pa


@pytest.mark.parametrize(
    "changes, name",
    [
        ({"mu_Pa": 0.0}, "mu_Pa"),
        ({"mu_Pa": -1.0}, "mu_Pa"),
        ({"mu_feq_ratio": -0.1}, "mu_feq_ratio"),
        ({"eta_bar_s": 0.0}, "eta_bar_s"),
        ({"eps_mr": math.nan}, "eps_mr"),
        ({"eps_fr": math.inf}, "eps_fr"),
        ({"kappa_ratio": 2.0}, "kappa_ratio"),
        ({"mu_Pa": "10"}, "mu_Pa"),
    ],
)
def test_bad_parameters_are_named(changes, name):
    with pytest.raises(ParameterError, match=name) as err:
        Material(**changes)
    assert err.value.name == name


def test_no_viscous_branch_needs_no_relaxation_time():
    assert not Material(mu_fneq_ratio=0.0, eta_bar_s=0.0).has_viscous_branch


def test_field_mode_must_be_known():
    with pytest.raises(ValueError, match="field_mode"):
        Material().law_vector("voltage")
