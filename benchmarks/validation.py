"""Reduced rungs against the committed full-field reference, scene by scene.

    python benchmarks/validation.py [--nodes 80] [--markdown docs/validation.md]

For every axisymmetric scene in reference/fullfield: the steady peak
deflection error [%], the twist difference at ρ = R/10 [deg], and for the
transient scenes the t90 error [%], per rung (shell, membrane, cap) with its
wall time. It writes the rows, with the ranges docs/ quotes (`summary`), to
docs/data/validation.json (benchmarks/record.py); `--markdown` writes the tables
of docs/validation.md.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from contractile.scene import load_scene
from contractile.reference import reference_dir
from contractile.reduced.run import run_scene

REFERENCE_DIR = reference_dir()


def reference_entries() -> list[dict]:
    return json.loads((REFERENCE_DIR / "manifest.json").read_text())["entries"]


def compare(nodes: int, rung: str = "membrane") -> list[dict]:
    rows = []
    for entry in reference_entries():
        scene = load_scene(entry["scene"], [] if entry["protocol"] == "steady" else ["protocol.steady=false"])
        if not scene.is_axisymmetric or entry["kind"] != "result":
            continue
        ref = json.loads((REFERENCE_DIR / entry["file"]).read_text())["data"]
        start = time.perf_counter()
        try:
            ours = run_scene(scene, None, rung=rung, nodes=nodes)
        except Exception as err:  # a rung that fails on a scene is a row of the table, not a crash
            rows.append({"scene": entry["scene"], "protocol": entry["protocol"], "failed": str(err)})
            continue
        row = {"scene": entry["scene"], "protocol": entry["protocol"], "wall_s": time.perf_counter() - start,
               "peak_error_pct": 100 * (ours["peak_deflection_m"] / ref["peak_deflection_m"] - 1),
               "twist_diff_deg": ours["twist_center_deg"] - ref["twist_center_deg"],
               "min_stress_Pa": ours["min_principal_stress_Pa"],
               "peak_m": ours["peak_deflection_m"], "reference_peak_m": ref["peak_deflection_m"]}
        if entry["protocol"] == "transient" and ref.get("t90_s"):
            row["t90_error_pct"] = None if ours["t90_s"] is None else 100 * (ours["t90_s"] / ref["t90_s"] - 1)
            row["instant_diff"] = ours["instant_fraction"] - ref["instant_fraction"]
            row |= {"t90_s": ours["t90_s"], "reference_t90_s": ref["t90_s"], "instant_fraction": ours["instant_fraction"]}
        rows.append(row)
    return rows


def markdown(rows: list[dict], title: str) -> str:
    lines = ["| scene | protocol | peak error [%] | twist diff [deg] | t90 error [%] | min principal stress [Pa] | wall [s] |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if "failed" in r:
            lines.append(f"| {r['scene']} | {r['protocol']} | failed: {r['failed']} | | | | |")
            continue
        t90 = "" if "t90_error_pct" not in r else ("not reached" if r["t90_error_pct"] is None else f"{r['t90_error_pct']:+.1f}")
        lines.append(f"| {r['scene']} | {r['protocol']} | {r['peak_error_pct']:+.2f} | {r['twist_diff_deg']:+.2f} | {t90} | "
                     f"{r['min_stress_Pa']:.3g} | {r['wall_s']:.2f} |")
    return f"{title}, against `reference/fullfield` (axisymmetric solid, axi-fine):\n\n" + "\n".join(lines) + "\n"


def _range(values: list[float]) -> dict:
    return {"min": min(values), "max": max(values), "max_abs": max(abs(v) for v in values)} if values else {}


def summary(rows: list[dict]) -> dict:
    """What docs/ quotes of one rung: the steady peak error's range [%] over the passive scenes, the
    activated ones and all; the largest twist difference [deg]; and each row by scene (`steady`,
    `transient`)."""
    steady = [r for r in rows if "failed" not in r and r["protocol"] == "steady"]
    passive = [r["peak_error_pct"] for r in steady if r["scene"].endswith("-passive")]
    active = [r["peak_error_pct"] for r in steady if not r["scene"].endswith("-passive")]
    return {"peak_error_pct": {"all": _range(passive + active), "passive": _range(passive), "active": _range(active)},
            "twist_diff_deg": _range([r["twist_diff_deg"] for r in steady]),
            "steady": {r["scene"]: r for r in steady},
            "transient": {r["scene"]: r for r in rows if "failed" not in r and r["protocol"] == "transient"}}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=80)
    parser.add_argument("--markdown", help="write the table to this markdown file")
    opts = parser.parse_args(argv)
    rows = {rung: compare(opts.nodes, rung) for rung in ("shell", "membrane", "cap")}
    table = (markdown(rows["shell"], f"Shell rung, N = {opts.nodes}") + "\n"
             + markdown(rows["membrane"], f"Membrane rung, N = {opts.nodes}") + "\n"
             + markdown(rows["cap"], "Cap rung (one unknown; no twist)"))
    print(table)
    from record import write_record

    print("wrote", write_record("validation", {"nodes": opts.nodes, "rows": rows,
                                               "summary": {rung: summary(r) for rung, r in rows.items()}}))
    if opts.markdown:
        write_table(Path(opts.markdown), table)


BEGIN, END = "<!-- generated table: begin -->", "<!-- generated table: end -->"


def write_table(path: Path, table: str) -> None:
    """Replace the generated table between the markers; the discussion around it stays."""
    text = path.read_text() if path.exists() else (
        "# Reduced model against the full-field reference\n\n"
        "Generated by `python benchmarks/validation.py --markdown docs/validation.md`.\n\n" + BEGIN + "\n" + END + "\n")
    head, rest = text.split(BEGIN, 1)
    path.write_text(head + BEGIN + "\n" + table + END + rest.split(END, 1)[1])


if __name__ == "__main__":
    main()
