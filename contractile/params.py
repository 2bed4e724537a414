"""Material parameters (docs/theory.md §5, the seed paper's Table 1), SI units inside.

`Material` is the one typed object every model takes; `Material.validate()`
names the first bad field instead of letting a NaN travel into a solver.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from contractile.law import field_mode_flag

VACUUM_PERMITTIVITY_F_PER_M = 8.85e-12  # the paper's value of ε0 (Table 1)


class ParameterError(ValueError):
    """A material or load parameter outside what the law can represent.

    `name` is the parameter, `requirement` the rule it broke ("must be > 0"),
    so that callers holding the value in other units (a scene file's mu_kPa)
    can restate the message in their own terms.
    """

    def __init__(self, name: str, requirement: str, value: object):
        self.name, self.requirement, self.value = name, requirement, value
        super().__init__(f"material parameter {name} {requirement}, got {value!r}")


@dataclass(frozen=True)
class Material:
    """Parameters of the free energy Ψ of docs/theory.md §2 (SI units).

    mu_Pa          μ, matrix shear modulus [Pa]
    mu_feq_ratio   μ̄_feq = μ_feq/μ, equilibrium fiber modulus ratio [-]
    mu_fneq_ratio  μ̄_fneq = μ_fneq/μ, viscous fiber modulus ratio [-]
    eta_bar_s      η̄, small-strain relaxation time of the viscous branch [s]
    eps0_F_per_m   ε0, vacuum permittivity [F/m]
    eps_mr         ε_mr, matrix relative permittivity [-]
    eps_fr         ε_fr, fiber coupling coefficient (relative) [-]
    kappa_ratio    κ/μ, bulk-to-shear ratio of the 3D penalty Ψ_vol [-]
    """

    mu_Pa: float = 10e3
    mu_feq_ratio: float = 1.0
    mu_fneq_ratio: float = 1.0
    eta_bar_s: float = 0.25
    eps0_F_per_m: float = VACUUM_PERMITTIVITY_F_PER_M
    eps_mr: float = 4.7
    eps_fr: float = 2.7
    kappa_ratio: float = 1e3

    def __post_init__(self) -> None:
        self.validate()

    # --- derived moduli -------------------------------------------------
    @property
    def mu_feq_Pa(self) -> float:
        return self.mu_feq_ratio * self.mu_Pa

    @property
    def mu_fneq_Pa(self) -> float:
        return self.mu_fneq_ratio * self.mu_Pa

    @property
    def kappa_Pa(self) -> float:
        return self.kappa_ratio * self.mu_Pa

    @property
    def eps_matrix_F_per_m(self) -> float:
        """ε0 ε_mr, the matrix permittivity [F/m]."""
        return self.eps0_F_per_m * self.eps_mr

    @property
    def eps_fiber_F_per_m(self) -> float:
        """ε0 ε_fr, the fiber coupling permittivity [F/m]."""
        return self.eps0_F_per_m * self.eps_fr

    @property
    def has_viscous_branch(self) -> bool:
        return self.mu_fneq_ratio > 0.0

    def fiber_active_stress_Pa(self, fiber_field_V_per_m: float) -> float:
        """T0 = ε0 ε_fr Ẽf², the active fiber stress of docs/theory.md §2 [Pa]."""
        return self.eps_fiber_F_per_m * fiber_field_V_per_m**2

    def field_scale_V_per_m(self) -> float:
        """sqrt(μ/(ε0 ε_mr)): the natural unit of the matrix field [V/m]."""
        return math.sqrt(self.mu_Pa / self.eps_matrix_F_per_m)

    # --- checks and conversions -----------------------------------------
    def validate(self) -> None:
        """Raise ParameterError naming the first field the law cannot take."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f.name, "must be a number", value)
            if not math.isfinite(value):
                raise ParameterError(f.name, "must be finite", value)
        for name in ("mu_Pa", "eps0_F_per_m"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(name, "must be > 0", getattr(self, name))
        for name in ("mu_feq_ratio", "mu_fneq_ratio", "eps_mr", "eps_fr", "eta_bar_s"):
            if getattr(self, name) < 0.0:
                raise ParameterError(name, "must be >= 0", getattr(self, name))
        if self.mu_fneq_ratio > 0.0 and self.eta_bar_s == 0.0:
            raise ParameterError("eta_bar_s", "must be > 0 when the viscous branch is present (mu_fneq_ratio > 0)", 0.0)
        if self.kappa_ratio < 10.0:
            raise ParameterError("kappa_ratio", "must be >= 10 (near-incompressibility)", self.kappa_ratio)

    def replace(self, **changes: float) -> "Material":
        return replace(self, **changes)

    def as_dict(self) -> dict:
        return asdict(self)

    def law_vector(self, field_mode: str, relaxed: bool = False) -> np.ndarray:
        """Parameters in the order of `contractile.law.PARAMETER_NAMES` (law_parameters).

        relaxed=True describes the fully relaxed (steady) state: λv² = I4, so
        Ψ_fneq and its stress vanish identically and μ_fneq is passed as 0.
        """
        fields = {**self.as_dict(), "mu_fneq_ratio": 0.0} if relaxed else self.as_dict()
        return np.array(law_parameters(fields, field_mode_flag(field_mode)))


def law_parameters(fields: dict, true_mode) -> list:
    """The law's p = (μ, μ̄_feq μ, μ̄_fneq μ, κ̄ μ, ε0 ε_mr, ε0 ε_fr, t) (contractile.law.PARAMETER_NAMES)
    from Material's fields by name; numbers or CasADi symbols (the generated model's θ, reduced/codegen.py)."""
    mu, eps0 = fields["mu_Pa"], fields["eps0_F_per_m"]
    return [mu, fields["mu_feq_ratio"] * mu, fields["mu_fneq_ratio"] * mu, fields["kappa_ratio"] * mu,
            eps0 * fields["eps_mr"], eps0 * fields["eps_fr"], true_mode]


