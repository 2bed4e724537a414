"""`contractile reference build` on dask: each solve a task, resumable, the files made from the records.

The solves are stood in for by the committed reference's own numbers (a real
build is hours), on a LocalCluster of threads in this process, so that the
stand-in reaches the tasks: the scene files rebuilt from them must equal the
committed ones, which the serial build wrote before the build ran on dask.
"""

from __future__ import annotations

import json
import threading

import pytest

from contractile.app import reference_build as reference
from contractile.reference import reference_dir
from contractile.results import RunFailed

REFERENCE_DIR = reference_dir()

SCENE = "circle-spiral45-fiber12"  # axisymmetric, with a time protocol: six solves (three levels, the time study's three schedules)


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set({"temporary-directory": str(tmp_path_factory.mktemp("dask"))}):  # not dask-scratch-space in TMPDIR
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, Client(cluster) as client:
        yield client


def _committed(file: str) -> dict:
    return json.loads((REFERENCE_DIR / file).read_text())


class CommittedSolves:
    """reference._run answering with what the committed files hold for each solve."""

    def __init__(self, fail: set[tuple[str, int]] = frozenset()):
        self.steady, self.transient = _committed(f"{SCENE}.json"), _committed(f"{SCENE}-transient.json")
        self.fail, self.calls, self.lock = set(fail), [], threading.Lock()

    def __call__(self, scene, level, time_refinement=0):
        with self.lock:
            self.calls.append((level, scene.protocol.steady, time_refinement))
        if (level, time_refinement) in self.fail:
            raise RunFailed(f"full field: stood-in failure at {level}")
        if scene.protocol.steady:
            study = self.steady["study"]
            i = study["levels"].index(level)
            return "result", {**self.steady["data"], "peak_deflection_m": study["peak_deflection_m"][i]}, study["wall_s"][i]
        data = {k: v for k, v in self.transient["data"].items() if k != "time_study"}
        study = self.transient["data"]["time_study"]
        i = study["steps_halved"].index(time_refinement)
        data.update({k: v["values"][i] for k, v in study.items() if k not in ("level", "steps_halved")})
        return "result", data, 1.0


@pytest.mark.regression
def test_a_failed_solve_writes_nothing_and_the_rerun_solves_only_it_then_the_files_equal_the_committed(
        client, tmp_path, monkeypatch):
    failing = CommittedSolves(fail={("axi-fine", 1)})
    monkeypatch.setattr(reference, "_run", failing)
    with pytest.raises(RunFailed, match=f"1 solve\\(s\\) failed.*{SCENE}__transient__axi-fine__steps-halved-1: RunFailed"):
        reference.build([SCENE], tmp_path, client, log=lambda line: None)
    assert len(failing.calls) == 6
    assert not (tmp_path / "manifest.json").exists() and not (tmp_path / f"{SCENE}.json").exists()
    assert len(list((tmp_path / reference.RECORDS).iterdir())) == 5

    again = CommittedSolves()
    monkeypatch.setattr(reference, "_run", again)
    manifest = json.loads(reference.build([SCENE], tmp_path, client, log=lambda line: None).read_text())
    assert again.calls == [("axi-fine", False, 1)]  # only the missing solve
    assert not (tmp_path / reference.RECORDS).exists()
    for file in (f"{SCENE}.json", f"{SCENE}-transient.json"):
        assert json.loads((tmp_path / file).read_text()) == _committed(file), file
    committed = [e for e in _committed("manifest.json")["entries"] if e["scene"] == SCENE]
    drop = lambda e: {k: v for k, v in e.items() if k not in ("source_commit", "wall_s")}  # noqa: E731
    assert [drop(e) for e in manifest["entries"]] == [drop(e) for e in committed]
    assert manifest["command"] == f"contractile reference build --scenes {SCENE}"


def test_the_solves_of_a_3d_transient_scene_include_the_time_study_at_fine_and_the_mesh_study():
    solves = reference.solves_of("circle-fiber12")
    assert [(s.protocol, s.level, s.time_refinement) for s in solves] == [
        ("steady", "medium", 0), ("steady", "fine", 0), ("steady", "paper", 0),
        ("transient", "fine", -1), ("transient", "fine", 0), ("transient", "fine", 1),
        ("transient", "medium", 0), ("transient", "paper", 0)]
    assert len({s.record for s in solves}) == len(solves)


def test_the_build_starts_the_longest_solves_first():
    """The paper protocol first, then the time study from its halved steps down, the steady solves last."""
    solves = sorted(reference.solves_of("circle-fiber12"), key=reference.longest_first)
    assert [(s.protocol, s.level, s.time_refinement) for s in solves] == [
        ("transient", "paper", 0), ("transient", "fine", 1), ("transient", "fine", 0), ("transient", "fine", -1),
        ("transient", "medium", 0), ("steady", "paper", 0), ("steady", "fine", 0), ("steady", "medium", 0)]


def test_the_3d_transient_mesh_study_is_richardsons_over_the_default_schedule():
    """The mesh study of a 3D transient reference: each measure's three levels at the default schedule
    and Richardson's estimate with the in-plane ratios (2, 3); a measure that is 0 somewhere gets none."""
    runs = {"medium": {"instant_fraction": 0.9, "t63_s": 0.0}, "fine": {"instant_fraction": 0.89, "t63_s": 0.0},
            "paper": {"instant_fraction": 0.889, "t63_s": 0.0}}
    study = reference.transient_mesh_study(("medium", "fine", "paper"), runs)
    assert study["refinement_ratios"] == [2.0, 3.0]
    assert study["instant_fraction"] == {"values": [0.9, 0.89, 0.889],
                                         **reference.richardson([0.9, 0.89, 0.889], (2.0, 3.0))}
    assert study["instant_fraction"]["estimated_error"] > 0
    assert study["t63_s"]["estimated_error"] is None and study["viscous_tau_s"]["estimated_error"] is None


@pytest.mark.slow
@pytest.mark.regression
def test_the_command_solves_a_scene_on_worker_processes_as_the_committed_build_did(tmp_path, capsys):
    """Three real axisymmetric solves on a 2-process local cluster give the committed study
    (to round-off: the committed file is older than the result's stability and warnings keys)."""
    from contractile.app import cli

    scene = "circle-isotropic-passive"
    assert cli.main(["reference", "build", "--scenes", scene, "--out", str(tmp_path), "--workers", "2"]) == 0
    assert "dask: 2 worker(s) at tcp://" in capsys.readouterr().out
    built, committed = json.loads((tmp_path / f"{scene}.json").read_text()), _committed(f"{scene}.json")
    assert built["study"]["peak_deflection_m"] == pytest.approx(committed["study"]["peak_deflection_m"], rel=1e-9)
    assert built["study"]["estimated_error"] == pytest.approx(committed["study"]["estimated_error"], rel=1e-6)
    assert built["data"]["twist_center_deg"] == committed["data"]["twist_center_deg"] == 0.0
    (entry,) = json.loads((tmp_path / "manifest.json").read_text())["entries"]
    assert (entry["scene"], entry["level"], entry["meets_tolerance"]) == (scene, "axi-fine", True)
    assert not (tmp_path / reference.RECORDS).exists()
