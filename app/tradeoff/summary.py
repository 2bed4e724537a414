"""The ranges over scenes that docs/tradeoff/README.md quotes, from the scene files beside it.

`summary.json` holds, per protocol, model and resolution (as slugs: `steady/shell/N12`,
`time/fmu/CS100ms`), each error's, the wall time's and the peak memory's smallest and largest
value over the scenes that have the entry, and each scene's value; and per protocol the truths'
levels, values, wall times and own uncertainties by scene. `contractile tradeoff` rewrites it after each
scene's files (table.write), from every scene file in the folder, so it never holds a number the
scene files do not (tests/test_tradeoff_summary.py holds the committed one to them).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from contractile.results import to_json, write_json_atomic

NAME = "summary.json"


def model_slug(model: str) -> str:
    """`shell`, `shell-averaged`, `fmu`, `fmu-averaged`, `fullfield`, `cap` ..."""
    averaged = "average" in model
    base = "fmu" if model.startswith("FMU") else model.split(" ")[0]
    return base + ("-averaged" if averaged else "")


def resolution_slug(resolution: str) -> str:
    """`N = 12` -> `N12`, `CS 100 ms` -> `CS100ms`, `axi-fine` stays."""
    return re.sub(r"[^A-Za-z0-9.-]+", "", resolution)


def _span(by_scene: dict) -> dict:
    values = [v for v in by_scene.values() if v is not None]
    out = {"scenes": by_scene}
    if values:
        out |= {"min": min(values), "max": max(values), "max_abs": max(abs(v) for v in values)}
    return out


def scene_files(out_dir: Path) -> list[dict]:
    """Every scene file of a trade folder (the ones with entries), by name."""
    files = (json.loads(p.read_text()) for p in sorted(Path(out_dir).glob("*.json")) if p.name != NAME)
    return [d for d in files if "entries" in d]


def made_by(scenes: list[dict]) -> dict:
    """The commands that wrote the scene files and the machine's load as each started (null where a
    scene file did not record it, with a note)."""
    loads = {d["scene"]: d.get("load_average_1min") for d in scenes}
    out = {"command": sorted({d["command"] for d in scenes}), "load_average_1min": loads}
    if None in loads.values():
        out["load_note"] = ("null: the scene file was written before contractile tradeoff recorded the load "
                            "(not recorded)")
    return out


def summarize(scenes: list[dict]) -> dict:
    """Per protocol/model/resolution: each error and value, the wall time, memory and size over the
    scenes; per protocol the truths' levels, values, wall times and uncertainties; the baseline memory."""
    gathered: dict = {}
    truths: dict = {}
    for data in scenes:
        scene = data["scene"]
        for protocol, truth in data["truths"].items():
            held = truths.setdefault(protocol, {"level": {}, "wall_s": {}, "uncertainty": {}, "values": {}})
            for key in ("level", "wall_s", "uncertainty"):
                held[key][scene] = truth[key]
            for quantity, value in truth["values"].items():
                if not isinstance(value, list):  # the normalized response's samples are the scene file's
                    held["values"].setdefault(quantity, {})[scene] = value
        for entry in data["entries"]:
            if entry["refused"]:
                continue
            cell = gathered.setdefault(entry["protocol"], {}).setdefault(model_slug(entry["model"]), {}) \
                .setdefault(resolution_slug(entry["resolution"]),
                            {"errors": {}, "values": {}, "wall_s": {}, "memory_MB": {}, "size": {}})
            for key in ("errors", "values"):
                for quantity, number in entry[key].items():
                    if not isinstance(number, list):
                        cell[key].setdefault(quantity, {})[scene] = number
            for key in ("wall_s", "memory_MB", "size"):
                cell[key][scene] = entry[key]
    spans = {protocol: {model: {res: {"errors": {q: _span(s) for q, s in cell["errors"].items()},
                                      "values": {q: _span(s) for q, s in cell["values"].items()},
                                      "wall_s": _span(cell["wall_s"]), "memory_MB": _span(cell["memory_MB"]),
                                      "size": cell["size"]}
                                for res, cell in resolutions.items()}
                        for model, resolutions in models.items()}
             for protocol, models in gathered.items()}
    truths = {protocol: {"level": t["level"], "wall_s": _span(t["wall_s"]), "uncertainty": _span(t["uncertainty"]),
                         "values": {q: _span(s) for q, s in t["values"].items()}}
              for protocol, t in truths.items()}
    return {"scenes": [d["scene"] for d in scenes], "generated": max((d["generated"] for d in scenes), default=None),
            **made_by(scenes), "machine": sorted({d["machine"] for d in scenes}),
            "baseline_MB": _span({d["scene"]: d["baseline_MB"] for d in scenes}), "truths": truths, **spans}


def write_summary(out_dir: Path) -> Path:
    """summary.json of the folder's scene files."""
    path = Path(out_dir) / NAME
    write_json_atomic(path, to_json(summarize(scene_files(out_dir))))
    return path

