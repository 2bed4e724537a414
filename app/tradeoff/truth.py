"""What the trade is measured against: the committed full-field reference (reference/fullfield/).

Per scene, the reference gives the truth of each protocol (its finest level), the
uncertainty of that truth (the mesh study's Richardson estimate), and the levels of the
mesh study as they were measured when the reference was built (value and wall time):
those are the entries `--quick` reads instead of solving again.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from contractile import quantities
from contractile.app.accuracy import DIFFERENCES, reference_time

# The quantities each protocol is judged on (docs/theory.md §7); the first one the truth gives above its
# floor heads the frontier (the headline). The time protocol's: the normalized response's largest distance
# from the truth's, the instantaneous fraction (both differences of fractions: accuracy.DIFFERENCES), the
# viscous remainder's time constant, then t90 and t63 (reported; t90 poorly conditioned on most of the 3D
# scenes: quantities.poorly_conditioned).
QUANTITIES = {
    "steady": ("peak_deflection_m", "volume_m3", "twist_center_deg"),
    "time": ("response_distance", "instant_fraction", "viscous_tau_s", "t90_s", "t63_s", "peak_deflection_m"),
    "pull-in": ("critical_field_V_per_m",),
}
# Below these magnitudes a relative error says nothing: a twist of a non-spiral sheet is
# rounding, and t63 = 0 means the step's instantaneous part already passes 63 %.
RELATIVE_FLOOR = {"twist_center_deg": 0.1, "t63_s": 1e-3, "t90_s": 1e-3}


@dataclass
class Truth:
    protocol: str
    values: dict
    uncertainty: float | None  # of the headline: the mesh study's estimate (time: the time-step study's; None: not estimated)
    level: str
    wall_s: float
    source: str
    headline: str = ""

    def __post_init__(self):
        self.headline = self.headline or headline(self.protocol, self.values)


def headline(protocol: str, values: dict) -> str:
    """The first of the protocol's quantities whose truth is above its floor; on a time protocol the
    normalized response's distance (the truth's own curve is its reference: `response`)."""
    if protocol == "time" and values.get("response"):
        return "response_distance"
    return next(q for q in QUANTITIES[protocol] if q != "response_distance"
                if values.get(q) is not None and abs(values[q]) >= RELATIVE_FLOOR.get(q, 0.0) and values[q] != 0)


@dataclass
class Committed:
    """A full-field level as the reference build measured it."""

    protocol: str
    level: str
    values: dict
    wall_s: float
    size: str
    source: str
    extra: dict = field(default_factory=dict)


def relative_error(value, truth, quantity: str):
    """value/truth − 1 (a difference for accuracy.DIFFERENCES), or None where the truth is below the
    quantity's floor or either is missing."""
    if value is None or truth is None or abs(truth) < RELATIVE_FLOOR.get(quantity, 0.0):
        return None
    return value - truth if quantity in DIFFERENCES else value / truth - 1.0


def errors(protocol: str, values: dict, truth: dict) -> dict:
    """An entry's error on each of the protocol's quantities; response_distance from the two normalized
    responses read at the truth's samples (values["response"], truth["response"]: quantities.response_at)."""
    out = {q: relative_error(values.get(q), truth.get(q), q) for q in QUANTITIES[protocol] if q != "response_distance"}
    if protocol == "time":
        ours, ref = values.get("response"), truth.get("response")
        out["response_distance"] = quantities.response_distance(ref, ours) if ours and ref else None
    return out


def t90_poorly_conditioned(truth: dict) -> bool:
    """The truth's t90 times a sliver of the viscous change (quantities.poorly_conditioned): reported, not judged."""
    return bool(quantities.poorly_conditioned(truth.get("instant_fraction")))


def _read(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def _size(data: dict) -> str:
    size = data.get("size") or {}
    return f"{size['count']} {size['unit']}" if size else ""


def steady_values(data: dict) -> dict:
    return {q: data.get(q) for q in QUANTITIES["steady"]}


def time_values(data: dict, times: list | None = None) -> dict:
    """A time protocol's values; `response`: its normalized response at `times` after the step (the
    truth's samples; None: its own, with `response_t_s`, as the truth keeps them)."""
    final = data.get("final_relaxed_peak_deflection_m", data.get("peak_deflection_m"))
    measures = reference_time(data)
    out = {"t90_s": data.get("t90_s"), "t63_s": data.get("t63_s"), "instant_fraction": data.get("instant_fraction"),
           "viscous_tau_s": measures["viscous_tau_s"], "peak_deflection_m": final}
    t_after, fraction = measures["response"]
    if times is None:
        return out | {"response_t_s": list(t_after), "response": [float(f) for f in fraction]}
    return out | {"response": quantities.response_at(times, t_after, fraction)}


def truths(scene: str, reference_dir: Path) -> dict[str, Truth]:
    """The truth of every protocol the reference holds for the scene (steady or pull-in, and time)."""
    out = {}
    steady = _read(reference_dir / f"{scene}.json")
    if steady is None:
        raise FileNotFoundError(f"no committed full-field reference for scene {scene!r} in {reference_dir}")
    source = f"reference/fullfield/{scene}.json"
    estimate = (steady.get("study") or {}).get("estimated_error")
    if steady["kind"] == "limit":
        data = steady["data"]
        out["pull-in"] = Truth("pull-in", {"critical_field_V_per_m": data["critical_load"]}, estimate or 0.0,
                               steady["level"], steady["study"]["wall_s"][-1], source)
    else:
        data = steady["data"]
        out["steady"] = Truth("steady", steady_values(data), estimate or 0.0, steady["level"], data["wall_s"], source)
    transient = _read(reference_dir / f"{scene}-transient.json")
    if transient is not None:
        data = transient["data"]
        values = time_values(data)
        study = (data.get("time_study") or {}).get(headline("time", values)) or {}
        estimate = study.get("estimated_error")
        out["time"] = Truth("time", values, None if estimate is None else abs(estimate), transient["level"],
                            data["wall_s"], f"reference/fullfield/{scene}-transient.json")
    return out


def committed_levels(scene: str, reference_dir: Path) -> list[Committed]:
    """Every full-field level the committed data holds for the scene, as measured when it was built."""
    out = []
    steady = _read(reference_dir / f"{scene}.json")
    study = steady.get("study") or {}
    source = f"reference/fullfield/{scene}.json"
    for k, level in enumerate(study.get("levels", ())):
        if steady["kind"] == "limit":
            values = {"critical_field_V_per_m": study["critical_load"][k]}
            out.append(Committed("pull-in", level, values, study["wall_s"][k], "", f"{source} (mesh study)"))
        elif level == steady["level"]:
            out.append(Committed("steady", level, steady_values(steady["data"]), study["wall_s"][k],
                                 _size(steady["data"]), source))
        else:  # the study keeps only the peak of the coarser levels
            out.append(Committed("steady", level, {"peak_deflection_m": study["peak_deflection_m"][k]},
                                 study["wall_s"][k], "", f"{source} (mesh study: the peak only)"))
    transient = _read(reference_dir / f"{scene}-transient.json")
    if transient is not None:
        data = transient["data"]
        truth_times = reference_time(data)["response"][0]
        out.append(Committed("time", transient["level"], time_values(data, truth_times), data["wall_s"], _size(data),
                             f"reference/fullfield/{scene}-transient.json"))
    bridge = reference_dir.parent / "fullfield-3d" / f"{scene}-paper.json"
    if bridge.is_file():
        data = json.loads(bridge.read_text())
        out.append(Committed("steady", "paper", steady_values(data), data["wall_s"], _size(data),
                             f"reference/fullfield-3d/{bridge.name}"))
    return out
