"""What the validation covers, and the warning a result outside it carries (docs/theory.md §8.3).

Every catalog scene has a full-field reference that the reduced rungs are held
against (docs/validation.md), so the catalog's span in the dimensionless groups
that govern the physics is the range the validation covers. A scene is
compared group by group; the groups, not the raw inputs, are what decide
whether two sheets are the same problem (a tenfold μ with a √10-fold field is):

- the matrix's electric stress ε0 ε_mr E_m²/μ and the fibers' ε0 ε_fr E_f²/μ;
- the membrane load p R/(μ H);
- the slenderness H/R;
- the fiber moduli μ̄_feq and μ̄_fneq.

η̄ only scales time (a protocol at another η̄ is the same response on another
clock), so it is no group. A result outside the range is computed as asked,
never clamped: it carries one warning per group, in result.json and on the CLI.
"""

from __future__ import annotations

import functools
import math

from contractile.scene import Scene, catalog_names, load_scene

REL_TOL = 1e-9  # a group equal to the catalog's bound, up to round-off, is inside


def _matrix_electric_stress(scene: Scene) -> float:
    m = scene.material
    field = max((z.matrix_field_MV_per_m for z in scene.zones), default=0.0) * 1e6
    return m.eps0_F_per_m * m.eps_mr * field ** 2 / m.mu_Pa


def _fiber_electric_stress(scene: Scene) -> float:
    m = scene.material
    field = max((z.fiber_field_MV_per_m for z in scene.zones), default=0.0) * 1e6
    return m.eps0_F_per_m * m.eps_fr * field ** 2 / m.mu_Pa


def _radius_m(scene: Scene) -> float:
    """The radius of a disc, the half-width of a rectangle: the span the pressure bends."""
    g = scene.geometry
    return g.radius_mm * 1e-3 if g.shape == "circle" else min(g.half_length_m, g.half_width_m)


GROUPS = {  # name: (value of a scene, how it is written)
    "matrix electric stress": (_matrix_electric_stress, "eps0 eps_mr E_m^2/mu"),
    "fiber electric stress": (_fiber_electric_stress, "eps0 eps_fr E_f^2/mu"),
    "membrane load": (lambda s: s.load.pressure_Pa * _radius_m(s) / (s.material.mu_Pa * s.geometry.thickness_mm * 1e-3),
                      "p R/(mu H)"),
    "slenderness": (lambda s: s.geometry.thickness_mm * 1e-3 / _radius_m(s), "H/R"),
    "equilibrium fiber modulus": (lambda s: s.material.mu_feq_ratio, "mu_feq/mu"),
    "viscous fiber modulus": (lambda s: s.material.mu_fneq_ratio, "mu_fneq/mu"),
}


@functools.cache
def envelope() -> dict[str, tuple[float, float]]:
    """[smallest, largest] of every group over the catalog's scenes."""
    scenes = [load_scene(name) for name in catalog_names()]
    values = {name: [group(scene) for scene in scenes] for name, (group, _) in GROUPS.items()}
    return {name: (min(v), max(v)) for name, v in values.items()}


def outside(scene: Scene) -> dict[str, tuple[float, float, float]]:
    """The groups of `scene` outside the envelope: name → (value, smallest, largest)."""
    out = {}
    for name, (low, high) in envelope().items():
        value = GROUPS[name][0](scene)
        slack = REL_TOL * max(abs(low), abs(high), 1e-300)
        if not (low - slack <= value <= high + slack) or not math.isfinite(value):
            out[name] = (value, low, high)
    return out


def warnings(scene: Scene) -> list[str]:
    """One sentence per group outside the validated range."""
    return [f"{name} {GROUPS[name][1]} = {value:.4g} lies outside [{low:.4g}, {high:.4g}], the range the catalog's "
            "full-field references cover (docs/validation.md): the result is computed as asked, not validated there"
            for name, (value, low, high) in outside(scene).items()]
