"""The command line, run as a user would (subprocesses)."""

import json
import subprocess
import sys
import tempfile



def contractile(*args, cwd=None):
    """The installed command, run outside the source tree (whose `contractile/` would shadow it)."""
    return subprocess.run([sys.executable, "-m", "contractile.cli", *args], capture_output=True, text=True,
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
    from contractile import cli, results

    def meets_pull_in(model, scene, out_dir, options):
        raise results.LimitPointReached("pull-in", 8.5e6, {"peak_deflection_m": 3.1e-3})

    monkeypatch.setattr(cli, "run_model", meets_pull_in)
    status = cli.main(["run", "circle-matrix10-voltage", "--model", "reduced", "--out", str(tmp_path)])
    assert status == 3
    assert "limit point: pull-in at 8.5 MV/m" in capsys.readouterr().out.splitlines()
    assert json.loads((tmp_path / "limit.json").read_text())["kind"] == "pull-in"
    assert not (tmp_path / "result.json").exists()


def test_a_model_returning_nan_gets_an_error_and_no_result(tmp_path, monkeypatch, capsys):
    from contractile import cli

    monkeypatch.setattr(cli, "run_model", lambda *a: {"scene": "circle-passive", "peak_deflection_m": float("nan")})
    status = cli.main(["run", "circle-passive", "--model", "reduced", "--out", str(tmp_path)])
    assert status == 2
    assert "result key" in capsys.readouterr().err
    assert not (tmp_path / "result.json").exists()
