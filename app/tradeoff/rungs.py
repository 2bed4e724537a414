"""docs/validation.md's rung tables: each rung at N = 80 against the reference, from the trade's scene files.

One row per axisymmetric scene and protocol (steady, transient) that a scene file of the trade holds
an entry of the rung for (`contractile tradeoff` gives every such scene of the reference one:
DEFAULT_SCENES and REDUCED_ONLY_SCENES): the peak's error [%], the twist's difference at R/10 [deg],
the smallest principal stress [Pa], on the time protocol the t90 error [%] and the instantaneous
fraction's difference, and the compiled solve's wall time. `rungs.json` beside summary.json holds
the rows and the ranges docs/ quotes (`summary`); `contractile tradeoff` rewrites it after each
scene (table.write), and tests/validation_tables.py writes `markdown()` into docs/validation.md.
"""

from __future__ import annotations

from pathlib import Path

from contractile.app.tradeoff.summary import made_by
from contractile.app.tradeoff.truth import t90_poorly_conditioned
from contractile.results import to_json, write_json_atomic

NAME = "rungs.json"
RUNGS = ("shell", "membrane", "cap")
NODES = 80
PROTOCOLS = {"steady": "steady", "time": "transient"}  # the trade's protocol -> the reference's word


def resolution(rung: str) -> str:
    return "1 unknown" if rung == "cap" else f"N = {NODES}"


def _row(scene: str, protocol: str, entry: dict, truth: dict) -> dict:
    row = {"scene": scene, "protocol": PROTOCOLS[protocol], "reference_level": truth["level"]}
    if entry["refused"]:
        return row | {"failed": entry["refused"]}
    ours, ref = entry["values"], truth["values"]
    row |= {"wall_s": entry["wall_s"], "peak_error_pct": 100 * entry["errors"]["peak_deflection_m"],
            "peak_m": ours["peak_deflection_m"], "reference_peak_m": ref["peak_deflection_m"]}
    if protocol == "steady":
        row |= {"twist_diff_deg": ours["twist_center_deg"] - ref["twist_center_deg"],
                "min_stress_Pa": ours.get("min_principal_stress_Pa")}  # None in a file older than the column
    else:
        t90, tau = entry["errors"]["t90_s"], entry["errors"].get("viscous_tau_s")
        row |= {"t90_error_pct": None if t90 is None else 100 * t90, "t90_s": ours["t90_s"], "reference_t90_s": ref["t90_s"],
                "t90_poorly_conditioned": t90_poorly_conditioned(ref),
                "instant_fraction": ours["instant_fraction"],
                "instant_diff": ours["instant_fraction"] - ref["instant_fraction"],
                "viscous_tau_error_pct": None if tau is None else 100 * tau,
                "response_distance": entry["errors"].get("response_distance")}
    return row


def rows(scenes: list[dict], rung: str) -> list[dict]:
    """The rung's rows over the scene files (contractile.app.tradeoff.summary.scene_files), by scene."""
    out = []
    for data in scenes:
        for protocol, truth in data["truths"].items():
            entry = next((e for e in data["entries"] if (e["model"], e["resolution"], e["protocol"])
                          == (rung, resolution(rung), protocol)), None)
            # the plain rung against the axisymmetric solid: an axisymmetric scene (on zones and rectangles the
            # plain rungs' entries are refusals, and the reference is 3D)
            if entry is not None and protocol in PROTOCOLS and truth["level"].startswith("axi-"):
                out.append(_row(data["scene"], protocol, entry, truth))
    return out


def _range(values: list[float]) -> dict:
    return {"min": min(values), "max": max(values), "max_abs": max(abs(v) for v in values)} if values else {}


def summary(rows: list[dict]) -> dict:
    """What docs/ quotes of one rung: the steady peak error's range [%] over the passive scenes, the
    activated ones and all; the largest twist difference [deg]; and each row by scene (`steady`,
    `transient`)."""
    done = [r for r in rows if "failed" not in r]
    steady = [r for r in done if r["protocol"] == "steady"]
    passive = [r["peak_error_pct"] for r in steady if r["scene"].endswith("-passive")]
    active = [r["peak_error_pct"] for r in steady if not r["scene"].endswith("-passive")]
    return {"peak_error_pct": {"all": _range(passive + active), "passive": _range(passive), "active": _range(active)},
            "twist_diff_deg": _range([r["twist_diff_deg"] for r in steady]),
            "steady": {r["scene"]: r for r in steady},
            "transient": {r["scene"]: r for r in done if r["protocol"] == "transient"}}


def tables_data(scenes: list[dict]) -> dict:
    """rungs.json: the rows and the summary of each rung."""
    by_rung = {rung: rows(scenes, rung) for rung in RUNGS}
    return {**made_by(scenes), "nodes": NODES, "rows": by_rung, "summary": {rung: summary(r) for rung, r in by_rung.items()}}


def write_rungs(out_dir: Path, scenes: list[dict]) -> Path:
    path = Path(out_dir) / NAME
    write_json_atomic(path, to_json(tables_data(scenes)))
    return path


TITLES = {"shell": f"Shell rung, N = {NODES}", "membrane": f"Membrane rung, N = {NODES}",
          "cap": "Cap rung (one unknown; no twist)"}


def _table(rung: str, rows: list[dict]) -> str:
    levels = sorted({r["reference_level"] for r in rows})
    lines = [f"{TITLES[rung]}, compiled (`contractile.reduced.native`), against `reference/fullfield` "
             f"(axisymmetric solid, {', '.join(levels)}):", "",
             "| scene | protocol | peak error [%] | twist diff [deg] | response distance | viscous τ error [%] "
             "| t90 error [%] | min principal stress [Pa] | wall [ms] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['scene']} | {r['protocol']} | failed: {r['failed']} | | | | | | |")
            continue
        twist = f"{r['twist_diff_deg']:+.2f}" if "twist_diff_deg" in r else ""
        stress = "" if r.get("min_stress_Pa") is None else f"{r['min_stress_Pa']:.3g}"
        t90 = "" if "t90_error_pct" not in r else ("not reached" if r["t90_error_pct"] is None else f"{r['t90_error_pct']:+.1f}")
        distance = "" if r.get("response_distance") is None else f"{r['response_distance']:.4f}"
        tau = "" if r.get("viscous_tau_error_pct") is None else f"{r['viscous_tau_error_pct']:+.1f}"
        lines.append(f"| {r['scene']} | {r['protocol']} | {r['peak_error_pct']:+.2f} | {twist} | {distance} | {tau} | {t90} "
                     f"| {stress} | {1e3 * r['wall_s']:.3g} |")
    return "\n".join(lines) + "\n"


def markdown(data: dict) -> str:
    """The tables of rungs.json's rows, shell, membrane, cap."""
    return "\n".join(_table(rung, data["rows"][rung]) for rung in RUNGS)
