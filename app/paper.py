"""`contractile paper`: our curves for the seed paper's Figures 2–7, our numbers beside its numbers.

    contractile paper [--mesh fine] [--out docs/paper]

The non-axisymmetric cases (uniform y-fibers, the x < 0 / x > 0 zones, the
rectangles) are solved here in 3D at `--mesh`, and on the sheet rung at its
default resolution (reduced/sheet_run.py, `contractile run --model reduced`),
which Figs. 2, 3 and 7 and the numbers table show beside the 3D solid. Every solved case is saved
to `cases.json` in the output folder as soon as it is done, with the
command, level, wall time and versions, so a rerun solves only what is
missing. The axisymmetric cases (radial, circumferential, spiral) come from
the committed reference dataset (reference/fullfield/, axi-fine).
Writes `README.md` and one PNG per figure. Nothing is fitted to the paper:
the law and parameters are those of docs/theory.md §2-§5.
"""

from __future__ import annotations

import json
import os
import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from contractile.fullfield.mesh import DISC_LEVELS, RECT_LEVELS
from contractile.fullfield.post import mid_surface, state_quantities
from contractile.fullfield.steady import solve_steady
from contractile.params import Material
from contractile.reduced.sheet_run import DEFAULT_RESOLUTION, run_sheet
from contractile.reference import reference_dir
from contractile.results import versions
from contractile.scene import load_scene

FIELDS_FIBER = (0, 2, 4, 6, 8, 10, 12)  # MV/m, Fig. 2A
FIELDS_MATRIX = (0, 2, 4, 6, 8, 10)
PRESSURES = (25, 50, 100, 150, 200)  # Pa, Fig. 2B
FIBER_MODULI = (0, 1, 2, 3, 4, 5)  # μ̄_feq, Fig. 2C/D
ANGLES = (15, 30, 45, 60, 75)  # spiral, Figs. 5/6
MODES = {"passive": "circle-passive", "fiber": "circle-fiber12", "matrix": "circle-matrix10"}


def case(scene: str, *overrides: str) -> str:
    """A case's key: the scene and the overrides that differ from it (so equal cases are one)."""
    return " ".join((scene, *overrides))


def fiber_field(e) -> str:
    return case("circle-fiber12", *([] if e == 12 else [f"zones.0.fiber_field_MV_per_m={e}"]))


def matrix_field(e) -> str:
    return case("circle-matrix10", *([] if e == 10 else [f"zones.0.matrix_field_MV_per_m={e}"]))


def pressure(mode: str, p) -> str:
    return case(MODES[mode], *([] if p == 100 else [f"load.pressure_Pa={p}"]))


def fiber_modulus(mode: str, m) -> str:
    return case(MODES[mode], *([] if m == 1 else [f"material.mu_feq_ratio={m}"]))


def rectangle(r: str, active: bool) -> str:
    return case(f"rect-{r}", *([] if active else ["zones.0.fiber_field_MV_per_m=0"]))


def cases() -> dict:
    """key: (scene, overrides) of every 3D case the figures need, each once."""
    keys = [fiber_field(e) for e in FIELDS_FIBER] + [matrix_field(e) for e in FIELDS_MATRIX]
    keys += [pressure(m, p) for m in MODES for p in PRESSURES] + [fiber_modulus(m, v) for m in MODES for v in FIBER_MODULI]
    keys += [case("circle-passive")] + [case(f"circle-zones-{z}") for z in "abc"]
    keys += [rectangle(r, a) for r in "abc" for a in (False, True)]
    return {k: (k.split()[0], k.split()[1:]) for k in dict.fromkeys(keys)}


def _solve(scene_name: str, overrides: list[str], level: str) -> dict:
    scene = load_scene(scene_name, overrides)
    start = time.perf_counter()
    state = solve_steady(scene, level)
    model = state.model
    q = np.zeros((model.n_el, model.n_qp))
    found = state_quantities(model, state.u, q)
    keep = {"peak_deflection_m": found["peak_deflection_m"], "twist_center_deg": found["twist_center_deg"],
            "centerline": {k: np.asarray(found["centerline"][k]).tolist() for k in ("x_m", "w_m", "slope")},
            "wall_s": time.perf_counter() - start, "dofs": model.n_free}
    if scene.geometry.shape == "rectangle":
        X, u = mid_surface(model, state.u)
        keep["mid_surface"] = {"x_m": X[:, 0].tolist(), "y_m": X[:, 1].tolist(), "w_m": u[:, 2].tolist()}
    return keep


def _solve_sheet(scene_name: str, overrides: list[str]) -> dict:
    """The case on the sheet rung at its default resolution: what Figs. 2, 3 and 7 and the table use."""
    scene = load_scene(scene_name, overrides)
    result = run_sheet(scene)
    return {"peak_deflection_m": result["peak_deflection_m"], "twist_center_deg": result["twist_center_deg"],
            "centerline": {k: np.asarray(result["centerline"][k]).tolist() for k in ("x_m", "w_m", "slope")},
            "wall_s": result["wall_s"], "states": result["size"]["count"], "resolution": result["solver"]["nodes"]}


def _save(data: dict, store: Path) -> None:
    partial = store.with_name(store.name + ".partial")
    partial.write_text(json.dumps(data))
    os.replace(partial, store)


def solve_cases(level: str, store: Path, progress=print) -> dict:
    """Every case of cases(), in 3D at `level` and on the sheet rung (`sheet`), from `store` where
    present; each new one saved at once (atomically)."""
    data = json.loads(store.read_text()) if store.exists() else {}
    if data and data.get("level") != level:
        raise ValueError(f"{store} holds cases at mesh {data.get('level')!r}, not {level!r}: use another --out")
    data.update({"level": level, "command": f"contractile paper --mesh {level}", "versions": versions()})
    results = data.setdefault("cases", {})
    wanted = cases()
    todo = [k for k in wanted if k not in results]
    for n, key in enumerate(todo, 1):
        scene, overrides = wanted[key]
        load = os.getloadavg()[0]  # the machine's load as the case starts
        results[key] = _solve(scene, overrides, level)
        data.setdefault("load_average_1min", {})[key] = load
        _save(data, store)
        progress(f"[{n}/{len(todo)}] {key}: peak {results[key]['peak_deflection_m'] * 1e3:.4f} mm "
                 f"({results[key]['wall_s']:.0f} s)")
    sheet = data.setdefault("sheet", {"resolution": DEFAULT_RESOLUTION, "cases": {}, "load_average_1min": {}})
    todo = [k for k in wanted if k not in sheet["cases"]]
    for n, key in enumerate(todo, 1):
        scene, overrides = wanted[key]
        sheet["load_average_1min"][key] = os.getloadavg()[0]
        sheet["cases"][key] = _solve_sheet(scene, overrides)
        _save(data, store)
        progress(f"[sheet {n}/{len(todo)}] {key}: peak {sheet['cases'][key]['peak_deflection_m'] * 1e3:.4f} mm "
                 f"({sheet['cases'][key]['wall_s']:.1f} s)")
    return data


@lru_cache(maxsize=None)
def reference(name: str) -> dict:
    """One scene's committed axisymmetric reference (read once; the figures and the table reuse it)."""
    return json.loads((reference_dir() / f"{name}.json").read_text())["data"]


def _peak_position(x: np.ndarray, w: np.ndarray) -> float:
    """x of the largest w, refined by the parabola through the largest node and its neighbours
    (the 3D centerline's nodes are 0.6–1 mm apart at `medium`)."""
    k = int(np.clip(np.argmax(w), 1, len(w) - 2))
    coefficients = np.polyfit(x[k - 1:k + 2], w[k - 1:k + 2], 2)
    return float(-coefficients[1] / (2 * coefficients[0])) if coefficients[0] < 0 else float(x[np.argmax(w)])


def _at(line: dict, key: str, x: float = 0.0) -> float:
    return float(np.interp(x, line["x_m"], line[key]))


def _offsets(c: dict, m) -> str:
    peak = {k: v["peak_deflection_m"] for k, v in c.items()}
    return ", ".join(f"{mode} {100 * (peak[fiber_modulus(mode, m)] / peak[fiber_modulus('passive', m)] - 1):+.1f} %"
                     for mode in ("matrix", "fiber"))


def _zone_numbers(c: dict, zone: str) -> tuple[str, str, str]:
    """The deflection change at x = 0 against the passive sheet, |slope| at the centre, and the peak's
    position along the centerline, of zone pattern `zone` in the cases `c`."""
    passive, line = c[case("circle-passive")]["centerline"], c[case(f"circle-zones-{zone}")]["centerline"]
    x = np.asarray(line["x_m"])
    where = (_peak_position(x, np.asarray(line["w_m"])) - x[0]) / (x[-1] - x[0])
    return (f"{(_at(line, 'w_m') - _at(passive, 'w_m')) * 1e3:+.3f} mm", f"{abs(_at(line, 'slope')):.3f}",
            f"{100 * where:.1f} %")


def paper_numbers(results: dict) -> list[tuple[str, str, str, str]]:
    """(what, the paper's number, ours in 3D, ours on the sheet rung) for every number the paper's text
    states; the sheet's "—" where the case is axisymmetric (the committed axi-fine reference)."""
    c, sheet = results["cases"], results["sheet"]["cases"]
    rows = []
    for m, paper in ((0, "20 %"), (5, "10 %")):
        rows.append((f"deflection offset against passive at μ̄_feq = {m} (Fig. 2C/D)", paper, _offsets(c, m),
                     _offsets(sheet, m)))
    for zone, label, paper_dw, paper_slope in (("c", "zone 1 matrix only", "+0.47 mm", "0.1"),
                                               ("b", "zone 2 fiber only", "−0.29 mm", "0.13"),
                                               ("a", "matrix + fiber", "+0.16 mm", "0.27")):
        solid, on_sheet = _zone_numbers(c, zone), _zone_numbers(sheet, zone)
        rows.append((f"Fig. 3, {label} (circle-zones-{zone}): deflection change at x = 0", paper_dw, solid[0], on_sheet[0]))
        rows.append((f"Fig. 3, {label}: slope magnitude at the centre", paper_slope, solid[1], on_sheet[1]))
        rows.append((f"Fig. 3, {label}: peak position along the centerline", "40–45 %", solid[2], on_sheet[2]))
    for state, label, paper_range in (("fiber12", "active", "14°–24°"), ("passive", "passive", "5°–13°")):
        at_tenth = [reference(f"circle-spiral{a}-{state}")["twist_center_deg"] for a in ANGLES]
        at_centre = [reference(f"circle-spiral{a}-{state}")["twist_profile"]["twist_deg"][0] for a in ANGLES]
        rows.append((f"Fig. 6, twist at the centre, {label}, 15°–75°", paper_range,
                     f"{min(at_tenth):.1f}°–{max(at_tenth):.1f}° at ρ = R/10; {min(at_centre):.1f}°–{max(at_centre):.1f}° at ρ = 0",
                     "—"))
    lower = [a for a in ANGLES if reference(f"circle-spiral{a}-fiber12")["peak_deflection_m"]
             < reference(f"circle-spiral{a}-passive")["peak_deflection_m"]]
    rows.append(("Fig. 6d, angles where activation lowers the peak", "15°–60° (75° raises it)",
                 ", ".join(f"{a}°" for a in lower) or "none", "—"))
    return rows


def figures(results: dict, out: Path) -> list[str]:
    """fig2.png … fig7.png into `out`; returns their names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, sheet = results["cases"], results["sheet"]["cases"]
    mm = 1e3
    written = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        written.append(name)

    fig, ax = plt.subplots(2, 2, figsize=(9, 7))
    for cases_, style, tag in ((c, "-", ""), (sheet, "--", ", sheet")):
        ax[0, 0].plot(FIELDS_FIBER, [mm * cases_[fiber_field(e)]["peak_deflection_m"] for e in FIELDS_FIBER], "o" + style,
                      color="C0", label="fiber" + tag, mfc="none" if tag else None)
        ax[0, 0].plot(FIELDS_MATRIX, [mm * cases_[matrix_field(e)]["peak_deflection_m"] for e in FIELDS_MATRIX],
                      "s" + style, color="C1", label="matrix" + tag, mfc="none" if tag else None)
    ax[0, 0].set(xlabel="field [MV/m]", ylabel="peak deflection [mm]", title="A: against the field (100 Pa)")
    for k, mode in enumerate(MODES):
        for cases_, style, tag in ((c, "o-", ""), (sheet, "o--", ", sheet")):
            kw = dict(color=f"C{k}", label=mode + tag, mfc="none" if tag else None)
            ax[0, 1].plot(PRESSURES, [mm * cases_[pressure(mode, p)]["peak_deflection_m"] for p in PRESSURES], style, **kw)
            ax[1, 0].plot(FIBER_MODULI, [mm * cases_[fiber_modulus(mode, m)]["peak_deflection_m"] for m in FIBER_MODULI],
                          style, **kw)
            ax[1, 1].plot(FIBER_MODULI, [cases_[fiber_modulus(mode, m)]["peak_deflection_m"]
                                         / cases_[fiber_modulus("passive", m)]["peak_deflection_m"] for m in FIBER_MODULI],
                          style, **kw)
    ax[0, 1].set(xlabel="pressure [Pa]", ylabel="peak deflection [mm]", title="B: against the pressure")
    ax[1, 0].set(xlabel="μ_feq / μ", ylabel="peak deflection [mm]", title="C: against the fiber modulus")
    ax[1, 1].set(xlabel="μ_feq / μ", ylabel="peak / passive peak", title="D: normalised by the passive peak")
    for a in ax.flat:
        a.legend(fontsize=6)
    save(fig, "fig2.png")

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
    passive = c[case("circle-passive")]["centerline"]
    x0 = mm * np.asarray(passive["x_m"])
    ax[0].plot(x0, mm * np.asarray(passive["w_m"]), "k-", label="passive")
    for k, (zone, label) in enumerate((("a", "zone 1 matrix + zone 2 fiber"), ("b", "zone 2 fiber"), ("c", "zone 1 matrix"))):
        for cases_, style, tag in ((c, "-", ""), (sheet, "--", " (sheet)")):
            line, base = cases_[case(f"circle-zones-{zone}")]["centerline"], cases_[case("circle-passive")]["centerline"]
            x = mm * np.asarray(line["x_m"])
            kw = dict(color=f"C{k}", label=label + tag)
            ax[0].plot(x, mm * np.asarray(line["w_m"]), style, **kw)
            ax[1].plot(x, mm * (np.asarray(line["w_m"]) - np.interp(line["x_m"], base["x_m"], base["w_m"])), style, **kw)
            ax[2].plot(x, line["slope"], style, **kw)
    ax[2].plot(x0, passive["slope"], "k-", label="passive")
    ax[0].set(xlabel="x [mm]", ylabel="w [mm]", title="d: centerline deflection")
    ax[1].set(xlabel="x [mm]", ylabel="w − w_passive [mm]", title="e: offset from passive")
    ax[2].set(xlabel="x [mm]", ylabel="dw/dx", title="f: slope")
    ax[0].legend(fontsize=6)
    save(fig, "fig3.png")

    fig, ax = plt.subplots(2, 2, figsize=(9, 6.5))
    for col, arch in enumerate(("radial", "circumferential")):
        for state, style in (("passive", "k-"), ("fiber12", "r-")):
            line = reference(f"circle-{arch}-{state}")["centerline"]
            x = mm * np.asarray(line["x_m"])
            ax[0, col].plot(x, mm * np.asarray(line["w_m"]), style, label=state)
            ax[1, col].plot(x, np.asarray(line["curvature_per_m"]) / mm, style, label=state)
        ax[0, col].set(title=f"{arch}: centerline", xlabel="x [mm]", ylabel="w [mm]")
        ax[1, col].set(title=f"{arch}: curvature", xlabel="x [mm]", ylabel="curvature [1/mm]")
        ax[0, col].legend()
    save(fig, "fig4.png")

    fig, ax = plt.subplots(2, 2, figsize=(9, 6.5))
    for col, state in enumerate(("passive", "fiber12")):
        for a in ANGLES:
            prof = reference(f"circle-spiral{a}-{state}")["twist_profile"]
            ax[0, col].plot(mm * np.asarray(prof["rho_m"]), prof["twist_deg"], label=f"{a}°")
        ax[0, col].set(title=f"{state}: twist along the centerline", xlabel="ρ [mm]", ylabel="twist [deg]")
        ax[0, col].legend(fontsize=7)
    for state, style in (("passive", "ko-"), ("fiber12", "rs-")):
        ax[1, 0].plot(ANGLES, [reference(f"circle-spiral{a}-{state}")["twist_center_deg"] for a in ANGLES], style, label=state)
        ax[1, 1].plot(ANGLES, [mm * reference(f"circle-spiral{a}-{state}")["peak_deflection_m"] for a in ANGLES], style,
                      label=state)
    ax[1, 0].set(title="c: twist at ρ = R/10", xlabel="fiber angle from radial [deg]", ylabel="twist [deg]")
    ax[1, 1].set(title="d: peak deflection", xlabel="fiber angle from radial [deg]", ylabel="peak [mm]")
    ax[1, 0].legend()
    save(fig, "fig6.png")

    fig, ax = plt.subplots(3, 3, figsize=(13, 9))
    for row, r in enumerate("abc"):
        top = max(max(c[rectangle(r, a)]["mid_surface"]["w_m"]) for a in (False, True))
        levels = mm * np.linspace(0.0, top, 13)  # one scale per pattern: passive and active compare
        for col, state in enumerate(("passive", "active")):
            mid = c[rectangle(r, state == "active")]["mid_surface"]
            shown = ax[row, col].tricontourf(mm * np.asarray(mid["x_m"]), mm * np.asarray(mid["y_m"]),
                                              mm * np.asarray(mid["w_m"]), levels=levels)
            ax[row, col].set(title=f"rect-{r}, {state}", xlabel="x [mm]", ylabel="y [mm]", aspect="equal")
            fig.colorbar(shown, ax=ax[row, col], label="w [mm]")
        for active, color in ((False, "k"), (True, "r")):
            for cases_, style, tag in ((c, "-", "3D"), (sheet, "--", "sheet")):
                line = cases_[rectangle(r, active)]["centerline"]
                ax[row, 2].plot(mm * np.asarray(line["x_m"]), mm * np.asarray(line["w_m"]), style, color=color,
                                label=f"{'active' if active else 'passive'}, {tag}")
        ax[row, 2].set(title=f"rect-{r}: along y = 0", xlabel="x [mm]", ylabel="w [mm]")
        ax[row, 2].legend(fontsize=6)
    save(fig, "fig7.png")
    return written


def _against_the_3d_reference(c: dict) -> str:
    """The report's peaks relative to the Richardson values of the committed 3D reference
    (reference/fullfield/: medium, fine, paper) for the catalog scenes among the cases."""
    found = []
    for key in c:
        path = reference_dir() / f"{key}.json"
        if " " in key or not path.exists():
            continue
        study = json.loads(path.read_text())["study"]
        if study and study["levels"][-1] == "paper" and study["extrapolated"]:
            found.append(f"{key} {100 * (c[key]['peak_deflection_m'] / study['extrapolated'] - 1):+.2f} %")
    return ", ".join(found) or "no 3D reference found"


def _sheet_against_3d(results: dict) -> str:
    """The sheet's peaks relative to this report's 3D ones, smallest and largest over the cases."""
    c, sheet = results["cases"], results["sheet"]["cases"]
    errors = [sheet[k]["peak_deflection_m"] / c[k]["peak_deflection_m"] - 1 for k in c if k in sheet]
    return f"{100 * min(errors):+.2f} … {100 * max(errors):+.2f} % over the {len(errors)} cases"


def write_report(results: dict, out: Path) -> Path:
    """README.md: the figures, the numbers table and what each difference means."""
    c = results["cases"]
    level = results["level"]
    dofs = sorted({v["dofs"] for k, v in c.items() if k.startswith("circle-")})
    wall = sum(v["wall_s"] for v in c.values())
    sheet = results["sheet"]
    rows = "\n".join(f"| {what} | {paper} | {ours} | {on_sheet} |" for what, paper, ours, on_sheet in paper_numbers(results))
    rect = "\n".join(f"| rect-{r} | {1e3 * c[rectangle(r, False)]['peak_deflection_m']:.3f} | "
                     f"{1e3 * sheet['cases'][rectangle(r, False)]['peak_deflection_m']:.3f} | "
                     f"{1e3 * c[rectangle(r, True)]['peak_deflection_m']:.3f} | "
                     f"{1e3 * sheet['cases'][rectangle(r, True)]['peak_deflection_m']:.3f} |" for r in "abc")
    sheet_wall = sum(v["wall_s"] for v in sheet["cases"].values())
    sheet_text = (f"{sheet['resolution']['circle']} rings on the disc, {sheet['resolution']['rectangle']} cells along "
                  f"the rectangle's half-length, {sheet_wall:.0f} s in all, the Python path")
    material = Material()
    matrix_stress = material.eps0_F_per_m * material.eps_mr * 10e6**2  # Maxwell stress at 10 MV/m [Pa]
    fiber_stress = material.eps0_F_per_m * material.eps_fr * 12e6**2  # active fiber stress at 12 MV/m [Pa]
    text = TEMPLATE.format(level=level, dofs=", ".join(map(str, dofs)), wall=wall, command=results["command"], sheet=sheet_text,
                           sheet_trust=_sheet_against_3d(results),
                           rows=rows, rect=rect, trust=_against_the_3d_reference(c),
                           matrix_stress=matrix_stress / 1e3, matrix_ratio=matrix_stress / material.mu_Pa,
                           fiber_stress=fiber_stress / 1e3, fiber_ratio=fiber_stress / material.mu_Pa)
    path = out / "README.md"
    path.write_text(text)
    return path


def main(level: str = "fine", out: Path = Path("docs/paper")) -> Path:
    if level not in DISC_LEVELS or level not in RECT_LEVELS:
        raise ValueError(f"--mesh must be a 3D level ({', '.join(DISC_LEVELS)}), got {level!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = solve_cases(level, out / "cases.json")
    figures(results, out)
    return write_report(results, out)


TEMPLATE = """# The seed paper's Figures 2–7 with our law

Generated by `{command}` (app/paper.py). The 3D cases were solved at
mesh `{level}` ({dofs} free dofs for the disc), {wall:.0f} s in all (the cases' own wall times in
cases.json, summed; the file does not record the machine, which was shared); the
axisymmetric ones (Figs. 4–6) come from the committed reference dataset
(axi-fine, discretisation error ≤ 0.3 %). The same non-axisymmetric cases on
the sheet rung (reduced/sheet_run.py at its default resolution: {sheet}) are
drawn dashed in Figs. 2 and 3 (Fig. 7: the centerlines) and listed beside the 3D numbers below;
its peaks differ from the 3D `{level}` ones by {sheet_trust}, where the `{level}` peaks
are themselves below the 3D reference's (next paragraph). Every number below is computed;
nothing is fitted to the paper.

**How far to trust the 3D curves.** Against the Richardson values of the
committed 3D reference (reference/fullfield/: medium, fine and paper; paper
within 0.3 % on every scene), this report's `{level}` peaks are off by:
{trust}. Differences between cases on the same mesh (offsets, ratios) are
more accurate than the absolute peaks.

**Why our numbers differ from the paper's.** The paper's law is in a
supplement we do not have; ours (docs/theory.md §2): neo-Hookean matrix with a
quadratic fiber energy, the Maxwell stress of the true field for matrix
activation, and a fiber stress ε0 ε_fr E² along the fibers. The paper states
ε_fr, ε_mr and the moduli but not the form of its coupling terms, so equal
parameters need not give equal deflections. We compare shapes and trends
(which mode raises or lowers the sheet, where the peak goes, how twist grows
with activation) and report the magnitudes as they come out.

## Numbers the paper states, and ours

| what | paper | ours (3D, `{level}`) | ours (sheet rung) |
|---|---|---|---|
{rows}

Reading the table:
- **Offsets (Fig. 2C/D).** The paper does not say which activation its 20 %
  and 10 % offsets belong to; both are listed. Ours are larger. Under
  our law the Maxwell stress at 10 MV/m is ε0 ε_mr E² =
  {matrix_stress:.2f} kPa ({matrix_ratio:.2f} μ), and the fiber stress at
  12 MV/m is {fiber_stress:.2f} kPa ({fiber_ratio:.2f} μ). Stresses that large
  against the matrix move an inflated sheet by tens of per cent. A 20 %
  offset needs a weaker coupling than ours, which we do not tune
  toward. The trend (stiffer fibers, smaller offset) holds, and it does not
  depend on the coupling's form.
- **Zones (Fig. 3).** The signs (matrix raises, fiber lowers, both in
  between) and the shift of the peak toward the matrix-activated zone are
  the law's; the magnitudes depend on the coupling constants, as above.
- **Twist (Fig. 6).** The paper reads the twist at the centre; docs/theory.md §7
  takes it at ρ = R/10, because a membrane's twist grows like ln ρ toward the
  centre and a solid's is smoothed there within about a thickness. Both are
  listed; the solid's value at ρ = 0 depends on that smoothing, so it is the
  less comparable of the two.

## Figure 2: peak deflection against field, pressure and fiber modulus

![Figure 2](fig2.png)

## Figure 3: two zones, x < 0 and x > 0

![Figure 3](fig3.png)

## Figure 4: radial and circumferential fibers

![Figure 4](fig4.png)

Circumferential fibers flatten the centre into a cone when activated (the
curvature at the centre drops), radial fibers keep a cap; the curvature
spikes at x = ±10 mm are the pinned rim, as in the paper.

## Figures 5 and 6: spiral fibers twist

![Figure 6](fig6.png)

## Figure 7: the rectangle's three patterns (fiber field 10 MV/m, 50 Pa)

![Figure 7](fig7.png)

| pattern | passive peak [mm] | passive, sheet rung | active peak [mm] | active, sheet rung |
|---|---|---|---|---|
{rect}

The patterns are our reading of the paper's Fig. 7 (the catalog scenes
`rect-a`, `rect-b`, `rect-c` say which regions are active).
"""
