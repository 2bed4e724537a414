"""The reduced shell's sweep beside the full field's at the points both ran, with the reduced error.

    python examples/sweeps/compare.py [--reduced docs/sweep/reduced] [--fullfield docs/sweep/fullfield] [--out docs/sweep]

Reads the two sweeps' table.csv (contractile sweep of spiral_angle_mu_feq.toml and
spiral_angle_mu_feq_fullfield.toml), joins them on the swept keys, and writes
compare.png (peak deflection and twist against the spiral angle, one line per
μ̄_feq of the full field's points, the reduced error under each) and
compare.md (the table of both and the errors). The twist error is in degrees:
at 0° and 90° the twist vanishes and a relative error means nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from contractile.results import write_file_atomic
from contractile.app.sweep_table import read_csv

ANGLE, MU = "fibers.angle_deg", "material.mu_feq_ratio"


def joined(reduced_dir: Path, fullfield_dir: Path) -> tuple[list[dict], list[dict]]:
    """The reduced rows, and the full-field rows each with its reduced twin (keys equal to 1e-9)."""
    reduced = [r for r in read_csv(Path(reduced_dir) / "table.csv") if r["outcome"] == "result"]
    by_key = {(round(r[ANGLE], 9), round(r[MU], 9)): r for r in reduced}
    pairs = []
    for full in read_csv(Path(fullfield_dir) / "table.csv"):
        twin = by_key.get((round(full[ANGLE], 9), round(full[MU], 9)))
        if full["outcome"] != "result" or twin is None:
            raise ValueError(f"full-field case {full['case']} has no result or no reduced twin on the grid")
        pairs.append({ANGLE: full[ANGLE], MU: full[MU], "full_peak_m": full["peak_deflection_m"],
                      "reduced_peak_m": twin["peak_deflection_m"], "full_twist_deg": full["twist_center_deg"],
                      "reduced_twist_deg": twin["twist_center_deg"],
                      "peak_error": twin["peak_deflection_m"] / full["peak_deflection_m"] - 1,
                      "twist_error_deg": twin["twist_center_deg"] - full["twist_center_deg"]})
    return reduced, pairs


def plot(reduced: list[dict], pairs: list[dict], path: Path, mesh: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mus = sorted({p[MU] for p in pairs})
    colors = dict(zip(mus, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.4), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for column, (quantity, factor, label) in enumerate((("peak", 1e3, "peak deflection [mm]"),
                                                        ("twist", 1.0, "twist at the center [deg]"))):
        top, bottom = axes[0][column], axes[1][column]
        for mu in mus:
            line = sorted((r for r in reduced if abs(r[MU] - mu) < 1e-9), key=lambda r: r[ANGLE])
            key = "peak_deflection_m" if quantity == "peak" else "twist_center_deg"
            top.plot([r[ANGLE] for r in line], [r[key] * factor for r in line], "-", color=colors[mu],
                     label=f"reduced shell, μ̄_feq = {mu:g}")
            points = sorted((p for p in pairs if p[MU] == mu), key=lambda p: p[ANGLE])
            top.plot([p[ANGLE] for p in points], [p[f"full_{quantity}_{'m' if quantity == 'peak' else 'deg'}"] * factor
                                                  for p in points], "o", color=colors[mu], mfc="none",
                     label=f"full field ({mesh}), μ̄_feq = {mu:g}")
            error = [100 * p["peak_error"] if quantity == "peak" else p["twist_error_deg"] for p in points]
            bottom.plot([p[ANGLE] for p in points], error, "o-", color=colors[mu], ms=4)
        top.set_ylabel(label)
        top.grid(alpha=0.3)
        bottom.axhline(0, color="k", lw=0.6)
        bottom.set_ylabel("reduced − full [%]" if quantity == "peak" else "reduced − full [deg]")
        bottom.set_xlabel(ANGLE)
        bottom.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"spiral fibers at 12 MV/m: the reduced shell over the grid, the full field ({mesh}) at "
                 f"{len(pairs)} points", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def table(pairs: list[dict], mesh: str) -> str:
    lines = [f"| {ANGLE} | {MU} | full field ({mesh}) peak [mm] | reduced peak [mm] | peak error [%] | "
             "full field twist [deg] | reduced twist [deg] | twist error [deg] |", "|---" * 8 + "|"]
    for p in sorted(pairs, key=lambda p: (p[ANGLE], p[MU])):
        lines.append(f"| {p[ANGLE]:g} | {p[MU]:g} | {p['full_peak_m'] * 1e3:.4f} | {p['reduced_peak_m'] * 1e3:.4f} | "
                     f"{100 * p['peak_error']:+.2f} | {p['full_twist_deg']:.3f} | {p['reduced_twist_deg']:.3f} | "
                     f"{p['twist_error_deg']:+.3f} |")
    worst_peak = max(abs(p["peak_error"]) for p in pairs)
    worst_twist = max(abs(p["twist_error_deg"]) for p in pairs)
    return "\n".join(lines) + f"\n\nLargest peak error {100 * worst_peak:.2f} %, largest twist error {worst_twist:.3f} deg.\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reduced", default="docs/sweep/reduced")
    parser.add_argument("--fullfield", default="docs/sweep/fullfield")
    parser.add_argument("--mesh", default="axi-medium", help="the full field's mesh level, for the labels")
    parser.add_argument("--out", default="docs/sweep")
    args = parser.parse_args()
    reduced, pairs = joined(Path(args.reduced), Path(args.fullfield))
    print(f"wrote {plot(reduced, pairs, Path(args.out) / 'compare.png', args.mesh)}")
    text = table(pairs, args.mesh)
    print(f"wrote {write_file_atomic(Path(args.out) / 'compare.md', lambda tmp: Path(tmp).write_text(text))}")
    print(text)


if __name__ == "__main__":
    main()
