"""Every committed data file under docs/ says the command that made it and the machine's load:
benchmarks/record.py's layout (`command`, `machine.load_average_1min`), or a `command` and a top-level
`load_average_1min` (a number, or one per scene or case). Where a file was written before its writer
recorded the load, the load is null and a `load_note` says so: never an invented figure."""

from __future__ import annotations

import json
import subprocess

import pytest

from contractile.app.tradeoff.summary import made_by
from doc_figures import ROOT


def committed_data_files() -> list[str]:
    """Every JSON file under docs/, and the reference dataset's manifest (its entries' record)."""
    listed = subprocess.run(["git", "ls-files", "docs"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return sorted(name for name in listed.split() if name.endswith(".json")) + ["reference/fullfield/manifest.json"]


def problems(data: dict) -> list[str]:
    """What the file lacks: its command, its load, or the note beside a load not recorded."""
    out = []
    command = data.get("command")
    if not command or not all(isinstance(c, str) and c.strip() for c in ([command] if isinstance(command, str) else command)):
        out.append("no command")
    machine = data.get("machine")
    if isinstance(machine, dict) and "load_average_1min" in machine:
        loads = [machine["load_average_1min"]]
    elif "load_average_1min" in data:
        load = data["load_average_1min"]
        loads = list(load.values()) if isinstance(load, dict) else [load]
    else:
        return out + ["no load"]
    if any(not isinstance(v, (int, float)) for v in loads if v is not None):
        out.append(f"a load that is not a number: {loads}")
    if any(v is None for v in loads) and not data.get("load_note"):
        out.append("a load not recorded, without a load_note saying so")
    return out


def test_there_are_data_files_to_check():
    names = committed_data_files()
    assert "docs/tradeoff/summary.json" in names and "docs/data/extremes.json" in names


@pytest.mark.parametrize("name", committed_data_files())
def test_the_data_file_says_its_command_and_the_machines_load(name):
    assert problems(json.loads((ROOT / name).read_text())) == []


def test_the_check_refuses_a_file_without_command_or_load():
    assert problems({"machine": "x86_64"}) == ["no command", "no load"]
    assert problems({"command": "x", "load_average_1min": None}) == ["a load not recorded, without a load_note saying so"]
    assert problems({"command": ["x"], "load_average_1min": {"a": 1.5, "b": None}, "load_note": "b: not recorded"}) == []
    assert problems({"command": "x", "machine": {"load_average_1min": 0.7}}) == []


def test_the_trades_summary_carries_the_scene_files_commands_and_loads():
    scenes = [{"scene": "a", "command": "contractile tradeoff", "load_average_1min": 1.25},
              {"scene": "b", "command": "contractile tradeoff --quick", "load_average_1min": None}]
    made = made_by(scenes)
    assert made["command"] == ["contractile tradeoff", "contractile tradeoff --quick"]
    assert made["load_average_1min"] == {"a": 1.25, "b": None} and "not recorded" in made["load_note"]
    assert problems(made) == []
    assert "load_note" not in made_by(scenes[:1])
