"""`contractile tradeoff`: what each model costs on a scene, and how far it is from the truth.

    contractile tradeoff [--scenes S ...] [--quick | --reduced-only | --sheet-only] [--out docs/tradeoff]

For each scene and each protocol the committed full-field reference holds (the steady state,
the time protocol, or the pull-in field of a `-voltage` scene), it measures
- the full field at each mesh level: the axisymmetric solid's where the scene allows it and the
  3D solid's (FULLFIELD_LEVELS);
- each reduced rung at several element counts (RUNGS; the orientation average on uniform fibers);
- on a scene that is not axisymmetric, the sheet rung at several resolutions (SHEET_RESOLUTIONS: its
  Python path, jobs.sheet);
- on the time protocol, the default FMU in fmpy: Co-Simulation at 1, 10 and 100 ms and Model
  Exchange;

each in a fresh process (contractile.app.tradeoff.jobs), and holds it against the reference
(contractile.app.tradeoff.truth) in a table, a JSON file and a plot per scene
(contractile.app.tradeoff.table). A full-field level the committed data already holds is solved
again when it took at most RERUN_LIMIT_S to build, and read otherwise (the entry says so).
`--quick` solves only the full-field levels of QUICK_LEVELS (seconds each), reads the others
from the committed data where it has them and skips the rest, and runs fewer element counts.
`--reduced-only` measures only the reduced rungs: the scene's other entries are kept from its file
in the output folder where there is one (their source gives the run that measured them), else the
full-field levels are read from the committed data and the FMU is left out. `--sheet-only` measures
only the sheet rung's entries the same way (where the scene has no file yet, the 1D rungs' refusals are
written and the 1D rungs that would run are listed in a note, not measured).
Without `--scenes`,
DEFAULT_SCENES are traded whole and REDUCED_ONLY_SCENES (the other axisymmetric scenes of the
reference, which docs/validation.md's rung tables need: contractile.app.tradeoff.rungs) reduced-only.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from tqdm import tqdm

from contractile.app.tradeoff import jobs
from contractile.app.tradeoff.table import Entry, judge, write
from contractile.app.tradeoff.truth import committed_levels, truths
from contractile.fmu.build import DEFAULT_NODES, FMUBuildError, build
from contractile.quantities import response_at
from contractile.reduced.averaged import FAMILIES
from contractile.reduced.ladder import DEFAULT_RUNG
from contractile.reference import reference_dir
from contractile.results import versions
from contractile.scene import load_scene

DEFAULT_SCENES = ("circle-isotropic-passive", "circle-passive", "circle-fiber12", "circle-circumferential-fiber12",
                  "circle-radial-fiber12", "circle-spiral45-fiber12", "circle-matrix10",
                  "circle-isotropic-matrix10-voltage", "circle-matrix10-voltage", "circle-zones-a", "circle-zones-b",
                  "circle-zones-c", "rect-a", "rect-b", "rect-c")
REDUCED_ONLY_SCENES = ("circle-circumferential-passive", "circle-radial-passive", "circle-spiral15-fiber12",
                       "circle-spiral15-passive", "circle-spiral30-fiber12", "circle-spiral30-passive",
                       "circle-spiral45-passive", "circle-spiral60-fiber12", "circle-spiral60-passive",
                       "circle-spiral75-fiber12", "circle-spiral75-passive")
AXI_LEVELS = ("axi-coarse", "axi-medium", "axi-fine")
FULLFIELD_LEVELS = {"steady": ("coarse", "medium", "fine", "paper"), "time": ("coarse", "medium", "paper"),
                    "pull-in": ("coarse", "medium")}
QUICK_LEVELS = {"steady": ("axi-coarse", "axi-medium", "coarse", "medium"), "time": ("axi-coarse", "axi-medium", "coarse"),
                "pull-in": ("axi-coarse",)}
RERUN_LIMIT_S = 600.0
RUNGS = {"cap": (1,), "membrane": (10, 20, 40, 80), "shell": (6, 12, 20, 40, 80)}
QUICK_RUNGS = {"cap": (1,), "membrane": (10, 40), "shell": (6, 12, 40)}
SHEET = "sheet"
# rings of the disc, cells along the rectangle's half-length; the middle one reduced/sheet_run.py's default
SHEET_RESOLUTIONS = {"circle": (20, 40, 60), "rectangle": (12, 24, 36)}
QUICK_SHEET_RESOLUTIONS = {"circle": (20,), "rectangle": (12,)}
SHEET_UNITS = {"circle": "rings", "rectangle": "cells"}
FMU_CS_STEPS_S = (1e-3, 1e-2, 1e-1)


def _levels(scene, protocol: str) -> tuple[str, ...]:
    axi = AXI_LEVELS if scene.is_axisymmetric else ()
    solid = FULLFIELD_LEVELS[protocol]
    if protocol == "time" and scene.is_axisymmetric:
        solid = ()  # the axisymmetric solid is the 3D solid's equal here, at a fraction of its cost
    return axi + solid


def fullfield_entries(scene, protocol: str, committed: list, quick: bool, notes: list[str], solve: bool = True,
                      flag: str = "--reduced-only"):
    """(entry, job) pairs: a job to run, or an entry read from the committed data (job None);
    solve=False (--reduced-only, --sheet-only: `flag`) reads every level from the committed data."""
    held = {c.level: c for c in committed if c.protocol == protocol}
    flag = "--quick" if quick else flag
    for level in _levels(scene, protocol):
        entry = Entry("fullfield", level, protocol)
        record = held.get(level)
        if not solve:
            rerun = False
        else:
            rerun = level in QUICK_LEVELS[protocol] if quick else (record is None or record.wall_s <= RERUN_LIMIT_S)
        if rerun:
            yield entry, (jobs.fullfield, scene.name, level, protocol)
        elif record is not None:
            entry.values, entry.wall_s, entry.size = record.values, record.wall_s, record.size
            entry.source = f"committed: {record.source}" + (f" ({flag})" if quick or not solve
                                                            else f" (> {RERUN_LIMIT_S:.0f} s to solve again)")
            yield entry, None
        else:
            notes.append(f"fullfield {level} ({protocol}): skipped by {flag}, not in the committed data")


def averageable(scene) -> bool:
    """Uniform fibers on a disc whose every zone covers it: the 1D rungs' orientation average applies."""
    return scene.geometry.shape == "circle" and scene.fibers.architecture == "uniform" and \
        all(z.region == "all" for z in scene.zones)


def reduced_entries(scene, protocol: str, quick: bool):
    families = FAMILIES if scene.fibers.architecture == "uniform" else 1
    for rung, counts in (QUICK_RUNGS if quick else RUNGS).items():
        name = rung if families == 1 else f"{rung} (orientation average)"
        for nodes in counts:
            entry = Entry(name, "1 unknown" if rung == "cap" else f"N = {nodes}", protocol)
            if not scene.is_axisymmetric and not averageable(scene):
                entry.model = rung
                entry.refused = "the 1D rungs are axisymmetric and this scene is not: the sheet rung models it"
                yield entry, None
            elif families > 1 and rung == "cap":
                entry.refused = "the cap has no orientation average (uniform fibers)"
                yield entry, None
            else:
                yield entry, (jobs.reduced, scene.name, rung, nodes, families, protocol)


def sheet_entries(scene, protocol: str, quick: bool):
    """The sheet rung at each resolution on a scene the 1D rungs cannot model exactly (none on an
    axisymmetric one, where the 1D shell is the rung; none for the pull-in, which the 1D rungs find)."""
    if scene.is_axisymmetric or protocol == "pull-in":
        return
    shape = scene.geometry.shape
    for n in (QUICK_SHEET_RESOLUTIONS if quick else SHEET_RESOLUTIONS)[shape]:
        yield Entry(SHEET, f"{n} {SHEET_UNITS[shape]}", protocol), (jobs.sheet, scene.name, n, protocol)


def fmu_entries(scene, unpacked: str, label: str, size: str):
    resolutions = [(f"CS {1e3 * h:g} ms", "CoSimulation", h) for h in FMU_CS_STEPS_S] + [("ME", "ModelExchange", None)]
    for resolution, interface, h in resolutions:
        yield Entry(label, resolution, "time", size=size), (jobs.fmu, scene.name, unpacked, interface, h)


def _build_fmu(scene, workdir: Path) -> tuple[str, str, str, float]:
    """The default FMU of the scene (fmu.build's rung and N), unpacked: (folder, label, size, build wall [s])."""
    import fmpy

    families = FAMILIES if scene.fibers.architecture == "uniform" else 1
    label = f"FMU ({DEFAULT_RUNG}{' averaged' if families > 1 else ''}, N = {DEFAULT_NODES[DEFAULT_RUNG]})"
    start = time.perf_counter()
    path = build(scene, workdir / "trade.fmu", 2, rung=DEFAULT_RUNG, families=families)
    wall = time.perf_counter() - start
    states = fmpy.read_model_description(str(path)).numberOfContinuousStates
    return fmpy.extract(str(path), str(workdir / "unpacked")), label, f"{states} ODE states", wall


def _fmu_plan(scene, workdir: Path, notes: list[str]) -> list:
    """The FMU's entries, or one refusal saying why it could not be built (no C compiler, say)."""
    try:
        unpacked, label, size, build_s = _build_fmu(scene, workdir)
    except FMUBuildError as err:
        return [(Entry("FMU", "CS and ME", "time", refused=f"not built: {err}"), None)]
    notes.append(f"{label}: built in {build_s:.1f} s (fmu.build, compilation included)")
    return list(fmu_entries(scene, unpacked, label, size))


def is_reduced(entry: Entry) -> bool:
    """A reduced rung's entry (orientation-averaged or not, or the sheet's), the ones --reduced-only measures."""
    return entry.model.split(" ")[0] in RUNGS or is_sheet(entry)


def is_sheet(entry: Entry) -> bool:
    """The sheet rung's entry, the ones --sheet-only measures."""
    return entry.model == SHEET


def kept_entries(earlier: dict) -> list[Entry]:
    """The entries of an earlier scene file, each source naming the run that measured it."""
    kept = []
    for data in earlier["entries"]:
        entry = Entry(**{k: v for k, v in data.items() if k not in ("errors", "frontier")})
        if entry.source == "measured now":
            entry.source = f"measured {earlier['generated']} by `{earlier['command']}`"
        kept.append(entry)
    return kept


def merged_plan(kept: list[Entry], fresh: dict[str, list], replaced=is_reduced) -> list:
    """The earlier file's entries in its order, the `replaced` ones (the reduced rungs') replaced by the
    fresh (entry, job) pairs (after the last of the protocol's kept entries where it had none)."""
    planned, placed = [], set()
    for entry in kept:
        if not replaced(entry):
            planned.append((entry, None))
        elif entry.protocol not in placed:
            planned += fresh.get(entry.protocol, [])
            placed.add(entry.protocol)
    for protocol, pairs in fresh.items():
        if protocol not in placed:
            last = max((k for k, (e, _) in enumerate(planned) if e.protocol == protocol), default=len(planned) - 1)
            planned[last + 1:last + 1] = pairs
    return planned


def _plan(scene, truth: dict, committed: list, quick: bool, workdir: Path, notes: list[str]) -> list:
    planned = []
    for protocol in truth:
        planned += fullfield_entries(scene, protocol, committed, quick, notes)
        planned += reduced_entries(scene, protocol, quick)
        planned += sheet_entries(scene, protocol, quick)
        if protocol == "time":
            planned += _fmu_plan(scene, workdir, notes)
    if "time" not in truth and "steady" in truth:
        why = ("no time protocol on this scene; the FMU's steady state is its rung's (shell, N = 12, above)"
               if scene.is_axisymmetric or averageable(scene) else
               "the FMU carries the axisymmetric rungs, and the sheet rung has no FMU yet")
        planned.append((Entry("FMU", "CS and ME", "steady", refused=why), None))
    return planned


def _reduced_only_plan(scene, truth: dict, committed: list, earlier: dict | None, notes: list[str],
                       only: str = "reduced") -> list:
    """only "reduced" (--reduced-only): the reduced rungs and the sheet measured; "sheet" (--sheet-only):
    the sheet alone where an earlier file keeps the rest."""
    def fresh_entries(protocol, sheet_only):
        return ([] if sheet_only else list(reduced_entries(scene, protocol, False))) + \
            list(sheet_entries(scene, protocol, False))

    flag = f"--{only}-only"
    if earlier is not None:
        fresh = {protocol: fresh_entries(protocol, only == "sheet") for protocol in truth}
        notes += [note for note in earlier.get("notes", []) if not note.startswith(("--reduced-only", "--sheet-only"))]
        what = "the sheet rung" if only == "sheet" else "the reduced rungs"
        notes.append(f"{flag}: {what} measured now; the other entries kept from the earlier run their source names")
        return merged_plan(kept_entries(earlier), fresh, is_sheet if only == "sheet" else is_reduced)
    planned, skipped = [], []
    for protocol in truth:
        planned += fullfield_entries(scene, protocol, committed, False, notes, solve=False, flag=flag)
        for entry, job in fresh_entries(protocol, False):
            if only == "sheet" and job is not None and not is_sheet(entry):
                skipped.append(f"{entry.model} {entry.resolution}")  # a 1D rung that would run: not the sheet's
            else:
                planned.append((entry, job))
    notes.append(f"{flag}: the reduced rungs measured; the full field read from the committed data; no FMU"
                 if not skipped else f"{flag}: the sheet rung measured; the full field read from the committed data; "
                 f"no FMU; the 1D rungs not measured ({', '.join(dict.fromkeys(skipped))}: `--reduced-only` measures them)")
    return planned


def tradeoff(scene_name: str, reference_dir: Path, quick: bool = False, reduced_only: bool = False,
             earlier: dict | None = None, sheet_only: bool = False) -> tuple[list[Entry], dict, list[str]]:
    """Every entry of the scene, measured or read; the truths; and notes on what was skipped.
    reduced_only: only the reduced rungs measured, the other entries those of `earlier` (the scene's
    file from an earlier run) where given, else the committed full-field levels; sheet_only: the same
    for the sheet rung's entries."""
    scene = load_scene(scene_name)
    truth = truths(scene_name, reference_dir)
    committed, notes = committed_levels(scene_name, reference_dir), []
    with tempfile.TemporaryDirectory() as workdir:
        if reduced_only or sheet_only:
            planned = _reduced_only_plan(scene, truth, committed, earlier, notes, "sheet" if sheet_only else "reduced")
        else:
            planned = _plan(scene, truth, committed, quick, Path(workdir), notes)
        for entry, job in tqdm(planned, desc=scene_name, unit="entry", disable=None):
            if job is None:
                continue
            out = jobs.measure(*job)
            if "refused" in out:
                entry.refused = out["refused"]
                continue
            entry.values, entry.wall_s, entry.size = out["values"], out["wall_s"], out["size"] or entry.size
            entry.memory_MB = out["memory_MB"]
            if "curve" in out:  # its normalized response, read at the truth's samples (truth.errors compares them)
                entry.values = {k: v for k, v in entry.values.items() if k not in ("response", "response_t_s")}
                entry.values["response"] = response_at(truth["time"].values["response_t_s"], *out["curve"])
    entries = [e for e, _ in planned]
    judge(entries, truth)
    return entries, truth, notes


def header(quick: bool) -> dict:
    baseline = jobs.measure(jobs.baseline)["memory_MB"]
    return {"generated": datetime.date.today().isoformat(), "quick": quick,
            "machine": f"{platform.machine()}, Python {platform.python_version()}",
            "load_average_1min": os.getloadavg()[0],  # as the run starts
            "baseline_MB": baseline, "versions": versions()}


def main(scenes, out_dir, quick: bool = False, reference: Path | None = None, reduced_only: bool = False,
         sheet_only: bool = False) -> list[Path]:
    """Write each scene's table; `reference` names a dataset other than the shipped one. Without
    scenes: DEFAULT_SCENES (reduced-only with reduced_only), then REDUCED_ONLY_SCENES reduced-only."""
    command = ("contractile tradeoff" + (f" --scenes {' '.join(scenes)}" if scenes else "") + (" --quick" if quick else "")
               + (" --reduced-only" if reduced_only else "") + (" --sheet-only" if sheet_only else "")
               + (f" --out {out_dir}" if str(out_dir) != "docs/tradeoff" else ""))
    common, written = header(quick), []
    plan = [(s, reduced_only) for s in scenes] if scenes else \
        [(s, reduced_only) for s in DEFAULT_SCENES] + [(s, True) for s in REDUCED_ONLY_SCENES]
    for scene, only in plan:
        print(f"{scene} ...", file=sys.stderr, flush=True)
        earlier_file = Path(out_dir) / f"{scene}.json"
        earlier = json.loads(earlier_file.read_text()) if (only or sheet_only) and earlier_file.is_file() else None
        entries, truth, notes = tradeoff(scene, reference_dir(reference), quick, only, earlier, sheet_only)
        written += write(scene, entries, truth, Path(out_dir), command,
                         {**common, "reduced_only": only, "sheet_only": sheet_only, "notes": notes})
    return written
