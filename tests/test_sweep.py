"""`contractile sweep`: cases as dask tasks, resumable, a lost worker costing nothing, bad cases recorded,
the compiled path giving `contractile run`'s files.

The sweeps run the reduced shell on a 2-worker LocalCluster of processes,
shared by the tests of this module: on the compiled path at 6 elements (the
library tests/test_reduced_native.py compiles too), and on the Python path
(`compiled = false`) where a test needs cases slow enough to interrupt.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from contractile.app import cli, sweep, sweep_table

SPIRAL = """
scene = "circle-spiral45-fiber12"
model = "reduced"
set = ["zones.0.fiber_field_MV_per_m=12"]
[options]
rung = "shell"
nodes = 6
[grid]
"fibers.angle_deg" = {start = 0, stop = 90, num = 4}
"material.mu_feq_ratio" = [0.5, 2, 5]
"""
PYTHON = SPIRAL.replace('model = "reduced"', 'model = "reduced"\ncompiled = false').replace("nodes = 6", "nodes = 20")
QUANTITIES = ("peak_deflection_m", "volume_m3", "twist_center_deg", "min_principal_stress_Pa", "centerline")


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    import dask
    from dask.distributed import Client, LocalCluster

    with dask.config.set({"temporary-directory": str(tmp_path_factory.mktemp("dask"))}):  # not dask-scratch-space in TMPDIR
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with cluster, Client(cluster) as client:
        yield client


def _spec(tmp_path: Path, text: str = SPIRAL) -> sweep.Spec:
    path = tmp_path / "spec.toml"
    path.write_text(text)
    return sweep.read_spec(path)


def _outcomes(case_dir: Path) -> list[str]:
    return sorted(p.name for p in case_dir.iterdir() if p.name in sweep.OUTCOME_FILES.values() or p.name.startswith("."))


def _serial(spec: sweep.Spec, out: Path) -> dict:
    """The same cases run one after the other in this process, without dask."""
    sweep.run_cases(spec.cases, spec.scene_raw, spec.model, spec.options, str(out), compiled=spec.compiled)
    return {c.name: json.loads((out / c.name / "result.json").read_text()) for c in spec.cases}


def _kill_a_busy_worker(client, out: Path) -> str:
    """Once a case is done, SIGKILL a worker that is running one (its nanny starts a new one)."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        done = list(out.glob("cases/*/result.json"))
        busy = [w for w, keys in client.processing().items() if keys]
        if done and busy:
            pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            return busy[0]
        time.sleep(0.02)
    raise AssertionError("no case finished within 120 s")


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_nothing_and_duplicates_nothing(client, tmp_path):
    spec = _spec(tmp_path, PYTHON)
    out = tmp_path / "sweep"
    records = []
    runner = threading.Thread(target=lambda: records.extend(sweep.run(spec, out, client, log=lambda line: None)))
    runner.start()
    _kill_a_busy_worker(client, out)
    runner.join(timeout=300)
    assert not runner.is_alive()
    scheduler = client.cluster.scheduler
    rerun = [key for key in {t[0] for t in scheduler.transition_log}
             if sum(t[0] == key and t[2] == "processing" for t in scheduler.transition_log) > 1]
    assert rerun, "the killed worker's task was not run again: the kill missed"
    assert sorted(r["name"] for r in records) == sorted(c.name for c in spec.cases)
    assert all(r["outcome"] == "result" for r in records), records
    for case in spec.cases:  # exactly one outcome each, no temporary file left
        assert _outcomes(out / "cases" / case.name) == ["result.json"]
    serial = _serial(spec, tmp_path / "serial")
    for case in spec.cases:
        swept = json.loads((out / "cases" / case.name / "result.json").read_text())
        assert {q: swept[q] for q in QUANTITIES} == {q: serial[case.name][q] for q in QUANTITIES}, case.name


# `contractile` as a terminal starts it, Ctrl-C at its default (KeyboardInterrupt). A command a non-interactive shell
# starts in the background has SIGINT ignored (POSIX), its children inherit that, and Python then keeps it ignored:
# the tests run that way (a CI script's `... &`) would lose the Ctrl-C, so the sweep restores the default.
AT_A_TERMINAL = ("import runpy, signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
                 "runpy.run_module('contractile.app.cli', run_name='__main__')")


@pytest.mark.slow
@pytest.mark.timeout(900)  # its own bounds: 400 s to the third result, 240 s to stop, then the rerun
def test_an_interrupted_sweep_reruns_only_its_missing_cases(client, tmp_path):
    spec_path = tmp_path / "spec.toml"
    # 36 cases: enough that the sweep cannot finish between the third result and the Ctrl-C
    spec_path.write_text(PYTHON.replace("nodes = 20", "nodes = 30").replace("num = 4", "num = 12"))
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-c", AT_A_TERMINAL, "sweep", str(spec_path), "--workers", "1",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=tmp_path)  # not the clone's root: the installed package
    try:
        deadline = time.monotonic() + 400  # a cold kernel cache compiles the rung first (minutes on a busy machine)
        while len(list(out.glob("cases/*/result.json"))) < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        try:  # closing the cluster waits for its worker, which may be inside a compile on a busy machine
            stdout, stderr = proc.communicate(timeout=240)
        except subprocess.TimeoutExpired as timeout:
            pytest.fail(f"the sweep did not stop within 240 s of the Ctrl-C: {timeout.stdout!r} {timeout.stderr!r}")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stdout + stderr
    assert "dask: 1 worker(s) at tcp://" in stdout and "dashboard http://" in stdout
    assert "interrupted with" in stderr and "the same command runs the rest" in stderr
    spec = sweep.read_spec(spec_path)
    before = {c.name: (out / "cases" / c.name / "result.json").stat().st_mtime_ns
              for c in spec.cases if sweep.finished(out / "cases" / c.name)}
    assert 3 <= len(before) < len(spec.cases), f"{len(before)} of {len(spec.cases)} finished before the interrupt"
    records = sweep.run(spec, out, client, log=lambda line: None)
    assert sorted(r["name"] for r in records) == sorted(set(c.name for c in spec.cases) - set(before))
    for name, mtime in before.items():  # the finished ones were not run again
        assert (out / "cases" / name / "result.json").stat().st_mtime_ns == mtime
    rows = sweep_table.collect(spec, out)
    assert [r["outcome"] for r in rows] == ["result"] * len(spec.cases)


@pytest.mark.slow
def test_bad_cases_are_recorded_and_the_others_run(client, tmp_path):
    """A field past pull-in gives limit.json, a negative modulus error.json naming the key; the rest result.json."""
    spec = _spec(tmp_path, """
scene = "circle-isotropic-matrix10-voltage"
model = "reduced"
[options]
rung = "membrane"
nodes = 12
[grid]
"zones.0.matrix_field_MV_per_m" = [5, 12]
"material.mu_kPa" = [10, -1]
""")
    out = tmp_path / "sweep"
    records = sweep.run(spec, out, client, log=lambda line: None)
    outcome = {(r["zones.0.matrix_field_MV_per_m"], r["material.mu_kPa"]): r for r in sweep_table.collect(spec, out)}
    assert {k: r["outcome"] for k, r in outcome.items()} == {(5, 10): "result", (12, 10): "limit",
                                                             (5, -1): "error", (12, -1): "error"}
    assert outcome[(12, 10)]["limit_kind"] == "pull-in" and 5e6 < outcome[(12, 10)]["critical_field_V_per_m"] < 12e6
    assert "material.mu_kPa must be > 0, got -1" in outcome[(5, -1)]["error"]
    assert len(records) == 4
    paths = {c.name: json.loads((out / "cases" / c.name / "case.json").read_text()) for c in spec.cases}
    assert paths[spec.cases[0].name]["path"] == "compiled"
    beyond = paths[spec.cases[2].name]  # past pull-in: the Python path locates the limit point, and says so
    assert beyond["path"] == "python" and "the Python path locates the limit point" in beyond["why"]
    error = json.loads((out / "cases" / spec.cases[1].name / "error.json").read_text())
    assert error["kind"] == "bad input" and error["values"] == {"zones.0.matrix_field_MV_per_m": 5, "material.mu_kPa": -1}
    paths = sweep_table.write_all(spec, out)
    table = sweep_table.read_csv(out / "table.csv")
    assert [r["outcome"] for r in table] == [r["outcome"] for r in outcome.values()]
    assert table[0]["peak_deflection_m"] > 0 and table[1]["peak_deflection_m"] is None
    assert {p.name for p in paths} >= {"table.csv", "map.png", "against_material.mu_kPa.png"}


@pytest.mark.slow
def test_the_command_on_a_running_scheduler_writes_the_table_and_plots(client, tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPIRAL.replace("num = 4", "num = 2").replace("[0.5, 2, 5]", "[1]"))
    out = tmp_path / "out"
    status = cli.main(["sweep", str(spec), "--scheduler", client.scheduler.address, "--out", str(out)])
    printed = capsys.readouterr().out
    assert status == 0, printed
    assert f"dask: 2 worker(s) at {client.scheduler.address}" in printed
    assert "2 cases: 2 results, 0 limit points, 0 errors (2 run now)" in printed
    table = sweep_table.read_csv(out / "table.csv")
    assert [r["fibers.angle_deg"] for r in table] == [0, 90] and all(r["peak_deflection_m"] > 0 for r in table)
    assert {"against_fibers.angle_deg.png", "against_material.mu_feq_ratio.png", "spec.toml"} <= {
        p.name for p in out.iterdir()}
    assert not (out / "map.png").exists()  # one value of the second key: no map of one column
    assert cli.main(["sweep", str(spec), "--scheduler", client.scheduler.address, "--workers", "2"]) == cli.EXIT_BAD_INPUT


@pytest.mark.parametrize("text, message", [
    ('[grid]\n"material.mu_fake" = [1, 2]', "material.mu_fake is not a scene key; material takes mu_kPa,"),
    ('[grid]\n"zones.3.fiber_field_MV_per_m" = [1]', "zones.3.fiber_field_MV_per_m: the scene has no zone 3 (it has 1)"),
    ('[grid]\n"fibers.angle_deg" = {start = 0, stop = 90, num = 0}', "grid.fibers.angle_deg.num must be an integer >= 1, got 0"),
    ('[random]\nseed = 1\nsamples = 4\nranges = {"load.pressure_Pa" = [150, 50]}',
     "random.ranges.load.pressure_Pa must be [low, high] with low <= high, got [150, 50]"),
    ('[options]\nmesh = "fine"\n[grid]\n"load.pressure_Pa" = [50]', "options: mesh is not an option of the reduced model"),
    ('colour = "red"\n[grid]\n"load.pressure_Pa" = [50]', "colour is not a spec key"),
    ('set = ["geometry.radius_mm=-2"]\n[grid]\n"load.pressure_Pa" = [50]',
     "the base scene (scene and set): geometry.radius_mm must be > 0, got -2.0"),
    ("", "nothing to vary: give a [grid] or a [random] table"),
])
def test_a_bad_spec_is_one_clear_line_and_runs_nothing(tmp_path, capsys, text, message):
    spec = tmp_path / "spec.toml"
    spec.write_text('scene = "circle-spiral45-fiber12"\nmodel = "reduced"\n' + text)
    status = cli.main(["sweep", str(spec), "--out", str(tmp_path / "out")])
    assert status == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"contractile: error: {message}"), err
    assert not (tmp_path / "out").exists()


def test_a_seeded_random_design_is_reproducible_and_named_by_its_values(tmp_path):
    text = ('scene = "circle-spiral45-fiber12"\nmodel = "reduced"\n[grid]\n"fibers.angle_deg" = [0, 45]\n'
            '[random]\nseed = 7\nsamples = 3\nranges = {"load.pressure_Pa" = [50, 150]}')
    first, again = _spec(tmp_path, text), _spec(tmp_path, text)
    assert [c.name for c in first.cases] == [c.name for c in again.cases]
    assert len(first.cases) == 6 and len({c.name for c in first.cases}) == 6
    pressures = {c.values["load.pressure_Pa"] for c in first.cases}
    assert len(pressures) == 3 and all(50 <= p <= 150 for p in pressures)
    other = _spec(tmp_path, text.replace("seed = 7", "seed = 8"))
    assert {c.values["load.pressure_Pa"] for c in other.cases} != pressures
    mesh = _spec(tmp_path, text.replace('model = "reduced"', 'model = "fullfield"\noptions = {mesh = "coarse"}'))
    assert not {c.name for c in mesh.cases} & {c.name for c in first.cases}  # another model is another case


@pytest.mark.regression
def test_the_example_comparison_is_made_from_the_committed_sweeps(tmp_path):
    """docs/sweep/compare.md is what examples/sweeps/compare.py makes of the two committed tables."""
    from sources import ROOT, load_script

    compare = load_script("examples/sweeps/compare.py")
    reduced, pairs = compare.joined(ROOT / "docs/sweep/reduced", ROOT / "docs/sweep/fullfield")
    assert len(reduced) == 110 and len(pairs) == 12
    assert compare.table(pairs, "axi-medium") == (ROOT / "docs/sweep/compare.md").read_text()
    assert max(abs(p["peak_error"]) for p in pairs) < 0.003  # docs/sweep/README.md: within 0.28 %
    assert compare.plot(reduced, pairs, tmp_path / "compare.png", "axi-medium").stat().st_size > 10_000


def _numbers(value, key=""):
    """Every number of a result, by its path (the solver's own counters left out: the paths count differently)."""
    if isinstance(value, dict):
        return {k: v for name, item in value.items() if name not in ("solver", "wall_s", "versions")
                for k, v in _numbers(item, f"{key}/{name}").items()}
    if isinstance(value, list) and value and isinstance(value[0], (int, float)):
        return {key: value}
    return {key: value} if isinstance(value, (int, float)) and not isinstance(value, bool) else {}


@pytest.mark.consistency
@pytest.mark.slow
def test_the_compiled_path_writes_the_python_paths_files(tmp_path):
    """Six cases of the spiral sweep (two spiral angles far apart, three modulus ratios) through both
    paths, in this process: the same result.json keys and text fields, every number within 1e-8 of
    the largest of its kind (the compiled path's agreement, docs/sweep.md)."""
    spec = _spec(tmp_path, SPIRAL.replace("{start = 0, stop = 90, num = 4}", "[15, 60]"))
    compiled = sweep.run_cases(spec.cases, spec.scene_raw, spec.model, spec.options, str(tmp_path / "compiled"))
    python = sweep.run_cases(spec.cases, spec.scene_raw, spec.model, spec.options, str(tmp_path / "python"), compiled=False)
    assert [r["path"] for r in compiled] == ["compiled"] * 6 and all("path" not in r for r in python)
    numbers = {}
    for case in spec.cases:
        a, b = (json.loads((tmp_path / path / case.name / "result.json").read_text()) for path in ("compiled", "python"))
        assert set(a) == set(b) and a["warnings"] == b["warnings"] and a["size"] == b["size"]
        assert a["solver"]["path"] == "compiled" and b["solver"]["newton_iterations"] > 0
        numbers[case.name] = _numbers(a), _numbers(b)
        assert set(numbers[case.name][0]) == set(numbers[case.name][1]) and len(numbers[case.name][1]) > 10
    for key in numbers[spec.cases[0].name][1]:  # the largest of its kind over the cases (the twist is 0 at 0°)
        scale = max(np.max(np.abs(python[key])) for _, python in numbers.values())
        for name, (compiled, python) in numbers.items():
            assert np.allclose(compiled[key], python[key], rtol=0, atol=1e-8 * scale), (name, key)


# --- reproducible: the same numbers however the cases fall to the workers -------------------------
REPRODUCIBLE = SPIRAL.replace("num = 4", "num = 8").replace("[0.5, 2, 5]", "[0, 0.5, 1, 2, 3.5, 5]") + "\n"
TIMINGS = ("wall_s", "cpu_s")


def _sweep_command(spec: Path, out: str, workers: int) -> list[str]:
    """`contractile sweep` as a user types it: the installed command."""
    return [str(Path(sys.executable).parent / "contractile"), "sweep", str(spec), "--workers", str(workers), "--out", out]


def _untimed(value):
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _files(out: Path) -> dict:
    """Every file a sweep wrote that holds numbers, as parsed, timings aside: each case's JSON files and the
    table (its rows without the wall time)."""
    files = {str(p.relative_to(out)): _untimed(json.loads(p.read_text())) for p in sorted(out.glob("cases/*/*.json"))}
    files["table.csv"] = [_untimed(row) for row in sweep_table.read_csv(out / "table.csv")]
    return files


def _differences(a: dict, b: dict) -> list[str]:
    """Where two sweeps' files differ, number by number (==: bit for bit once parsed)."""
    if set(a) != set(b):
        return [f"files: {sorted(set(a) ^ set(b))}"]
    out = []

    def walk(x, y, where):
        if isinstance(x, dict) and isinstance(y, dict) and set(x) == set(y):
            for k in x:
                walk(x[k], y[k], f"{where}/{k}")
        elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
            for k, (u, v) in enumerate(zip(x, y)):
                walk(u, v, f"{where}/{k}")
        elif not (x == y and type(x) is type(y)):
            out.append(f"{where}: {x!r} != {y!r}")

    for name in a:
        walk(a[name], b[name], name)
    return out


@pytest.fixture(scope="module")
def reproducible(tmp_path_factory):
    """The spec, and one sweep of it run whole on one worker (every case after another in one process)."""
    folder = tmp_path_factory.mktemp("reproducible")
    spec = folder / "spec.toml"
    spec.write_text(REPRODUCIBLE)
    proc = subprocess.run(_sweep_command(spec, "one", 1), cwd=folder, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    files = _files(folder / "one")
    assert len([f for f in files if f.endswith("result.json")]) == 48
    assert all(f["path"] == "compiled" for name, f in files.items() if name.endswith("case.json"))
    return spec, files


@pytest.mark.slow
def test_two_sweeps_give_the_same_numbers_bit_for_bit_however_the_cases_fall(reproducible, tmp_path):
    """The spec on one worker and on two (the cases falling otherwise, each worker's compiled model
    solving other cases before): every number of every case file and of the table equal, bit for bit."""
    spec, one = reproducible
    proc = subprocess.run(_sweep_command(spec, str(tmp_path / "two"), 2), cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert _differences(one, _files(tmp_path / "two")) == []


@pytest.mark.slow
def test_a_killed_sweep_and_its_rerun_give_the_numbers_of_a_whole_one(reproducible, tmp_path):
    """`contractile sweep` on two workers killed (SIGKILL, the whole process group) once a case is written,
    then the same command: the rerun runs the rest, and every number equals the whole sweep's, bit for bit."""
    spec, one = reproducible
    out = tmp_path / "killed"
    (tmp_path / "tmp").mkdir()  # a killed sweep cannot remove its dask scratch folder: this test's, not TMPDIR's
    proc = subprocess.Popen(_sweep_command(spec, str(out), 2), cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True,
                            env={**os.environ, "TMPDIR": str(tmp_path / "tmp")})
    try:
        deadline = time.monotonic() + 300
        while not list(out.glob("cases/*/case.json")) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = sum(sweep.finished(case) is not None for case in out.glob("cases/*"))
    assert 1 <= done < 48, f"{done} of 48 cases finished before the kill"
    rerun = subprocess.run(_sweep_command(spec, str(out), 2), cwd=tmp_path, capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{48 - done} to run" in rerun.stdout or f"{48 - done} to run" in rerun.stderr
    assert _differences(one, _files(out)) == []
