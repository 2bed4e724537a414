"""`contractile reference build`: the committed full-field reference dataset.

Every scene is solved on three mesh levels (axisymmetric scenes: axi-coarse,
axi-medium, axi-fine, refined by 2; the others in 3D: medium, fine, paper,
refined in the plane by 2 and then 3). The finest is the reference; the three
give the observed order p and a Richardson value, f_ext = f2 + (f2 − f1)/(r2^p − 1),
whose distance to f2 is the estimated discretisation error (the reference asks
≤ 0.3 % on peak deflection; the file says whether it holds). The transient
scenes also get the default time protocol at the reference level, with a
three-level time-step study (the steps doubled, the schedule, its steps halved)
at the reference level for the axisymmetric ones and at 3D `fine` for the others; `-voltage` scenes record
their limit point at each level. Files: one JSON per scene and protocol, and
manifest.json with levels, tolerances, versions and wall times.

Each solve (a scene's protocol at one level) is one dask.distributed task, as a
sweep's case is (app/sweep.py); its record is kept until the build ends,
so an interrupted build resumes where it stopped.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from scipy.optimize import brentq

from contractile.app import tasks
from contractile.fullfield.mesh import STUDY_RATIOS
from contractile.fullfield.run import run_scene
from contractile.fullfield.solver import newton
from contractile.results import (
    LimitPointReached,
    RunFailed,
    to_json,
    versions,
    write_json_atomic,
)
from contractile.scene import catalog_names, load_scene

DEFAULT_OUT = Path("reference") / "fullfield"  # under the working directory: the clone's committed dataset
TRANSIENT_SCENES = ("circle-fiber12", "circle-matrix10", "circle-circumferential-fiber12", "circle-spiral45-fiber12")
AXI_STUDY = ("axi-coarse", "axi-medium", "axi-fine")
SOLID_STUDY = ("medium", "fine", "paper")
SOLID_TIME_STUDY_LEVEL = "fine"
TIME_STUDY = (-1, 0, 1)  # halvings of every time step (fullfield/transient.py, `refinement`; −1 doubles them)
TOLERANCE = 3e-3  # relative discretisation error allowed on the peak deflection
RECORDS = ".build"  # in the output folder: the records of the solves of a build under way


def richardson(values: list[float], ratios: tuple[float, float] = (2.0, 2.0)) -> dict:
    """Observed order p and extrapolation of three values on meshes refined by ratios
    (r1, r2): with f_i = f* − C h_i^p, (f2 − f1)/(f1 − f0) = r1^−p (1 − r2^−p)/(1 − r1^−p),
    solved for p (closed form when r1 = r2), and f* = f2 + (f2 − f1)/(r2^p − 1).
    Non-monotone convergence, or a ratio no positive order explains (≥ ln r2/ln r1),
    gives no order; the error is then |f2 − f1|/|f2|."""
    f0, f1, f2 = values
    r1, r2 = ratios
    d1, d2 = f1 - f0, f2 - f1
    if d1 == 0 or d2 == 0 or d1 * d2 < 0 or d2 / d1 >= math.log(r2) / math.log(r1):
        return {"observed_order": None, "extrapolated": None, "estimated_error": abs(d2) / abs(f2)}
    if r1 == r2:
        p = math.log(d1 / d2) / math.log(r1)
    else:
        p = brentq(lambda q: r1**-q * (1 - r2**-q) / (1 - r1**-q) - d2 / d1, 1e-9, 50.0)
    extrapolated = f2 + d2 / (r2**p - 1)
    return {"observed_order": p, "extrapolated": extrapolated, "estimated_error": abs(f2 - extrapolated) / abs(extrapolated)}


def _run(scene, level: str, time_refinement: int = 0) -> tuple[str, dict, float]:
    """('result', result) or ('limit', limit data), wall seconds."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            out = ("result", run_scene(scene, Path(tmp), mesh=level, time_refinement=time_refinement))
        except LimitPointReached as limit:
            out = ("limit", {"kind": limit.kind, "critical_load": limit.critical_load,
                             "critical_load_unit": limit.critical_unit_si, "line": limit.line(), "last_state": limit.last_state})
    return out[0], out[1], time.perf_counter() - start


@dataclass(frozen=True)
class Solve:
    """One solve of the build, one dask task: a scene's protocol at a mesh level."""
    scene: str
    protocol: str  # "steady" or "transient"
    level: str
    time_refinement: int = 0  # the time schedule's steps halved this many times

    @property
    def record(self) -> str:
        halved = {0: "", -1: "__steps-doubled"}.get(self.time_refinement, f"__steps-halved-{self.time_refinement}")
        return f"{self.scene}__{self.protocol}__{self.level}{halved}.json"


def _levels(name: str) -> tuple[tuple[str, ...], str | None]:
    """The mesh study's levels and, for a transient scene, the time study's level."""
    scene = load_scene(name)
    levels = AXI_STUDY if scene.is_axisymmetric else SOLID_STUDY
    time_level = None
    if name in TRANSIENT_SCENES:
        time_level = levels[-1] if scene.is_axisymmetric else SOLID_TIME_STUDY_LEVEL
    return levels, time_level


def solves_of(name: str) -> list[Solve]:
    """The solves a scene's reference files are made of (transient_entry says why these)."""
    levels, time_level = _levels(name)
    solves = [Solve(name, "steady", level) for level in levels]
    if time_level is not None:
        solves += [Solve(name, "transient", time_level, k) for k in TIME_STUDY]
        if time_level != levels[-1]:  # 3D: the default schedule at every other level of the mesh study
            solves += [Solve(name, "transient", level) for level in levels if level != time_level]
    return solves


def longest_first(task: Solve) -> tuple:
    """The order the solves go to the workers in: time protocols before steady solves, finer levels and
    steps before coarser ones, so that the longest start first and none is left to run alone at the end."""
    rank = SOLID_STUDY.index(task.level) if task.level in SOLID_STUDY else AXI_STUDY.index(task.level)
    return (task.protocol != "transient", -rank, -task.time_refinement)


def solve(task: Solve, records_dir: str, commit: str) -> dict:
    """A task: run one solve and write its record (kind, data, wall time) atomically."""
    scene = load_scene(task.scene, ["protocol.steady=false"] if task.protocol == "transient" else None)
    kind, data, wall = _run(scene, task.level, task.time_refinement)
    record = {"solve": asdict(task), "source_commit": commit, "kind": kind, "data": to_json(data), "wall_s": wall}
    write_json_atomic(Path(records_dir) / task.record, record)
    return {"kind": kind, "wall_s": wall}


def _record(records_dir: Path, task: Solve, commit: str) -> dict | None:
    """The record of an earlier solve by this code, None if there is none."""
    path = records_dir / task.record
    if not path.exists():
        return None
    record = json.loads(path.read_text())
    return record if record["source_commit"] == commit else None


def steady_entry(name: str, records: dict, out_dir: Path) -> dict:
    """The steady reference file of a scene from its solves' records; returns its manifest entry."""
    scene = load_scene(name)
    levels, _ = _levels(name)
    ratios = (2.0, 2.0) if scene.is_axisymmetric else tuple(float(STUDY_RATIOS[pair]) for pair in zip(levels, levels[1:]))
    runs = [(level, records[Solve(name, "steady", level)]) for level in levels]
    kind = runs[-1][1]["kind"]
    key = "peak_deflection_m" if kind == "result" else "critical_load"
    study = {"levels": list(levels), "refinement_ratios": list(ratios), key: [r["data"][key] for _, r in runs],
             "wall_s": [r["wall_s"] for _, r in runs], **richardson([r["data"][key] for _, r in runs], ratios)}
    study["meets_tolerance"] = study["estimated_error"] <= TOLERANCE
    return _write(out_dir, name, "steady", kind, levels[-1], runs[-1][1]["data"], study, sum(study["wall_s"]))


def time_study(values: list) -> dict:
    """Observed order, Richardson value and estimated error of a quantity at the time study's
    three schedules (steps halved between them). Equal values (t63 = 0 where the instant
    passes 63 %, an instant fraction that no step touches) are exact: error 0."""
    if any(v is None for v in values):
        return {"observed_order": None, "extrapolated": None, "estimated_error": None}
    if max(values) - min(values) <= 1e-12 * max(abs(v) for v in values):
        return {"observed_order": None, "extrapolated": values[-1], "estimated_error": 0.0}
    return richardson(values, (2.0, 2.0))


def transient_entry(name: str, records: dict, out_dir: Path, log=print) -> dict:
    """The time protocol with its steps doubled, as scheduled and halved (TIME_STUDY), at the
    time study's level. The reference value of t63, t90 and instant_fraction is the finest
    schedule's, its estimated error Richardson's (the scheme is second order; the file keeps
    the observed order). When that level differs from the reference level (3D: the time study
    at fine, the reference at paper, where one protocol costs hours; docs/fullfield.md), the
    reference level runs the default schedule and adds the correction t(finest) − t(default)
    measured at the time study's level: the time-step error of these normalised quantities
    is taken as the mesh's least concern (the file keeps the raw values of both)."""
    levels, time_level = _levels(name)
    level = levels[-1]
    runs = [records[Solve(name, "transient", time_level, k)] for k in TIME_STUDY]
    kind, walls, data = runs[-1]["kind"], [r["wall_s"] for r in runs], dict(runs[-1]["data"])
    if time_level != level:
        at_level = records[Solve(name, "transient", level)]
        kind, data = at_level["kind"], dict(at_level["data"])
        walls.append(at_level["wall_s"])
    log(f"  {name} transient: [{time_level}] " + " + ".join(f"{w:.1f} s" for w in walls[:len(TIME_STUDY)])
        + f" (steps halved {', '.join(map(str, TIME_STUDY))} times)" + (f", [{level}] {walls[-1]:.1f} s" if time_level != level else ""))
    study = {"level": time_level, "steps_halved": list(TIME_STUDY)}
    for key in ("t63_s", "t90_s", "instant_fraction", "viscous_tau_s"):
        values = [r["data"].get(key) for r in runs]
        if key not in data and all(v is None for v in values):  # runs that predate the quantity: no study of it
            continue
        study[key] = {"values": values, **time_study(values)}
        if time_level != level:
            study[key]["reference_level_default_steps"] = data[key]
            default = values[TIME_STUDY.index(0)]
            if None not in values and data[key] is not None:
                data[key] = data[key] + (values[-1] - default)
    data["time_study"] = study
    if time_level != level:
        default_runs = {lvl: runs[TIME_STUDY.index(0)] if lvl == time_level else records[Solve(name, "transient", lvl)]
                        for lvl in levels}
        walls += [default_runs[lvl]["wall_s"] for lvl in levels[:-1] if lvl != time_level]
        data["mesh_study"] = transient_mesh_study(levels, {lvl: r["data"] for lvl, r in default_runs.items()})
    return _write(out_dir, name, "transient", kind, level, data, None, sum(walls))


def transient_mesh_study(levels, runs: dict) -> dict:
    """Each time measure of the default schedule at the mesh study's levels (3D: medium, fine, paper,
    in-plane ratios 2 and 3), its observed order, Richardson value and estimated error at the
    reference level, as the steady study's (the time-step study's correction is not in these values)."""
    ratios = tuple(float(STUDY_RATIOS[pair]) for pair in zip(levels, levels[1:]))
    study = {"levels": list(levels), "refinement_ratios": list(ratios)}
    for key in ("instant_fraction", "viscous_tau_s", "t90_s", "t63_s"):
        values = [runs[level].get(key) for level in levels]
        if any(v is None for v in values) or not all(values):  # t63 = 0 where the instant passes 63 %: nothing to study
            study[key] = {"values": values, "observed_order": None, "extrapolated": None, "estimated_error": None}
        else:
            study[key] = {"values": values, **richardson(values, ratios)}
    return study


def _write(out_dir: Path, name: str, protocol: str, kind: str, level: str, data: dict, study, wall: float) -> dict:
    file = f"{name}.json" if protocol == "steady" else f"{name}-{protocol}.json"
    write_json_atomic(out_dir / file, to_json({"scene": name, "protocol": protocol, "kind": kind, "level": level,
                                                "data": data, "study": study}))
    entry = {"scene": name, "protocol": protocol, "kind": kind, "level": level, "file": file, "wall_s": wall}
    if study is not None:
        entry.update(estimated_error=study["estimated_error"], meets_tolerance=study["meets_tolerance"])
    return entry


def source_commit() -> str:
    """The git commit of the code that builds the data ('+dirty' if files other than
    the reference data itself had uncommitted changes)."""
    root = Path(__file__).resolve().parents[1]  # the source tree this code runs from (app/ in an editable install, a clone)
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reference"],
                               cwd=root, capture_output=True, text=True)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _lines(outcome: tasks.Outcome) -> list[str]:
    if outcome.error is not None:  # the others go on; this one is solved again by a rerun
        return []
    task = outcome.item
    return [f"  {task.record[:-5]}: {outcome.value['kind']} in {outcome.value['wall_s']:.1f} s"]


def build(names: list[str] | None, out_dir: Path, client, log=print) -> Path:
    """Build the reference for `names` (default: the whole catalog), each solve a task on
    `client` (a dask Client). Each solve's record is kept in out_dir/.build/ as it
    finishes, so an interrupted build, run again, solves only what is missing (a record
    made by other code is not reused). The scene files and the manifest are written once
    at the end, from the records, which are then removed. The manifest keeps the entries
    of scenes built earlier, or meanwhile by another build, and not rebuilt now."""
    names = names or catalog_names()
    unknown = sorted(set(names) - set(catalog_names()))
    if unknown:
        raise ValueError(f"not catalog scenes: {', '.join(unknown)}")
    out_dir = Path(out_dir)
    manifest_path = out_dir / "manifest.json"
    records_dir = out_dir / RECORDS
    records_dir.mkdir(parents=True, exist_ok=True)
    commit = source_commit()
    solves = [task for name in names for task in solves_of(name)]
    todo = sorted(tasks.pending(solves, lambda task: _record(records_dir, task, commit) is not None, log, "solves",
                                "recorded by an earlier build (kept)"), key=longest_first)
    outcomes = tasks.run_tasks(client, solve, todo, [task.record[:-5] for task in todo], "reference", "reference",
                               "solve", lines=_lines, records_dir=str(records_dir.resolve()), commit=commit)
    failed = [f"{o.item.record[:-5]}: {o.error}" for o in outcomes if o.error is not None]
    if failed:
        raise RunFailed(f"{len(failed)} solve(s) failed, nothing written (the others are kept in {records_dir}; "
                        f"a rerun solves only the failed): " + "; ".join(failed))
    records = {task: _record(records_dir, task, commit) for task in solves}
    entries = []
    for name in names:
        entries.append(steady_entry(name, records, out_dir))
        if name in TRANSIENT_SCENES:
            entries.append(transient_entry(name, records, out_dir, log))
    entries = [{**entry, "source_commit": commit} for entry in entries]
    old = []  # read now, not at the start: a build running beside this one may have added entries
    if manifest_path.exists():
        old = [e for e in json.loads(manifest_path.read_text())["entries"] if e["scene"] not in names]
    defaults = newton.__defaults__
    manifest = {
        "command": "contractile reference build --scenes " + " ".join(sorted({e["scene"] for e in old + entries})),
        "tolerance_peak_deflection": TOLERANCE,
        "newton": {"rtol": defaults[0], "max_iter": defaults[1]},
        "studies": {"axisymmetric": list(AXI_STUDY), "solid": list(SOLID_STUDY), "solid_time_study": SOLID_TIME_STUDY_LEVEL},
        "machine": {"python": platform.python_version(), "platform": platform.platform(), "processor": platform.machine(),
                    "load_average_1min": os.getloadavg()[0]},  # as the build ends
        "versions": versions(),
        "entries": sorted(old + entries, key=lambda e: (e["scene"], e["protocol"])),
    }
    write_json_atomic(manifest_path, manifest)
    for task in solves:
        (records_dir / task.record).unlink()
    if not any(records_dir.iterdir()):  # else another build's records are there
        records_dir.rmdir()
    return manifest_path
