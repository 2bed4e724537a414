"""A result outside what the validation covers says so (contractile.checked_range)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from contractile import checked_range
from contractile.app import cli
from contractile.scene import catalog_names, load_scene

ROOT = Path(__file__).resolve().parents[1]
SCENE = "circle-spiral45-fiber12"


def test_the_envelope_is_the_catalog_and_every_catalog_scene_has_a_full_field_reference():
    missing = [name for name in catalog_names() if not (ROOT / "reference" / "fullfield" / f"{name}.json").exists()]
    assert not missing, missing
    assert all(not checked_range.warnings(load_scene(name)) for name in catalog_names())
    # the catalog's largest fiber field is 12 MV/m at mu = 10 kPa (docs/theory.md §5)
    assert checked_range.envelope()["fiber electric stress"][1] == pytest.approx(8.85e-12 * 2.7 * 12e6 ** 2 / 10e3)


def test_the_groups_not_the_raw_inputs_decide():
    """Ten times μ with √10 times the field, ten times the pressure: the same dimensionless problem."""
    same = load_scene(SCENE, ["material.mu_kPa=100", f"zones.0.fiber_field_MV_per_m={12 * math.sqrt(10)}",
                              "load.pressure_Pa=1000"])
    assert checked_range.warnings(same) == []
    hotter = load_scene(SCENE, ["zones.0.fiber_field_MV_per_m=12.5"])
    assert list(checked_range.outside(hotter)) == ["fiber electric stress"]


@pytest.mark.parametrize("model, options", [("reduced", ["--rung", "membrane", "--nodes", "20"]),
                                            ("fullfield", ["--mesh", "axi-coarse"])])
def test_an_out_of_range_result_warns_in_result_json_and_on_the_cli_and_is_not_clamped(model, options, tmp_path, capsys):
    peaks = {}
    for field in (12.0, 20.0):
        out = tmp_path / str(field)
        assert cli.main(["run", SCENE, "--model", model, *options, "--set", f"zones.0.fiber_field_MV_per_m={field}",
                         "--out", str(out)]) == 0
        result = json.loads((out / "result.json").read_text())
        peaks[field] = result["peak_deflection_m"]
        printed = capsys.readouterr().out
        warned = [w for w in result["warnings"] if w.startswith("fiber electric stress")]
        if field == 12.0:
            assert not warned and "warning: fiber electric stress" not in printed
        else:
            assert len(warned) == 1 and "lies outside [0, 0.3441]" in warned[0]
            assert f"warning: {warned[0]}" in printed
    assert peaks[20.0] < 0.8 * peaks[12.0]  # the fibers pull harder: computed as asked, not clamped at 12 MV/m
