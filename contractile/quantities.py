"""Quantities of interest of docs/theory.md §7, computed the same way for every model.

Each model hands over sampled mid-surface data (profiles, a time series,
in-plane stresses); these functions turn them into the reported numbers.
"""

from __future__ import annotations

import numpy as np

TWIST_RADIUS_FRACTION = 0.1  # twist_center_deg is read at ρ = R/10 (docs/theory.md §7)
HENCKY_COEFFICIENT = 0.595  # ν = 1/2 (0.653 at ν = 0.3); tests/test_reduced_membrane.py solves the BVP for it


def hencky_centre_deflection(pressure_Pa: float, radius_m: float, thickness_m: float, mu_Pa: float) -> float:
    """Hencky's small-strain estimate of a clamped membrane's centre deflection [m]:
    w0 = c a (p a / (E H))^(1/3) with E = 3μ (incompressible), odd in p (a negative
    pressure bulges the sheet the other way). Both models start their load paths from it."""
    return float(HENCKY_COEFFICIENT * radius_m * np.cbrt(pressure_Pa * radius_m / (3 * mu_Pa * thickness_m)))


def peak_deflection(w) -> float:
    """The out-of-plane displacement of largest magnitude, with its sign [m]."""
    w = np.asarray(w, dtype=float)
    return float(w[np.argmax(np.abs(w))])


def slope_and_curvature(x, w) -> tuple[np.ndarray, np.ndarray]:
    """dw/dx [-] and κ = w''/(1 + w'²)^(3/2) [1/m] of a centerline w(x)
    by second-order finite differences on its (possibly uneven) samples."""
    x = np.asarray(x, dtype=float)
    w = np.asarray(w, dtype=float)
    slope = np.gradient(w, x, edge_order=2)
    second = np.gradient(slope, x, edge_order=2)
    return slope, second / (1 + slope**2) ** 1.5


def twist_at(rho, twist_deg, radius_m: float, fraction: float = TWIST_RADIUS_FRACTION) -> float:
    """Twist [deg] interpolated at the material radius ρ = fraction·R."""
    rho = np.asarray(rho, dtype=float)
    order = np.argsort(rho)
    target = fraction * radius_m
    if not rho[order][0] <= target <= rho[order][-1]:
        raise ValueError(f"twist profile covers ρ in [{rho.min():.3g}, {rho.max():.3g}] m, not ρ = {target:.3g} m")
    return float(np.interp(target, rho[order], np.asarray(twist_deg, dtype=float)[order]))


def axisymmetric_volume(r, z) -> float:
    """Volume between a surface of revolution and its base plane [m³].

    The meridian (r, z) runs from the axis (r = 0) to the rim (z = 0); by
    Pappus V = −∫ π r² dz along it (trapezoidal in r², exact for a cone).
    """
    r = np.asarray(r, dtype=float)
    z = np.asarray(z, dtype=float)
    r2 = r**2
    return float(-np.sum(np.pi * 0.5 * (r2[1:] + r2[:-1]) * np.diff(z)))


def volume_under_quads(x, quads) -> float:
    """Volume between a deformed surface of bilinear quads and the plane z = 0 [m³]:
    V = ∫ z n_z da = Σ ∫ z (x,ξ × x,η)_z dξ dη (2 × 2 Gauss), quads counter-clockwise
    seen from +z. x: current node positions (n, 3)."""
    x = np.asarray(x, dtype=float)
    corners = x[np.asarray(quads)]  # (n_quads, 4, 3)
    g = 1 / np.sqrt(3)
    volume = 0.0
    for a in (-g, g):
        for b in (-g, g):
            N = np.array([(1 - a) * (1 - b), (1 + a) * (1 - b), (1 + a) * (1 + b), (1 - a) * (1 + b)]) / 4
            dNa = np.array([-(1 - b), (1 - b), (1 + b), -(1 + b)]) / 4
            dNb = np.array([-(1 - a), -(1 + a), (1 + a), (1 - a)]) / 4
            z = corners[:, :, 2] @ N
            xa, xb = corners.transpose(0, 2, 1) @ dNa, corners.transpose(0, 2, 1) @ dNb
            volume += float(np.sum(z * (xa[:, 0] * xb[:, 1] - xa[:, 1] * xb[:, 0])))
    return volume


def min_in_plane_principal(s11, s22, s12) -> np.ndarray:
    """Smaller eigenvalue of the in-plane stress [[s11, s12], [s12, s22]] [Pa]."""
    s11, s22, s12 = (np.asarray(a, dtype=float) for a in (s11, s22, s12))
    mean = 0.5 * (s11 + s22)
    return mean - np.hypot(0.5 * (s11 - s22), s12)


def response_times(t_on_s: float, end_s: float, eta_bar_s: float, samples: int) -> np.ndarray:
    """Where a time response is sampled: t_on_s, then `samples` equal intervals to end_s, with a
    geometric grid from η̄/100 to 20 η̄ after the step added where those intervals are coarser
    than η̄/20, so that t63 and t90 (about η̄ after the step) are resolved at any η̄ (at η̄/25,
    t90 is within 1e-4 of its value at η̄/100: docs/reduced.md)."""
    span = end_s - t_on_s
    grid = np.linspace(0.0, span, samples + 1)
    if span / samples > eta_bar_s / 20:
        grid = np.union1d(grid, np.geomspace(eta_bar_s / 100, min(span, 20 * eta_bar_s), 400))
    return t_on_s + grid


def step_response(t_s, w, t_on_s: float, w_before: float, w_final: float) -> dict:
    """t63_s, t90_s and instant_fraction of a response to a step at t_on_s.

    t_s, w: the response from the step on; the first sample is the value just
    after the step (t = t_on_s). w_before: the value just before the step;
    w_final: the fully relaxed value under the new loads. A fraction f is
    reached when (w − w_before)/(w_final − w_before) first reaches f (linear
    interpolation between samples); never reaching it gives None.
    """
    t = np.asarray(t_s, dtype=float)
    w = np.asarray(w, dtype=float)
    if t.size < 2 or t[0] != t_on_s:
        raise ValueError("the response must start with the sample just after the step, at t = t_on_s")
    change = w_final - w_before
    if change == 0:
        raise ValueError("the step changes nothing (w_final == w_before): no time response to measure")
    fraction = (w - w_before) / change
    out = {"instant_fraction": float(fraction[0])}
    for name, level in (("t63_s", 0.63), ("t90_s", 0.90)):
        reached = np.nonzero(fraction >= level)[0]
        if reached.size == 0:
            out[name] = None
        elif reached[0] == 0:
            out[name] = 0.0
        else:
            i = reached[0]
            f0, f1 = fraction[i - 1], fraction[i]
            out[name] = float(t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1]) - t_on_s)
    return out
