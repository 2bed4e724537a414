"""What every rung of the ladder provides (reduced/ladder.py), written once.

A rung is built from a layout, a frozen dataclass that says which unknowns
are free (`Layout`), and gives three things under shared names: the CasADi
symbols and expressions (`expressions`: x, R, H, pressure, a0, Em, Ef, q, p;
Π as `total`, ∇Π as `grad`, V, per element C2, S2, per viscous state I4), the
outputs in reduced.ladder.OUTPUT_NAMES' order (`output_expressions`), and the
compiled Functions of (x, R, H, pressure, a0, Em, Ef, q, p) (`functions`:
energy, residual, jacobian, outputs, fiber_invariant). The steady solver, the
DAE, the generated C and the FMU are written against this interface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import casadi as ca
import numpy as np

from contractile.law import PARAMETER_NAMES


class Layout(Protocol):
    """Sizes and tables of a rung for one scene's layout."""

    nodes: int
    twist: bool

    @property
    def size(self) -> int: ...  # unknowns x

    @property
    def viscous_states(self) -> int: ...  # q

    def initial_guess(self, data, pressure: float) -> np.ndarray: ...

    def stage_order(self, viscous: bool) -> np.ndarray: ...  # w = (x, q) in the band solver's order

    @property
    def is_position(self) -> np.ndarray: ...  # which unknowns are lengths (scaled by R in the C)

    def area_weights(self) -> np.ndarray: ...  # per unknown, the area it moves (the error norm)

    def profile(self, x, radius: float) -> dict: ...  # rho, r, z, psi along the radius


@dataclass(frozen=True)
class RadialLayout:
    """The nodes of the rungs along the reference radius: ρ_i = R (i/N)^grading, i = 0 … N."""

    nodes: int  # N elements, N + 1 nodes
    twist: bool  # the twist ψ(ρ) is an unknown (spiral fibers)
    grading: float = 1.0  # > 1 refines toward the centre
    families: int = 1  # > 1: uniform fibers averaged over K orientations (reduced/averaged.py)

    def reference_radii(self, radius: float) -> np.ndarray:
        return radius * (np.arange(self.nodes + 1) / self.nodes) ** self.grading


class Rung(ABC):
    """A rung's shared set-up: the layout, one instance per layout (`of`), the symbol table."""

    prefix = "rung"  # the compiled Functions' name prefix

    def __init__(self, layout: Layout):
        self.layout = layout

    @classmethod
    def of(cls, layout: Layout) -> "Rung":
        """The rung of `layout`, built once: its compiled Functions are shared by every caller."""
        return _rung(cls, layout)

    def symbols(self, kind=ca.SX) -> dict:
        """x (the layout's unknowns), R, H, pressure, a0 (2), Em, Ef, q (viscous states), p (the law's
        parameters, contractile.law.PARAMETER_NAMES) as `kind` (SX or MX) symbols."""
        L = self.layout
        return {"x": kind.sym("x", L.size), "R": kind.sym("R"), "H": kind.sym("H"), "pressure": kind.sym("pressure"),
                "a0": kind.sym("a0", 2), "Em": kind.sym("Em"), "Ef": kind.sym("Ef"),
                "q": kind.sym("q", L.viscous_states), "p": kind.sym("p", len(PARAMETER_NAMES))}

    @property
    @abstractmethod
    def expressions(self) -> dict:
        """The shared symbols and the rung's expressions under the shared names (a cached_property)."""

    @abstractmethod
    def output_expressions(self, e: dict | None = None):
        """The outputs in reduced.ladder.OUTPUT_NAMES' order, from `e` (default: expressions)."""

    @property
    @abstractmethod
    def functions(self) -> dict:
        """The compiled Functions (a cached_property)."""


@lru_cache(maxsize=64)
def _rung(cls, layout):
    return cls(layout)
