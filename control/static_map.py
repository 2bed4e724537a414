"""The static map: for a pressure, the relaxed steady peak over both fields, with its boundaries.

On a grid of (matrix, fiber) fields, the steady relaxed equilibrium alg(z, u) = 0 of a rung
(reduced.dae, steady) is followed by continuation: along the fiber field at zero matrix field,
then along the matrix field in each row, in quarter steps. A step whose Newton solve fails or
whose pull-in margin is < 0 ends the row: past it the sheet has pulled in (nominal field mode)
and the points are NaN. From the grid:

    reachable(margin_min)   the peaks [mm] reachable with the margin kept above margin_min
    fields_for(target_mm)   per fiber field, the matrix field that gives the target peak
    plot(path)              peak contours, the pull-in (margin = margin_min) and wrinkling
                            (σ_min = 0) boundaries, the target's iso-line
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import brentq

from contractile.control.model import MM, MV, STRESS
from contractile.reduced.dae import PEAK, build


@dataclass
class StaticMap:
    pressure_Pa: float
    matrix_MV: np.ndarray  # grid axis [MV/m]
    fiber_MV: np.ndarray  # grid axis [MV/m]
    peak_mm: np.ndarray  # [fiber, matrix]; NaN past pull-in
    margin: np.ndarray
    stress_kPa: np.ndarray
    rung: str

    def reachable(self, margin_min: float = 0.0) -> tuple[float, float]:
        """The smallest and largest steady peak [mm] on the grid with margin >= margin_min."""
        ok = np.isfinite(self.peak_mm) & (self.margin >= margin_min)
        return float(self.peak_mm[ok].min()), float(self.peak_mm[ok].max())

    def fields_for(self, target_mm: float, margin_min: float = 0.0) -> np.ndarray:
        """Rows (matrix, fiber) [MV/m]: for each fiber field on the grid, the matrix field that gives
        target_mm with the margin kept: the row's peaks interpolated by a monotone cubic (PCHIP) in the
        squared field, as the law depends on E², and solved for the target (Brent). Rows that cannot
        reach it are left out."""
        rows = []
        for i, fiber in enumerate(self.fiber_MV):
            ok = np.isfinite(self.peak_mm[i]) & (self.margin[i] >= margin_min)
            ok &= np.cumprod(ok).astype(bool)  # the stable stretch from zero field
            squared, peak = self.matrix_MV[ok] ** 2, self.peak_mm[i, ok]
            if len(peak) < 2 or not peak[0] <= target_mm <= peak[-1] or np.any(np.diff(peak) <= 0):
                continue
            curve = PchipInterpolator(squared, peak)
            rows.append((np.sqrt(brentq(lambda e2: curve(e2) - target_mm, squared[0], squared[-1], xtol=1e-12)), fiber))
        return np.array(rows).reshape(-1, 2)

    def plot(self, path, target_mm: float | None = None, margin_min: float | None = None):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        M, F = np.meshgrid(self.matrix_MV, self.fiber_MV)
        filled = ax.contourf(M, F, self.peak_mm, levels=20, cmap="viridis")
        fig.colorbar(filled, label="relaxed steady peak deflection [mm]")
        pulled = ~np.isfinite(self.peak_mm)
        if pulled.any():
            ax.contourf(M, F, pulled.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
            ax.plot([], [], "s", color="none", mec="k", label="pulled in (no stable state)")
        ax.contour(M, F, np.nan_to_num(self.stress_kPa, nan=-1e9), levels=[0.0], colors="w", linestyles="--")
        ax.plot([], [], "w--", label="wrinkling boundary σ_min = 0 (left/below: taut)")
        if margin_min is not None:
            ax.contour(M, F, np.nan_to_num(self.margin, nan=-1e9), levels=[margin_min], colors="r")
            ax.plot([], [], "r-", label=f"pull-in margin = {margin_min:g}")
        if target_mm is not None:
            line = self.fields_for(target_mm, margin_min or 0.0)
            ax.plot(line[:, 0], line[:, 1], "k-", lw=2, label=f"fields giving {target_mm:.2f} mm")
        low, high = self.reachable(margin_min or 0.0)
        ax.set_title(f"{self.rung} rung, {self.pressure_Pa:g} Pa: reachable {low:.2f} to {high:.2f} mm", fontsize=10)
        ax.set_xlabel("matrix field [MV/m]")
        ax.set_ylabel("fiber field [MV/m]")
        ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path


def static_map(scene, rung: str = "shell", nodes: int = 12, matrix_max_MV: float = 12.0, fiber_max_MV: float = 15.0,
               points: int = 25, pressure_Pa: float | None = None) -> StaticMap:
    """The map of `rung` on `scene` at `pressure_Pa` (default the scene's) over [0, max]² fields."""
    if pressure_Pa is not None:
        scene = replace(scene, load=replace(scene.load, pressure_Pa=pressure_Pa))
    model = build(scene, nodes=nodes, steady=True, rung=rung)  # z0: the passive state at this pressure
    if len(model.input_names) != 3:
        raise ValueError(f"scene {scene.name!r} is passive: it has no fields to map")
    p = scene.load.pressure_Pa
    none = ca.DM.zeros(0)
    z, u = ca.MX.sym("z", model.n_z), ca.MX.sym("u", 3)
    newton = ca.rootfinder("static", "newton", ca.Function("g", [z, u], [model.alg(none, z, u)]),
                           {"abstol": 1e-11, "error_on_fail": True})
    matrix, fiber = np.linspace(0, matrix_max_MV, points), np.linspace(0, fiber_max_MV, points)
    peak, margin, stress = (np.full((points, points), np.nan) for _ in range(3))

    def follow(z0, before, after):
        """z at fields `after` from z0 at `before`, in quarters; None where the sheet pulls in."""
        zz = z0
        for tau in (0.25, 0.5, 0.75, 1.0):
            uu = np.concatenate([[p], MV * ((1 - tau) * before + tau * after)])
            try:
                zz = np.array(newton(zz, uu)).ravel()
            except RuntimeError:
                return None
            if not np.all(np.isfinite(zz)) or model.pullin_margin(none, zz, uu) < 0:
                return None
        return zz

    z_row = np.asarray(model.z0)
    for i, f in enumerate(fiber):
        z_row = follow(z_row, np.array([0.0, fiber[i - 1] if i else 0.0]), np.array([0.0, f])) if z_row is not None else None
        zz = z_row
        for j, m in enumerate(matrix):
            if zz is None:
                break
            if j:
                zz = follow(zz, np.array([matrix[j - 1], f]), np.array([m, f]))
                if zz is None:
                    break
            uu = np.concatenate([[p], MV * np.array([m, f])])
            y = np.array(model.outputs(none, zz, uu)).ravel()
            peak[i, j], stress[i, j] = MM * y[PEAK], y[STRESS] / 1e3
            margin[i, j] = model.pullin_margin(none, zz, uu)
    return StaticMap(p, matrix, fiber, peak, margin, stress, rung)
