"""The sheet rung's pull-in field against the full field's, at each resolution.

    python benchmarks/sheet_pull_in.py [--rings 6 8 10 12 16 20 40]

circle-isotropic-matrix10-voltage (nominal field through the thickness): where the sheet's
field path stops (reduced/sheet_run.py: LimitPointReached), against the committed reference's
pull-in (reference/fullfield/, the axisymmetric solid). Writes docs/data/sheet_pull_in.json.
"""

from __future__ import annotations

import argparse
import json
import os

from record import write_record

from contractile.reduced.sheet_run import DEFAULT_RESOLUTION, run_sheet
from contractile.reference import reference_dir
from contractile.results import LimitPointReached
from contractile.scene import load_scene

SCENE = "circle-isotropic-matrix10-voltage"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rings", type=int, nargs="+", default=[6, 8, 10, 12, 16, 20, DEFAULT_RESOLUTION["circle"]])
    opts = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    reference = json.loads((reference_dir() / f"{SCENE}.json").read_text())["data"]
    rows = {}
    for n in opts.rings:
        try:
            run_sheet(load_scene(SCENE), n)
            rows[str(n)] = {"kind": None, "critical_field_V_per_m": None, "error": None}
        except LimitPointReached as limit:
            rows[str(n)] = {"kind": limit.kind, "critical_field_V_per_m": limit.critical_load,
                            "error": limit.critical_load / reference["critical_load"] - 1}
        print(n, rows[str(n)], flush=True)
    path = write_record("sheet_pull_in", {"scene": SCENE, "reference": {"kind": reference["kind"],
                                                                       "critical_field_V_per_m": reference["critical_load"]},
                                          "rings": rows, "default": str(DEFAULT_RESOLUTION["circle"]),
                                          "load_average_before": load_before})
    print("wrote", path)


if __name__ == "__main__":
    main()
