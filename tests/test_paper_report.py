"""The paper report's arithmetic and its pipeline (app/paper.py), on made-up cases.

The real report solves 50 cases in 3D (docs/paper/cases.json holds each one's
wall time): a command, not a test. Here every case is a parabola with a known
peak, slope and peak position, so that the numbers the report prints can be
checked; and the committed report is what the committed cases give.
"""

import json

import numpy as np
import pytest

from doc_figures import ROOT

from contractile.app import paper

R = 0.01


def _parabola(peak: float, shift: float = 0.0) -> dict:
    x = np.linspace(-R, R, 41)
    w = peak * (1 - ((x - shift) / (R + abs(shift))) ** 2)
    return {"x_m": x.tolist(), "w_m": w.tolist(), "slope": np.gradient(w, x).tolist()}


def _cases(peaks: dict, scale: float = 1.0) -> dict:
    cases = {}
    for key in paper.cases():
        peak, shift = peaks.get(key, (2e-3, 0.0))
        peak *= scale
        line = _parabola(peak, shift)
        cases[key] = {"peak_deflection_m": max(line["w_m"]), "twist_center_deg": 0.0, "centerline": line,
                      "wall_s": 1.0, "dofs": 4812}
        if key.startswith("rect-"):
            x, y = np.meshgrid(np.linspace(-0.02, 0.02, 9), np.linspace(-0.015, 0.015, 7))
            cases[key]["mid_surface"] = {"x_m": x.ravel().tolist(), "y_m": y.ravel().tolist(),
                                         "w_m": (peak * (1 - (x.ravel() / 0.02) ** 2)).tolist()}
    return cases


def _results(peaks: dict, sheet_scale: float = 1.01) -> dict:
    """The 3D cases, and the sheet's: the same parabolas, sheet_scale higher."""
    return {"level": "medium", "command": "contractile paper --mesh medium", "cases": _cases(peaks),
            "sheet": {"resolution": {"circle": 40, "rectangle": 24}, "cases": _cases(peaks, sheet_scale)}}


def test_the_numbers_are_the_cases_arithmetic():
    results = _results({
        paper.fiber_modulus("passive", 0): (2.0e-3, 0.0), paper.fiber_modulus("matrix", 0): (2.4e-3, 0.0),
        paper.case("circle-zones-c"): (2.47e-3, -0.002),
    })
    rows = {what: ours for what, _, ours, _ in paper.paper_numbers(results)}
    sheet = {what: theirs for what, _, _, theirs in paper.paper_numbers(results)}
    assert "matrix +20.0 %" in rows["deflection offset against passive at μ̄_feq = 0 (Fig. 2C/D)"]
    c_line = _parabola(2.47e-3, -0.002)
    dw = np.interp(0.0, c_line["x_m"], c_line["w_m"]) - 2e-3
    assert rows["Fig. 3, zone 1 matrix only (circle-zones-c): deflection change at x = 0"] == f"{dw * 1e3:+.3f} mm"
    assert rows["Fig. 3, zone 1 matrix only: peak position along the centerline"] == "40.0 %"  # x = −2 mm of ±10 mm
    slope = abs(np.interp(0.0, c_line["x_m"], c_line["slope"]))
    assert float(rows["Fig. 3, zone 1 matrix only: slope magnitude at the centre"]) == pytest.approx(slope, abs=5e-4)
    # the sheet's column: its own cases' arithmetic (every parabola 1 % higher, the offsets unchanged)
    assert sheet["Fig. 3, zone 1 matrix only (circle-zones-c): deflection change at x = 0"] == \
        f"{1.01 * dw * 1e3:+.3f} mm"
    assert "matrix +20.0 %" in sheet["deflection offset against passive at μ̄_feq = 0 (Fig. 2C/D)"]
    assert sheet["Fig. 3, zone 1 matrix only: peak position along the centerline"] == "40.0 %"
    assert sheet["Fig. 6d, angles where activation lowers the peak"] == "—"  # axisymmetric: no sheet case


def test_the_report_and_every_figure_are_written(tmp_path):
    results = _results({})
    assert paper.figures(results, tmp_path) == ["fig2.png", "fig3.png", "fig4.png", "fig6.png", "fig7.png"]
    text = paper.write_report(results, tmp_path).read_text()
    for name in ("fig2.png", "fig7.png", "14°–24°", "| rect-c |", "ours (sheet rung)", "+1.00 … +1.00 % over the 50 cases"):
        assert name in text
    assert all((tmp_path / f).stat().st_size > 10_000 for f in ("fig2.png", "fig7.png"))


def test_a_2d_or_unknown_mesh_is_refused(tmp_path):
    with pytest.raises(ValueError, match="--mesh must be a 3D level"):
        paper.main("axi-fine", tmp_path)


def test_the_committed_report_is_what_the_committed_cases_give(tmp_path):
    """Every figure of docs/paper/README.md comes from docs/paper/cases.json (and the committed
    reference): the report written from them again is the committed one, word for word."""
    results = json.loads((ROOT / "docs" / "paper" / "cases.json").read_text())
    assert paper.write_report(results, tmp_path).read_text() == (ROOT / "docs" / "paper" / "README.md").read_text()
