"""Voltage pull-in of a free, equibiaxially stretched isotropic membrane.

In `nominal` mode (Ẽ = V/H held) the free membrane's equilibrium
∂Ψ/∂λ = 0 gives the field as a function of the stretch,

    Ẽ² ε0 ε_mr / μ = λ⁻² − λ⁻⁸,

which rises to a maximum at λ = 4^(1/6) (Ẽ sqrt(ε0 ε_mr/μ) = 0.6874) and then
falls: past that field no equilibrium exists (electromechanical pull-in).
The `law` column is computed from contractile.law by automatic
differentiation; the `closed form` column from the formula above.

    python examples/equibiaxial_pull_in.py
"""

import math

from contractile.params import Material
from contractile.verification import check_pull_in_equibiaxial, equibiaxial_equilibrium_field


def main() -> None:
    material = Material(mu_feq_ratio=0.0, mu_fneq_ratio=0.0)
    field = equibiaxial_equilibrium_field(material)
    scale = material.field_scale_V_per_m()
    print(f"{'λ':>6} {'Ẽ [MV/m]':>10} {'law Ẽ·sqrt(ε/μ)':>16} {'closed form':>12}")
    for i in range(11):
        lam = 1.0 + 0.1 * i
        print(f"{lam:6.2f} {field(lam) / 1e6:10.3f} {field(lam) / scale:16.6f} {math.sqrt(lam**-2 - lam**-8):12.6f}")
    check = check_pull_in_equibiaxial()
    print(f"\npull-in from the law: {check.value:.6f} (Ẽ = {check.value * scale / 1e6:.3f} MV/m) "
          f"at λ = 4^(1/6) = {4 ** (1 / 6):.4f}; closed form {check.expected:.6f}")


if __name__ == "__main__":
    main()
