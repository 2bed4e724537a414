"""The trade's entries, their errors and frontier, and the files they are written to.

An entry is one model at one resolution on one protocol (steady, time, pull-in). Its errors
are recomputed from its values and the truth (contractile.app.tradeoff.truth), never stored
apart from them. The frontier of a protocol holds the entries that no cheaper entry beats on
the truth's headline quantity (truth.headline), where an error below the truth's own uncertainty counts as that
uncertainty (no model can be shown closer to the truth than the truth is known).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from contractile.app.accuracy import DIFFERENCES
from contractile.app.tradeoff.rungs import write_rungs
from contractile.app.tradeoff.summary import scene_files, write_summary
from contractile.app.tradeoff.truth import QUANTITIES, Truth, errors, t90_poorly_conditioned
from contractile.results import to_json, write_file_atomic, write_json_atomic

UNITS = {"peak_deflection_m": ("peak [mm]", 1e3), "volume_m3": ("volume [mm³]", 1e9),
         "twist_center_deg": ("twist [°]", 1.0), "t90_s": ("t90 [s]", 1.0), "t63_s": ("t63 [s]", 1.0),
         "instant_fraction": ("instant [-]", 1.0), "viscous_tau_s": ("viscous τ [s]", 1.0),
         "response_distance": ("response distance [-]", 1.0), "critical_field_V_per_m": ("pull-in [MV/m]", 1e-6)}
TIME_PANELS = ("response_distance", "instant_fraction", "viscous_tau_s")  # the time plot's: the well-conditioned measures


@dataclass
class Entry:
    model: str  # "fullfield", a rung, or "FMU (shell, N = 12)"
    resolution: str  # a mesh level, "N = 12", "CS 10 ms", "ME"
    protocol: str  # a key of truth.QUANTITIES
    values: dict = field(default_factory=dict)  # SI
    wall_s: float | None = None
    memory_MB: float | None = None
    size: str = ""
    source: str = "measured now"
    refused: str = ""
    errors: dict = field(default_factory=dict)
    frontier: bool = False


def score(entry: Entry, truth: Truth, quantity: str | None = None) -> float | None:
    """|error| of the truth's headline quantity (or `quantity`), not below the truth's uncertainty of the headline."""
    error = entry.errors.get(quantity or truth.headline)
    floor = (truth.uncertainty or 0.0) if quantity in (None, truth.headline) else 0.0
    return None if error is None else max(abs(error), floor)


def judge(entries: list[Entry], truths: dict[str, Truth]) -> None:
    """Each entry's errors against its protocol's truth; then the frontier of each protocol."""
    for entry in (e for e in entries if not e.refused):
        entry.errors = errors(entry.protocol, entry.values, truths[entry.protocol].values)
    for protocol, truth in truths.items():
        best = float("inf")
        scored = [(score(e, truth), e) for e in entries if e.protocol == protocol and not e.refused]
        for s, entry in sorted(((s, e) for s, e in scored if s is not None and e.wall_s), key=lambda p: p[1].wall_s):
            entry.frontier = s < best
            best = min(best, s)


def _cell(value, quantity: str) -> str:
    if quantity == "response_distance":
        return ""  # a distance between two curves: its value is its error
    return "—" if value is None or isinstance(value, list) else f"{value * UNITS[quantity][1]:.4g}"


def _error_cell(error, quantity: str = "") -> str:
    if error is None:
        return ""
    return f"{error:.4f}" if quantity == "response_distance" else f"{error:+.4f}" if quantity in DIFFERENCES \
        else f"{100 * error:+.2f} %"


def _truth_line(truth: Truth) -> str:
    quantities = [q for q in QUANTITIES[truth.protocol] if q != "response_distance"]
    head = UNITS[truth.headline][0].split(" [")[0]
    own = ("not estimated by its time-step study (the committed one predates the measure)" if truth.uncertainty is None
           else f"{100 * truth.uncertainty:.2g} %" if truth.headline not in DIFFERENCES else f"{truth.uncertainty:.2g}")
    line = (f"Truth: full field at `{truth.level}` ({truth.source}), "
            + ", ".join(f"{UNITS[q][0]} {_cell(truth.values.get(q), q)}" for q in quantities)
            + f"; its own uncertainty on the {head}, the frontier's quantity: {own}.")
    if truth.protocol == "time":
        line += (" Response distance: the largest |f − f_ref| of the normalized responses f = (w − w_before)/(w_final − "
                 "w_before) at the truth's samples; instant: a difference; τ: the viscous remainder's time constant.")
        if t90_poorly_conditioned(truth.values):
            line += (f" t90 is poorly conditioned here ({100 * truth.values['instant_fraction']:.0f} % of the change is "
                     "instantaneous: docs/theory.md §7): its errors are reported, not judged.")
    return line


def markdown(scene: str, entries: list[Entry], truths: dict[str, Truth], command: str, header: dict) -> str:
    lines = [f"# {scene}: error against cost", "",
             f"Generated by `{command}` ({header['generated']}; docs/tradeoff/README.md says how to read it).",
             f"Errors are relative to the committed full-field reference. Wall time: one core of this machine "
             f"({header['machine']}); memory: the peak resident size of the process that ran the entry (one that only "
             f"imports the package: {header['baseline_MB']:.0f} MB). * marks the Pareto frontier.", ""]
    for protocol, truth in truths.items():
        quantities = QUANTITIES[protocol]
        lines += [f"## {protocol}", "", _truth_line(truth), ""]
        head = " | ".join(f"{UNITS[q][0]} | error" for q in quantities)
        lines += [f"| model | resolution | {head} | wall [s] | memory [MB] | size | frontier | source |",
                  "|" + "---|" * (2 * len(quantities) + 7)]
        for e in (e for e in entries if e.protocol == protocol):
            if e.refused:
                lines.append(f"| {e.model} | {e.resolution} | refused: {e.refused} |" + " |" * (2 * len(quantities) + 4))
                continue
            cells = " | ".join(f"{_cell(e.values.get(q), q)} | {_error_cell(e.errors.get(q), q)}" for q in quantities)
            memory = "" if e.memory_MB is None else f"{e.memory_MB:.0f}"
            lines.append(f"| {e.model} | {e.resolution} | {cells} | {e.wall_s:.3g} | {memory} | {e.size} | "
                         f"{'*' if e.frontier else ''} | {e.source} |")
        lines.append("")
    if header.get("notes"):
        lines += ["## Notes", ""] + [f"- {note}" for note in header["notes"]] + [""]
    return "\n".join(lines)


def _panels(truths: dict[str, Truth]) -> list[tuple[str, Truth, str]]:
    """(protocol, truth, quantity) of each panel: the headline of each protocol, on the time protocol
    each of TIME_PANELS the truth has."""
    out = []
    for protocol, truth in truths.items():
        shown = [q for q in TIME_PANELS if q == "response_distance" and truth.values.get("response")
                 or q != "response_distance" and truth.values.get(q) is not None] if protocol == "time" else []
        out += [(protocol, truth, q) for q in (shown or [truth.headline])]
    return out


def plot(scene: str, entries: list[Entry], truths: dict[str, Truth], path: Path) -> None:
    """Per protocol, log-log: |error| of its headline quantity against wall time, the frontier dashed;
    the time protocol one panel per well-conditioned measure (TIME_PANELS)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = _panels(truths)
    fig, axes = plt.subplots(1, len(panels), figsize=(6.4 * len(panels), 4.6), squeeze=False)
    for ax, (protocol, truth, quantity) in zip(axes[0], panels):
        points = [(e, score(e, truth, quantity)) for e in entries if e.protocol == protocol and not e.refused]
        points = [(e, s) for e, s in points if s is not None and e.wall_s]
        for model in dict.fromkeys(e.model for e, _ in points):
            mine = [(e.wall_s, max(s, 1e-7)) for e, s in points if e.model == model]
            ax.loglog(*zip(*mine), "o-", label=model, ms=5)
        if quantity == truth.headline:
            frontier = sorted((e.wall_s, max(s, 1e-7)) for e, s in points if e.frontier)
            if frontier:
                ax.loglog(*zip(*frontier), "k--", lw=1, label="Pareto frontier")
            ax.axhline(truth.uncertainty or 1e-6, color="0.6", lw=0.8, ls=":")
        label = UNITS[quantity][0].split(" [")[0]
        kind = "difference" if quantity in DIFFERENCES else "relative error"
        ax.set_xlabel(f"wall time of one {'steady solve' if protocol == 'steady' else protocol + ' run'} [s]")
        ax.set_ylabel(f"|error| of {label} [-]" if protocol != "time" else f"{label}: |{kind}| [-]")
        ax.set_title(f"{scene}: {protocol}" + (f", {label}" if protocol == "time" else ""))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    write_file_atomic(path, lambda p: fig.savefig(p, dpi=110))
    plt.close(fig)


def write(scene: str, entries: list[Entry], truths: dict[str, Truth], out_dir: Path, command: str,
          header: dict) -> list[Path]:
    """The scene's JSON (entries, truths, versions, command), markdown and plot, each written whole; then
    the folder's summary.json (contractile.app.tradeoff.summary) and rungs.json (contractile.app.tradeoff.rungs)
    from every scene file in it."""
    out_dir.mkdir(parents=True, exist_ok=True)
    data = {"scene": scene, "command": command, **header, "truths": {k: asdict(t) for k, t in truths.items()},
            "entries": [asdict(e) for e in entries]}
    paths = [out_dir / f"{scene}.json", out_dir / f"{scene}.md", out_dir / f"{scene}.png"]
    write_json_atomic(paths[0], to_json(data))
    write_file_atomic(paths[1], lambda p: Path(p).write_text(markdown(scene, entries, truths, command, header)))
    plot(scene, entries, truths, paths[2])
    return paths + [write_summary(out_dir), write_rungs(out_dir, scene_files(out_dir))]
