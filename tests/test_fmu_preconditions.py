"""The FMU's preconditions are checked by the function they protect (fmu/build.py: check_build, which
build() calls), and every caller reports the same words: the CLI, the report and the system spec."""

from __future__ import annotations

from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from contractile.app import cli
from contractile.fmu.build import DEFAULT_SHEET_RESOLUTION, FMUBuildError, build, check_build, default_rung
from contractile.system.spec import SystemSpecError, parse_spec

from contractile.scene import load_scene

CIRCUIT = Path(__file__).resolve().parents[1] / "examples" / "system" / "circuit.toml"


@pytest.mark.parametrize("scene, rung, nodes, families, words", [
    ("circle-radial-fiber12", "shell", 3, 1, "nodes must be an integer >= 4 (the cap has one; the sheet's rings"),
    ("circle-radial-fiber12", "plate", None, 1, "--rung must be one of cap, membrane, shell"),
    ("circle-zones-a", "shell", None, 1, "scene 'circle-zones-a' is not axisymmetric: the shell rung is axisymmetric; "
     "its FMU is the sheet rung's"),
    ("circle-fiber12", "shell", None, 1, ", or add --orientation-average"),
    ("circle-zones-a", "sheet", None, 6, "--orientation-average is an option of the 1D rungs"),
    ("rect-a", "sheet", 3, 1, "nodes must be an integer >= 4"),
    ("circle-zones-a", "shell", None, 6, "the orientation-averaged approximation does not serve scene 'circle-zones-a'"),
    ("circle-fiber12", "cap", None, 6, "built on the membrane and shell rungs, not the cap"),
])
def test_the_build_refuses_what_its_rung_cannot_represent_before_any_work(scene, rung, nodes, families, words, tmp_path):
    with pytest.raises(FMUBuildError) as refused:
        build(load_scene(scene), tmp_path / "m.fmu", 2, nodes, rung, families)
    assert words in str(refused.value)
    assert not any(tmp_path.iterdir())


def test_the_defaults_pass_and_give_the_default_elements():
    assert check_build(load_scene("circle-radial-fiber12")) == 12
    assert [check_build(load_scene(name), default_rung(load_scene(name))) for name in ("circle-zones-a", "rect-a")] == [
        DEFAULT_SHEET_RESOLUTION["circle"], DEFAULT_SHEET_RESOLUTION["rectangle"]]
    assert check_build(load_scene("circle-radial-fiber12"), "cap") == 1
    assert check_build(load_scene("circle-fiber12"), "membrane", 8, families=6) == 8


def test_the_cli_the_report_and_the_system_spec_say_the_builds_words(tmp_path, capsys):
    assert cli.main(["fmu", "build", "--scene", "circle-radial-fiber12", "--nodes", "2", "--out", str(tmp_path / "m.fmu")]) == 2
    assert "nodes must be an integer >= 4 (the cap has one; the sheet's rings or cells along the half-length), got 2" in \
        capsys.readouterr().err
    # the report averages uniform fibers (circle-fiber12), which the cap cannot
    assert cli.main(["report", "circle-fiber12", "--rung", "cap", "--out", str(tmp_path / "r")]) == 2
    assert "built on the membrane and shell rungs, not the cap" in capsys.readouterr().err
    spec = tomllib.loads(CIRCUIT.read_text())
    spec["membrane"][0]["nodes"] = 2
    with pytest.raises(SystemSpecError, match=r"membrane\[0\]: nodes must be an integer >= 4 \(the cap has one; .*\), got 2"):
        parse_spec(spec)
    assert not any(tmp_path.iterdir())
