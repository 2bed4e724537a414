"""The default FMU is the accurate one: `contractile fmu build` with no options writes the shell
at the coarsest N that meets 1 % on the steady peak and 2 % on t90 against the full field on
the default scene (validation: the full-field reference is another method), and says so."""

from __future__ import annotations

import json

import pytest

from contractile.app import cli
from contractile.fmu.build import DEFAULT_NODES
from contractile.reference import reference_dir
from contractile.reduced.ladder import DEFAULT_RUNG
from contractile.reduced.native import NativeModel
from contractile.scene import DEFAULT_SCENE, load_scene

REFERENCE_DIR = reference_dir()


def _errors(nodes: int) -> tuple[float, float]:
    steady = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}.json").read_text())["data"]["peak_deflection_m"]
    t90 = json.loads((REFERENCE_DIR / f"{DEFAULT_SCENE}-transient.json").read_text())["data"]["t90_s"]
    model = NativeModel(load_scene(DEFAULT_SCENE, ["protocol.steady=false"]), nodes=nodes, rung=DEFAULT_RUNG)
    peak = model.steady()["peak_deflection_m"]
    return peak / steady - 1, model.step_response()["metrics"]["t90_s"] / t90 - 1


@pytest.mark.validation
def test_the_default_shell_is_the_coarsest_within_one_percent_on_the_peak_and_two_on_t90():
    """The default FMU (shell, 12 elements) within 1 % of the full field on the peak and 2 % on t90, and 8 elements not.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    nodes = DEFAULT_NODES[DEFAULT_RUNG]
    peak, t90 = _errors(nodes)
    assert abs(peak) < 0.01 and abs(t90) < 0.02, (peak, t90)  # +0.17 %, -1.65 % (docs/fmu.md)
    coarser = _errors(nodes - 2)
    assert abs(coarser[1]) > 0.02, coarser  # N = 10: t90 -2.9 %


def test_the_build_line_says_which_configuration_is_the_accurate_one(tmp_path, capsys):
    assert cli.main(["fmu", "build", "--out", str(tmp_path / "default.fmu")]) == 0
    line = capsys.readouterr().out
    assert f"shell rung, {DEFAULT_NODES['shell']} elements" in line and "the accurate default: within 1 %" in line
    assert cli.main(["fmu", "build", "--nodes", "8", "--out", str(tmp_path / "coarse.fmu")]) == 0
    assert "not measured for this configuration" in capsys.readouterr().out
