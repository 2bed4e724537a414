"""The default FMU is the accurate one: `contractile fmu build` with no options writes the shell
at the coarsest N that meets 1 % on the steady peak and 2 % on t90 against the full field on
the default scene (validation: the full-field reference is another method), and says so."""

from __future__ import annotations

import pytest

from contractile.app import cli
from contractile.app.accuracy import compiled_errors
from contractile.fmu.build import DEFAULT_NODES
from contractile.reduced.ladder import DEFAULT_RUNG
from contractile.scene import DEFAULT_SCENE
from contractile.tolerances import tolerance

pytestmark = pytest.mark.slow  # builds FMUs and runs them against the full field


def _errors(nodes: int) -> tuple[float, float]:
    errors = compiled_errors(DEFAULT_SCENE, DEFAULT_RUNG, nodes)
    return errors["peak_deflection_m"], errors["t90_s"]


@pytest.mark.validation
def test_the_default_shell_is_the_coarsest_within_one_percent_on_the_peak_and_two_on_t90():
    """The default FMU (shell, 12 elements) within 1 % of the full field on the peak and 2 % on t90, and 8 elements not.

    Source: the full-field solid (another method: 3D or axisymmetric finite elements of the solid, not a membrane or shell), committed in reference/fullfield/ with its mesh study
    """
    nodes = DEFAULT_NODES[DEFAULT_RUNG]
    peak, t90 = _errors(nodes)
    limits = tolerance("fmu-default", "peak_deflection_m"), tolerance("fmu-default", "t90_s")
    assert abs(peak) < limits[0] and abs(t90) < limits[1], (peak, t90)  # +0.17 %, -1.65 % (docs/fmu.md)
    coarser = _errors(nodes - 2)
    assert abs(coarser[1]) > limits[1], coarser  # N = 10: t90 -2.9 %


def test_the_build_line_gives_the_errors_measured_now(tmp_path, capsys):
    """The line's figures are this build's code against the reference (contractile.app.accuracy), not text."""
    assert cli.main(["fmu", "build", "--out", str(tmp_path / "default.fmu")]) == 0
    line = capsys.readouterr().out
    errors = compiled_errors(DEFAULT_SCENE, DEFAULT_RUNG, DEFAULT_NODES["shell"])
    assert f"shell rung, {DEFAULT_NODES['shell']} elements" in line and "the accurate default" in line
    assert (f"peak {100 * errors['peak_deflection_m']:+.2f} % (tolerance 1 %), response within "
            f"{errors['response_distance']:.4f} of the reference's (tolerance 0.005), instantaneous fraction "
            f"{errors['instant_fraction']:+.4f} (tolerance 0.005), viscous τ {100 * errors['viscous_tau_s']:+.2f} % "
            f"(tolerance 2 %), t90 {100 * errors['t90_s']:+.2f} % (tolerance 2 %); meets") in line
    assert cli.main(["fmu", "build", "--nodes", "8", "--out", str(tmp_path / "coarse.fmu")]) == 0
    line = capsys.readouterr().out
    assert "the accurate default" not in line and "tolerance 3 %" in line  # the shell rung's own tolerance on t90


def test_the_build_line_of_an_averaged_fmu_reports_t90_where_it_cannot_judge_it(tmp_path, capsys):
    """circle-matrix10 is 87 % instantaneous: the line judges the viscous τ and the response, and gives t90 unjudged."""
    assert cli.main(["fmu", "build", "--scene", "circle-matrix10", "--orientation-average",
                     "--out", str(tmp_path / "m.fmu")]) == 0
    line = capsys.readouterr().out
    assert "viscous τ" in line and "(tolerance 3 %)" in line and "response within" in line
    assert "t90" in line and "(poorly conditioned: reported, not judged)" in line
