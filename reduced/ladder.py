"""The fidelity ladder: each rung by name, with the same interface.

    cap       one unknown (the apex height of a spherical cap), reduced/cap.py
    membrane  N linear elements along the reference radius, reduced/membrane.py
    shell     the membrane plus bending with finite rotations, reduced/shell.py

A rung has `layout` (sizes, initial guess, node order, which unknowns are
lengths, area weights), `expressions` (CasADi symbols under shared names),
`functions` (compiled residual, Jacobian, energy, fiber invariant, volume)
and `output_expressions()` (peak, volume, twist, thickness stretch, smallest
principal stress).
"""

from __future__ import annotations

from reduced.cap import CapLayout, CapRung
from reduced.membrane import MembraneLayout, MembraneRung
from reduced.shell import ShellLayout, ShellRung

RUNGS = ("cap", "membrane", "shell")
BUILT_RUNGS = ("cap", "membrane", "shell")
DEFAULT_RUNG = "shell"  # the most accurate: within 1 % of the full field (docs/validation.md)


class RungNotBuilt(ValueError):
    """A rung that is named but not built, or an unknown name."""


def rung_for(name: str, nodes: int, twist: bool, grading: float = 1.0):
    """The rung object for `name` (cached per layout)."""
    if name == "membrane":
        return MembraneRung.of(MembraneLayout(nodes, twist, grading))
    if name == "cap":
        return CapRung.of(CapLayout())
    if name == "shell":
        return ShellRung.of(ShellLayout(nodes, twist, grading))
    if name in RUNGS:
        raise RungNotBuilt(f"the {name} rung is not built yet; use --rung {' or '.join(BUILT_RUNGS)}")
    raise RungNotBuilt(f"--rung must be one of {', '.join(RUNGS)}, got {name!r}")
