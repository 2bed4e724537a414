"""`contractile tradeoff`: error against cost per model and resolution (app/tradeoff/)."""

from __future__ import annotations

import json

import pytest

from contractile.app import cli, tradeoff
from contractile.app.tradeoff import kept_entries, merged_plan
from contractile.app.tradeoff.table import Entry, judge
from contractile.app.tradeoff.truth import Truth

def frontier_of(entries: list[dict], truth: dict) -> list[bool]:
    """The Pareto frontier recomputed from a JSON file's entries: no cheaper entry has a smaller error on
    the truth's headline quantity, an error below the truth's uncertainty counting as that uncertainty."""
    key = truth["headline"]
    out = []
    for e in entries:
        error = e["errors"].get(key)
        if e["refused"] or error is None or not e["wall_s"]:
            out.append(False)
            continue
        floor = truth["uncertainty"] or 0.0  # None: not estimated
        mine = max(abs(error), floor)
        cheaper = [max(abs(o["errors"][key]), floor) for o in entries
                   if o is not e and not o["refused"] and o["errors"].get(key) is not None and o["wall_s"]
                   and (o["wall_s"], entries.index(o)) < (e["wall_s"], entries.index(e))]
        out.append(all(mine < c for c in cheaper))
    return out


def test_the_frontier_holds_the_entries_no_cheaper_entry_beats():
    truth = {"steady": Truth("steady", {"peak_deflection_m": 1.0}, 0.02, "x", 1.0, "")}
    entries = [Entry("a", "1", "steady", {"peak_deflection_m": 1.1}, 1.0), Entry("b", "1", "steady", {"peak_deflection_m": 0.8}, 2.0),
               Entry("c", "1", "steady", {"peak_deflection_m": 1.05}, 3.0), Entry("d", "1", "steady", refused="no"),
               Entry("e", "1", "steady", {"peak_deflection_m": 1.01}, 4.0), Entry("f", "1", "steady", {"peak_deflection_m": 1.0}, 5.0)]
    judge(entries, truth)
    assert [e.frontier for e in entries] == [True, False, True, False, True, False]  # f is no closer than e: both within 2 %
    assert entries[1].errors["peak_deflection_m"] == pytest.approx(-0.2)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("trade")
    assert cli.main(["tradeoff", "--scenes", "circle-spiral45-fiber12", "--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "circle-spiral45-fiber12.json").read_text())


@pytest.mark.slow
def test_quick_gives_a_row_for_each_model_and_names_what_it_read(quick):
    out, data = quick
    assert {p.name for p in out.iterdir()} == {f"circle-spiral45-fiber12{s}" for s in (".json", ".md", ".png")} | \
        {"summary.json", "rungs.json"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenes"] == ["circle-spiral45-fiber12"]
    assert summary["steady"]["shell"]["N12"]["errors"]["peak_deflection_m"]["scenes"]["circle-spiral45-fiber12"] == \
        next(e["errors"]["peak_deflection_m"] for e in data["entries"]
             if (e["model"], e["resolution"], e["protocol"]) == ("shell", "N = 12", "steady"))
    assert data["command"] == f"contractile tradeoff --scenes circle-spiral45-fiber12 --quick --out {out}" and data["quick"]
    for protocol in ("steady", "time"):
        models = {e["model"] for e in data["entries"] if e["protocol"] == protocol and not e["refused"]}
        assert {"fullfield", "cap", "membrane", "shell"} <= models, protocol
    fmu = {e["resolution"] for e in data["entries"] if e["model"].startswith("FMU") and not e["refused"]}
    assert fmu == {"CS 1 ms", "CS 10 ms", "CS 100 ms", "ME"}
    committed = [e for e in data["entries"] if e["source"].startswith("committed")]
    assert committed and all(e["resolution"] == "axi-fine" and e["memory_MB"] is None for e in committed)
    measured = [e for e in data["entries"] if e["source"] == "measured now" and not e["refused"]]
    assert all(e["wall_s"] > 0 and e["memory_MB"] > 0 for e in measured)
    table = (out / "circle-spiral45-fiber12.md").read_text()
    assert "skipped by --quick" in table and data["command"] in table


@pytest.mark.slow
def test_the_errors_are_recomputed_from_the_values_and_the_truth(quick):
    _, data = quick
    for e in (e for e in data["entries"] if not e["refused"]):
        truth = data["truths"][e["protocol"]]["values"]
        for quantity, error in e["errors"].items():
            value, reference = e["values"].get(quantity), truth.get(quantity)
            if error is None:
                continue
            if quantity == "response_distance":  # the two normalized responses at the truth's samples
                gaps = [abs(a - b) for a, b in zip(e["values"]["response"], truth["response"]) if a is not None]
                assert error == pytest.approx(max(gaps), rel=1e-12, abs=1e-15), e["model"]
            elif quantity == "instant_fraction":  # a difference of fractions
                assert error == pytest.approx(value - reference, rel=1e-12, abs=1e-15), e["model"]
            else:
                assert error == pytest.approx(value / reference - 1, rel=1e-12, abs=1e-15), (e["model"], quantity)
    times = [e for e in data["entries"] if e["protocol"] == "time" and not e["refused"]]
    assert all(e["errors"]["response_distance"] is not None for e in times)  # every model's step response is compared
    assert data["truths"]["time"]["headline"] == "response_distance"
    shells = [e for e in data["entries"] if e["model"] == "shell" and e["protocol"] == "steady"]
    assert abs(shells[-1]["errors"]["peak_deflection_m"]) < abs(shells[0]["errors"]["peak_deflection_m"]) < 0.03


@pytest.mark.slow
def test_the_frontier_is_what_the_data_says(quick):
    _, data = quick
    for protocol, truth in data["truths"].items():
        entries = [e for e in data["entries"] if e["protocol"] == protocol]
        assert [e["frontier"] for e in entries] == frontier_of(entries, truth), protocol
        assert any(e["frontier"] for e in entries)


def test_reduced_only_keeps_the_other_entries_in_their_place_and_names_their_run():
    earlier = {"generated": "2026-01-02", "command": "contractile tradeoff", "entries": [
        {**vars(Entry("fullfield", "axi-fine", "steady", {"peak_deflection_m": 1.0}, 9.0)), "errors": {}},
        {**vars(Entry("shell", "N = 12", "steady", {"peak_deflection_m": 1.1}, 0.1)), "errors": {}},
        {**vars(Entry("shell", "N = 40", "steady", {"peak_deflection_m": 1.1}, 0.2)), "errors": {}},
        {**vars(Entry("FMU (shell, N = 12)", "ME", "time", {"t90_s": 1.0}, 0.2, source="committed: x")), "errors": {}}]}
    kept = kept_entries(earlier)
    assert [e.source for e in kept] == ["measured 2026-01-02 by `contractile tradeoff`"] * 3 + ["committed: x"]
    fresh = {"steady": [(Entry("shell", "N = 6", "steady"), "job")], "time": [(Entry("cap", "1 unknown", "time"), "job")]}
    planned = merged_plan(kept, fresh)
    assert [(e.model, e.resolution, job) for e, job in planned] == [
        ("fullfield", "axi-fine", None), ("shell", "N = 6", "job"), ("FMU (shell, N = 12)", "ME", None),
        ("cap", "1 unknown", "job")]


def test_an_unknown_scene_is_refused_before_any_work(capsys):
    assert cli.main(["tradeoff", "--scenes", "circle-nope"]) == 2
    assert "unknown scene 'circle-nope'" in capsys.readouterr().err
    assert tradeoff.DEFAULT_SCENES


def test_the_sheet_rung_is_traded_on_the_scenes_the_1d_rungs_cannot_model_exactly():
    """Three resolutions of the sheet on a non-axisymmetric scene (its default among them), none on an
    axisymmetric one; the 1D rungs refused by name on zones and rectangles, averaged on uniform fibers."""
    from contractile.reduced.sheet_run import DEFAULT_RESOLUTION
    from contractile.scene import load_scene

    for name, shape, unit in (("circle-zones-a", "circle", "rings"), ("rect-a", "rectangle", "cells")):
        planned = list(tradeoff.sheet_entries(load_scene(name), "steady", False))
        assert [e.resolution for e, _ in planned] == [f"{n} {unit}" for n in tradeoff.SHEET_RESOLUTIONS[shape]]
        assert DEFAULT_RESOLUTION[shape] in tradeoff.SHEET_RESOLUTIONS[shape]
        assert all(e.model == "sheet" and job == (tradeoff.jobs.sheet, name, int(e.resolution.split()[0]), "steady")
                   for e, job in planned)
        refused = list(tradeoff.reduced_entries(load_scene(name), "steady", False))
        assert refused and all(job is None and "the sheet rung models it" in e.refused for e, job in refused)
    assert not list(tradeoff.sheet_entries(load_scene("circle-spiral45-fiber12"), "steady", False))
    uniform = list(tradeoff.reduced_entries(load_scene("circle-fiber12"), "steady", False))
    assert {e.model for e, job in uniform if job} == {"membrane (orientation average)", "shell (orientation average)"}
    assert len(list(tradeoff.sheet_entries(load_scene("circle-fiber12"), "time", False))) == 3


def test_sheet_only_replaces_only_the_sheet_entries_and_places_new_ones_after_their_protocol():
    earlier = {"generated": "2026-01-02", "command": "contractile tradeoff", "entries": [
        {**vars(Entry("fullfield", "paper", "steady", {"peak_deflection_m": 1.0}, 9.0)), "errors": {}},
        {**vars(Entry("shell (orientation average)", "N = 12", "steady", {"peak_deflection_m": 1.1}, 0.1)), "errors": {}},
        {**vars(Entry("sheet", "20 rings", "steady", {"peak_deflection_m": 1.1}, 0.2)), "errors": {}},
        {**vars(Entry("fullfield", "paper", "time", {"t90_s": 1.0}, 9.0)), "errors": {}}]}
    fresh = {"steady": [(Entry("sheet", "20 rings", "steady"), "job")], "time": [(Entry("sheet", "20 rings", "time"), "job")]}
    planned = merged_plan(kept_entries(earlier), fresh, tradeoff.is_sheet)
    assert [(e.model, e.protocol, job) for e, job in planned] == [
        ("fullfield", "steady", None), ("shell (orientation average)", "steady", None), ("sheet", "steady", "job"),
        ("fullfield", "time", None), ("sheet", "time", "job")]
