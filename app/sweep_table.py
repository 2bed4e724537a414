"""A sweep's cases collected: table.csv (one row per case) and the standard plots.

Read from the case folders (app/sweep.py), not from what the tasks
returned, so a table made after a rerun holds the cases of earlier runs too.
Every column carries its unit in its name: the swept keys are scene keys,
which do (`fibers.angle_deg`, `zones.0.fiber_field_MV_per_m`); the quantities
are result.json's. A case without a result says why in `outcome` (limit, error)
and its limit or error columns; its quantity cells are empty, never NaN.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from contractile import results
from contractile.app.sweep import ERROR_FILE, Spec, finished

QUANTITIES = ("peak_deflection_m", "twist_center_deg", "volume_m3", "min_principal_stress_Pa", "t63_s", "t90_s",
              "instant_fraction")
LIMIT_COLUMNS = ("limit_kind", "critical_pressure_Pa", "critical_field_V_per_m")
PLOTTED = {  # quantity -> (axis label, factor from SI)
    "peak_deflection_m": ("peak deflection [mm]", 1e3),
    "twist_center_deg": ("twist at the center [deg]", 1.0),
    "volume_m3": ("volume [mm³]", 1e9),
    "min_principal_stress_Pa": ("min principal stress [kPa]", 1e-3),
    "t63_s": ("t63 [s]", 1.0),
    "t90_s": ("t90 [s]", 1.0),
}


def collect(spec: Spec, out_dir: Path) -> list[dict]:
    """One row per case of the spec, in the spec's order."""
    rows = []
    for case in spec.cases:
        case_dir = Path(out_dir) / "cases" / case.name
        row = {"case": case.name, **case.values}
        outcome = finished(case_dir)
        if outcome == "result":
            result = json.loads((case_dir / results.RESULT_FILE).read_text())
            row.update(outcome="result", **{q: result[q] for q in QUANTITIES}, wall_s=result["wall_s"])
        elif outcome == "limit":
            limit = json.loads((case_dir / results.LIMIT_FILE).read_text())
            unit_column = "critical_pressure_Pa" if limit["critical_load_unit"] == "Pa" else "critical_field_V_per_m"
            row.update(outcome="limit", limit_kind=limit["kind"], **{unit_column: limit["critical_load"]})
        elif (case_dir / ERROR_FILE).exists():
            row.update(outcome="error", error=json.loads((case_dir / ERROR_FILE).read_text())["error"])
        else:
            row.update(outcome="not run")
        rows.append(row)
    return rows


def columns(spec: Spec) -> list[str]:
    return ["case", "outcome", *spec.keys, *QUANTITIES, *LIMIT_COLUMNS, "wall_s", "error"]


def write_csv(spec: Spec, rows: list[dict], path: Path) -> Path:
    def write(tmp):
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, columns(spec), restval="")
            writer.writeheader()
            writer.writerows([{k: ("" if v is None else v) for k, v in row.items()} for row in rows])
    return results.write_file_atomic(path, write)


def read_csv(path: Path) -> list[dict]:
    """The table back, numbers as floats and empty cells as None."""
    def value(text: str):
        if text == "":
            return None
        try:
            return float(text)
        except ValueError:
            return text
    with open(path, newline="") as handle:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def _plotted(rows: list[dict]) -> list[str]:
    return [q for q in PLOTTED if any(r.get(q) is not None for r in rows if r["outcome"] == "result")]


def plot_against_keys(spec: Spec, rows: list[dict], out_dir: Path) -> list[Path]:
    """Each quantity against each swept key, one line per combination of the other keys
    (points only when there are too many for a legend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [r for r in rows if r["outcome"] == "result"]
    quantities, paths = _plotted(rows), []
    for key in spec.keys:
        others = [k for k in spec.keys if k != key]
        groups: dict[tuple, list[dict]] = {}
        for row in done:
            groups.setdefault(tuple(row[k] for k in others), []).append(row)
        lines = len(groups) <= 12
        colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(groups), 1)))  # ordered: the other key's values read as a scale
        fig, axes = plt.subplots(1, len(quantities), figsize=(4.2 * len(quantities), 3.6), squeeze=False)
        for ax, quantity in zip(axes[0], quantities):
            label, factor = PLOTTED[quantity]
            for color, (group, members) in zip(colors, sorted(groups.items())):
                members = sorted(members, key=lambda r: r[key])
                x = [r[key] for r in members]
                y = [r[quantity] * factor for r in members]
                name = ", ".join(f"{k.split('.')[-1]} = {v:g}" for k, v in zip(others, group)) or None
                ax.plot(x, y, "o-" if lines else "o", ms=3, color=color, label=name if lines else None)
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        if lines and others:
            axes[0][-1].legend(fontsize=7, loc="best")
        missing = len(rows) - len(done)
        fig.suptitle(f"{spec.model} {spec.options or ''}: {len(done)} cases"
                     + (f" ({missing} without a result: see table.csv)" if missing else ""), fontsize=9)
        fig.tight_layout()
        path = Path(out_dir) / f"against_{key}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_map(spec: Spec, rows: list[dict], out_dir: Path) -> Path | None:
    """For two swept keys (two values each at least), each quantity as a map over them; a cross
    where a case has no result."""
    if len(spec.keys) != 2:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kx, ky = spec.keys
    done = [r for r in rows if r["outcome"] == "result"]
    missing = [r for r in rows if r["outcome"] != "result"]
    quantities = _plotted(rows)
    xs, ys = sorted({r[kx] for r in rows}), sorted({r[ky] for r in rows})
    if len(xs) < 2 or len(ys) < 2:  # a line, not a map: the plots against each key show it
        return None
    is_grid = len(rows) == len(xs) * len(ys)
    fig, axes = plt.subplots(1, len(quantities), figsize=(4.4 * len(quantities), 3.8), squeeze=False)
    for ax, quantity in zip(axes[0], quantities):
        label, factor = PLOTTED[quantity]
        if is_grid:
            z = np.ma.masked_all((len(ys), len(xs)))
            for r in done:
                z[ys.index(r[ky]), xs.index(r[kx])] = r[quantity] * factor
            mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
        else:
            mesh = ax.scatter([r[kx] for r in done], [r[ky] for r in done], c=[r[quantity] * factor for r in done],
                              s=40, cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        if missing:
            ax.plot([r[kx] for r in missing], [r[ky] for r in missing], "rx", label="no result (limit, error)")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
    fig.tight_layout()
    path = Path(out_dir) / "map.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_all(spec: Spec, out_dir: Path) -> list[Path]:
    """table.csv and the plots of what out_dir holds; returns the paths written."""
    rows = collect(spec, out_dir)
    paths = [write_csv(spec, rows, Path(out_dir) / "table.csv")]
    if any(r["outcome"] == "result" for r in rows):
        paths += plot_against_keys(spec, rows, out_dir)
        paths += [p for p in [plot_map(spec, rows, out_dir)] if p]
    return paths
