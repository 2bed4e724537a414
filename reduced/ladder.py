"""The fidelity ladder: each rung by name, with the same interface.

    cap       one unknown (the apex height of a spherical cap), reduced/cap.py
    membrane  N linear elements along the reference radius, reduced/membrane.py
    shell     the membrane plus bending and transverse shear, finite rotations, reduced/shell.py

Each rung is a reduced.rung.Rung over a reduced.rung.Layout: the interface
(layout, expressions, output_expressions, functions) is written there once.
"""

from __future__ import annotations

from contractile.reduced.cap import CapLayout, CapRung
from contractile.reduced.membrane import MembraneLayout, MembraneRung
from contractile.reduced.rung import Rung
from contractile.reduced.shell import ShellLayout, ShellRung

RUNGS = ("cap", "membrane", "shell")
DEFAULT_RUNG = "shell"  # the most accurate: within 1 % of the full field (docs/validation.md)

# The one source of the rungs' inputs u and outputs y, in order (the DAE, the generated C, the FMU):
# u in [Pa, V/m, V/m]; y = output_expressions() in OUTPUT_UNITS, keyed OUTPUT_KEYS in Python's dicts.
INPUT_NAMES = ("pressure", "matrix_field", "fiber_field")
OUTPUT_NAMES = ("peak_deflection", "volume", "twist_center", "min_thickness_stretch", "min_principal_stress")
OUTPUT_UNITS = ("m", "m3", "rad", "1", "Pa")
OUTPUT_KEYS = tuple(name if unit == "1" else f"{name}_{unit}" for name, unit in zip(OUTPUT_NAMES, OUTPUT_UNITS))


class UnknownRung(ValueError):
    """A rung name that is not on the ladder."""


def check_rung(name: str, families: int = 1) -> None:
    if name not in RUNGS:
        raise UnknownRung(f"--rung must be one of {', '.join(RUNGS)}, got {name!r}")
    if families != 1 and name == "cap":
        raise UnknownRung("the orientation-averaged approximation is built on the membrane and shell rungs, not the cap")


def rung_for(name: str, nodes: int, twist: bool, grading: float = 1.0, families: int = 1) -> Rung:
    """The rung object for `name` (cached per layout); families > 1: the membrane with
    orientation-averaged uniform fibers (reduced/averaged.py)."""
    check_rung(name, families)
    if name == "membrane":
        return MembraneRung.of(MembraneLayout(nodes, twist, grading, families))
    if name == "cap":
        return CapRung.of(CapLayout())
    return ShellRung.of(ShellLayout(nodes, twist, grading, families))
