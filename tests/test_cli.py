"""The command line, run as a user would (subprocesses)."""

import json
import subprocess
import sys
import tempfile



def contractile(*args, cwd=None):
    """The installed command, run outside the source tree (whose `contractile/` would shadow it)."""
    return subprocess.run([sys.executable, "-m", "contractile.app.cli", *args], capture_output=True, text=True,
                          cwd=cwd or tempfile.gettempdir())


def test_selfcheck_passes():
    proc = contractile("selfcheck")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "all checks passed" in proc.stdout
    assert "FAIL" not in proc.stdout


def test_scenes_list_and_show():
    listing = contractile("scenes", "list")
    assert listing.returncode == 0
    assert "circle-spiral45-fiber12" in listing.stdout
    show = contractile("scenes", "show", "circle-zones-a", "--set", "load.pressure_Pa=80")
    assert show.returncode == 0
    assert "pressure_Pa = 80.0" in show.stdout and "[[zones]]" in show.stdout


def test_an_option_of_the_other_model_is_refused(tmp_path):
    proc = contractile("run", "circle-isotropic-passive", "--model", "reduced", "--mesh", "fine", "--out", str(tmp_path))
    assert proc.returncode == 2
    assert "--mesh is not an option of the reduced model" in proc.stderr
    assert not (tmp_path / "result.json").exists()


def test_bad_scene_key_is_one_clear_line():
    proc = contractile("scenes", "show", "circle-passive", "--set", "geometry.radius_mm=-3")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "contractile: error: geometry.radius_mm must be > 0, got -3.0"


def test_limit_point_exits_3_with_its_line_and_limit_json(tmp_path, monkeypatch, capsys):
    from contractile import results
    from contractile.app import cli, run_case

    def meets_pull_in(model, scene, out_dir, options):
        raise results.LimitPointReached("pull-in", 8.5e6, {"peak_deflection_m": 3.1e-3})

    monkeypatch.setattr(run_case, "run_model", meets_pull_in)
    status = cli.main(["run", "circle-matrix10-voltage", "--model", "reduced", "--out", str(tmp_path)])
    assert status == 3
    assert "limit point: pull-in at 8.5 MV/m" in capsys.readouterr().out.splitlines()
    assert json.loads((tmp_path / "limit.json").read_text())["kind"] == "pull-in"
    assert not (tmp_path / "result.json").exists()


def _with_nan_peak(real_run_model):
    def run_model(model, scene, out_dir, options):
        result = real_run_model(model, scene, out_dir, options)
        return {**result, "peak_deflection_m": float("nan")}
    return run_model


def test_a_model_returning_nan_fails_the_run_and_writes_no_result(tmp_path, monkeypatch, capsys):
    """A complete, valid result with one NaN put in: the NaN alone is what refuses it."""
    from contractile.app import cli, run_case

    argv = ["run", "circle-isotropic-passive", "--model", "reduced", "--rung", "cap"]
    assert cli.main(argv + ["--out", str(tmp_path / "clean")]) == 0  # the same run without the NaN is accepted
    monkeypatch.setattr(run_case, "run_model", _with_nan_peak(run_case.run_model))
    capsys.readouterr()
    status = cli.main(argv + ["--out", str(tmp_path / "nan")])
    assert status == cli.EXIT_RUN_FAILED == 4
    assert "peak_deflection_m is nan: a result must be finite" in capsys.readouterr().err
    assert not (tmp_path / "nan" / "result.json").exists()


def test_a_failed_run_has_its_own_exit_status(tmp_path, monkeypatch, capsys):
    from contractile import results
    from contractile.app import cli, run_case

    def stalls(model, scene, out_dir, options):
        raise results.RunFailed("reduced: the pressure stage stopped at 0.4 of its load")

    monkeypatch.setattr(run_case, "run_model", stalls)
    status = cli.main(["run", "circle-passive", "--model", "reduced", "--out", str(tmp_path)])
    assert status == 4 and status not in (cli.EXIT_BAD_INPUT, results.LIMIT_EXIT_STATUS)
    assert capsys.readouterr().err.strip() == "contractile: run failed: reduced: the pressure stage stopped at 0.4 of its load"


def test_a_rerun_into_the_same_folder_leaves_only_its_own_outcome(tmp_path, monkeypatch):
    from contractile import results
    from contractile.app import cli, run_case

    real = run_case.run_model
    argv = ["run", "circle-isotropic-passive", "--model", "reduced", "--rung", "cap", "--out", str(tmp_path)]

    def meets_snap_through(model, scene, out_dir, options):
        raise results.LimitPointReached("snap-through", 180.0, {"peak_deflection_m": 4e-3})

    monkeypatch.setattr(run_case, "run_model", meets_snap_through)
    assert cli.main(argv) == 3 and (tmp_path / "limit.json").exists()
    monkeypatch.setattr(run_case, "run_model", real)
    assert cli.main(argv) == 0
    assert (tmp_path / "result.json").exists() and not (tmp_path / "limit.json").exists()
    monkeypatch.setattr(run_case, "run_model", meets_snap_through)
    assert cli.main(argv) == 3
    assert (tmp_path / "limit.json").exists() and not (tmp_path / "result.json").exists()
    monkeypatch.setattr(run_case, "run_model", _with_nan_peak(real))
    assert cli.main(argv) == 4  # a failed rerun leaves neither file
    assert not (tmp_path / "limit.json").exists() and not (tmp_path / "result.json").exists()
