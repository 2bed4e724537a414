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


VISCOUS_LEVEL = 1 - np.exp(-1.0)  # 63.2 %: the viscous remainder's time constant, exact for an exponential remainder
POOR_CONDITION = 5.0  # a crossing time with κ above this is reported, not judged (docs/validation.md)


def normalized_response(w, w_before: float, w_final: float) -> np.ndarray:
    """f = (w − w_before)/(w_final − w_before): 0 before the step, 1 fully relaxed."""
    change = w_final - w_before
    if change == 0:
        raise ValueError("the step changes nothing (w_final == w_before): no time response to measure")
    return (np.asarray(w, dtype=float) - w_before) / change


def crossing_condition(instant_fraction: float, level: float) -> float:
    """κ = |∂ ln t / ∂ f0| of the time t at which the response reaches `level`, for an exponential
    viscous remainder f = f0 + (1 − f0)(1 − e^(−t/τ)): t = τ ln((1 − f0)/(1 − level)), so
    κ = 1/((1 − f0) ln((1 − f0)/(1 − level))). An error δ in the instantaneous fraction f0
    moves t by κ δ (relative); inf where the instant already reaches the level (t = 0)."""
    remainder = 1.0 - instant_fraction
    if remainder <= 1.0 - level:
        return float("inf")
    return float(1.0 / (remainder * np.log(remainder / (1.0 - level))))


def poorly_conditioned(instant_fraction: float | None, level: float = 0.90) -> bool | None:
    """Whether the time to `level` (0.90: t90) measures little of the response: κ > POOR_CONDITION,
    i.e. an error of 0.01 in the instantaneous fraction alone would move it by more than 5 %
    (t90: an instantaneous fraction above 0.765). None where there is no instantaneous fraction."""
    if instant_fraction is None:
        return None
    return crossing_condition(instant_fraction, level) > POOR_CONDITION


def first_crossing(t, fraction, level: float) -> float | None:
    """The first time `fraction` reaches `level` (linear interpolation between samples; t[0] when
    the first sample already does); None when it never does."""
    t, fraction = np.asarray(t, dtype=float), np.asarray(fraction, dtype=float)
    reached = np.nonzero(fraction >= level)[0]
    if reached.size == 0:
        return None
    i = reached[0]
    if i == 0:
        return float(t[0])
    f0, f1 = fraction[i - 1], fraction[i]
    return float(t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1]))


def viscous_remainder(fraction) -> np.ndarray | None:
    """r = (f − f0)/(1 − f0): the part of the change that follows the step's instant, 0 at the
    instant and 1 fully relaxed; None where the instant is (to rounding) the whole change."""
    fraction = np.asarray(fraction, dtype=float)
    rest = 1.0 - fraction[0]
    return None if abs(rest) < 1e-9 else (fraction - fraction[0]) / rest


def step_response(t_s, w, t_on_s: float, w_before: float, w_final: float) -> dict:
    """t63_s, t90_s, instant_fraction and viscous_tau_s of a response to a step at t_on_s.

    t_s, w: the response from the step on; the first sample is the value just
    after the step (t = t_on_s). w_before: the value just before the step;
    w_final: the fully relaxed value under the new loads. A fraction f is
    reached when normalized_response first reaches f (linear interpolation between
    samples); never reaching it gives None. viscous_tau_s: the time at which the
    viscous remainder (viscous_remainder) first reaches VISCOUS_LEVEL.
    """
    t = np.asarray(t_s, dtype=float)
    if t.size < 2 or t[0] != t_on_s:
        raise ValueError("the response must start with the sample just after the step, at t = t_on_s")
    fraction = normalized_response(w, w_before, w_final)
    out = {"instant_fraction": float(fraction[0])}
    for name, level in (("t63_s", 0.63), ("t90_s", 0.90)):
        reached = first_crossing(t, fraction, level)
        out[name] = None if reached is None else reached - t_on_s
    remainder = viscous_remainder(fraction)
    tau = None if remainder is None else first_crossing(t, remainder, VISCOUS_LEVEL)
    out["viscous_tau_s"] = None if tau is None else tau - t_on_s
    return out


def step_crossing(t: np.ndarray, fraction: np.ndarray, level: float) -> float:
    """The first time the response reaches `level`, from the quadratic through the samples
    i − 2, i − 1, i (i: the first sample at or past the level; 0, 1, 2 when i = 1). Linear
    interpolation would add an error of O(Δt²) whose constant jumps with where the crossing
    falls between samples, which hides the integrator's order in a time study; the quadratic's
    is O(Δt³)."""
    i = int(np.argmax(fraction >= level))
    n = max(i - 2, 0)
    ts, fs = t[n:n + 3] - t[i - 1], fraction[n:n + 3] - level
    hi = t[i] - t[i - 1]
    roots = np.roots(np.polyfit(ts, fs, 2)).astype(complex)
    inside = [r.real for r in roots if abs(r.imag) <= 1e-12 * hi and -1e-12 * hi <= r.real <= hi * (1 + 1e-12)]
    if not inside:  # rounding at a sample: the linear interpolation's answer
        return float(t[i - 1] + (level - fraction[i - 1]) / (fraction[i] - fraction[i - 1]) * hi)
    return float(t[i - 1] + min(inside))


def step_response_quadratic(t_s, w, t_on_s: float, w_before: float, w_final: float) -> dict:
    """step_response with its crossing times (t63, t90, the viscous remainder's τ) from step_crossing:
    for a response sampled only at the steps of a time integrator (the full field's)."""
    out = step_response(t_s, w, t_on_s, w_before, w_final)
    t_after = np.asarray(t_s, dtype=float)
    fraction = normalized_response(w, w_before, w_final)
    remainder = viscous_remainder(fraction)
    for name, curve, level in (("t63_s", fraction, 0.63), ("t90_s", fraction, 0.90),
                               ("viscous_tau_s", remainder, VISCOUS_LEVEL)):
        if out[name]:  # reached after the step: from the step's own quadratic
            out[name] = step_crossing(t_after, curve, level) - t_on_s
    return out


def response_at(t_after_s, t_s, fraction) -> list[float | None]:
    """A normalized response (t_s after the step, fraction) read at the times t_after_s after the
    step, by linear interpolation; None outside the times it covers."""
    t, f = np.asarray(t_s, dtype=float), np.asarray(fraction, dtype=float)
    return [float(np.interp(x, t, f)) if t[0] <= x <= t[-1] else None for x in np.asarray(t_after_s, dtype=float)]


def response_distance(reference, ours) -> float | None:
    """max |f − f_ref| over the reference's samples of the protocol that both cover: two normalized
    responses read at the same times (response_at); None where they share no sample."""
    gaps = [abs(a - b) for a, b in zip(reference, ours) if a is not None and b is not None]
    return float(max(gaps)) if gaps else None


def line_peak_x(x, w) -> float:
    """x of the vertex of the parabola through the three centerline samples around the largest |w|
    (a sampled peak alone moves by a sample spacing where the dome is flat)."""
    x, w = np.asarray(x, dtype=float), np.abs(np.asarray(w, dtype=float))
    i = int(np.clip(np.argmax(w), 1, len(w) - 2))
    xs = x[i - 1:i + 2]
    a = np.polyfit(xs - xs[1], w[i - 1:i + 2], 2)
    return float(xs[1] - a[1] / (2 * a[0])) if a[0] != 0 else float(xs[1])


def centerline_deviation(x, w, x_ref, w_ref) -> float:
    """max |w − w_ref| over |peak of w_ref| at the reference's centerline points (w interpolated there)."""
    w_ref = np.asarray(w_ref, dtype=float)
    here = np.interp(np.asarray(x_ref, dtype=float), np.asarray(x, dtype=float), np.asarray(w, dtype=float))
    return float(np.max(np.abs(here - w_ref)) / abs(peak_deflection(w_ref)))
