"""`contractile reference build`: the committed full-field reference dataset.

Every scene is solved on three mesh levels (axisymmetric scenes: axi-coarse,
axi-medium, axi-fine, refined by 2; the others in 3D: medium, fine, paper,
refined in the plane by 2 and then 3). The finest is the reference; the three
give the observed order p and a Richardson value, f_ext = f2 + (f2 − f1)/(r2^p − 1),
whose distance to f2 is the estimated discretisation error (the reference asks
≤ 0.3 % on peak deflection; the file says whether it holds). The transient
scenes also get the default time protocol at the reference level, with a
time-step study (the schedule halved) at the reference level for the
axisymmetric ones and at 3D `fine` for the others; `-voltage` scenes record
their limit point at each level. Files: one JSON per scene and protocol, and
manifest.json with levels, tolerances, versions and wall times.
"""

from __future__ import annotations

import math
import json
import platform
import tempfile
import time
from pathlib import Path

from scipy.optimize import brentq

from contractile.results import LimitPointReached, versions, write_json_atomic, to_json
from contractile.scene import catalog_names, load_scene
from contractile.fullfield.mesh import STUDY_RATIOS

def _reference_dir() -> Path:
    """The committed dataset lives in the repository, not in the installed package: beside
    the sources (a clone, an editable install), else under the working directory (an
    installed copy run from the clone, as the README's `pip install .` leaves it)."""
    candidates = [root / "reference" / "fullfield" for root in (Path(__file__).resolve().parents[1], Path.cwd())]
    return next((c for c in candidates if c.is_dir()), candidates[0])


REFERENCE_DIR = _reference_dir()
TRANSIENT_SCENES = ("circle-fiber12", "circle-matrix10", "circle-circumferential-fiber12", "circle-spiral45-fiber12")
AXI_STUDY = ("axi-coarse", "axi-medium", "axi-fine")
SOLID_STUDY = ("medium", "fine", "paper")
SOLID_TIME_STUDY_LEVEL = "fine"
TOLERANCE = 3e-3  # relative discretisation error allowed on the peak deflection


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


def _run(scene, level: str, refined_time: bool = False) -> tuple[str, dict, float]:
    """('result', result) or ('limit', limit data), wall seconds."""
    from contractile.fullfield.run import run_scene

    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            out = ("result", run_scene(scene, Path(tmp), mesh=level, refined_time=refined_time))
        except LimitPointReached as limit:
            out = ("limit", {"kind": limit.kind, "critical_load": limit.critical_load,
                             "critical_load_unit": limit.critical_unit_si, "line": limit.line(), "last_state": limit.last_state})
    return out[0], out[1], time.perf_counter() - start


def build_scene(name: str, out_dir: Path, log=print) -> list[dict]:
    """Reference files of one catalog scene; returns their manifest entries."""
    scene = load_scene(name)
    levels = AXI_STUDY if scene.is_axisymmetric else SOLID_STUDY
    ratios = (2.0, 2.0) if scene.is_axisymmetric else tuple(float(STUDY_RATIOS[pair]) for pair in zip(levels, levels[1:]))
    runs = []
    for level in levels:
        kind, data, wall = _run(scene, level)
        runs.append((level, kind, data, wall))
        log(f"  {name} [{level}] {kind} in {wall:.1f} s")
    kind = runs[-1][1]
    key = "peak_deflection_m" if kind == "result" else "critical_load"
    study = {"levels": list(levels), "refinement_ratios": list(ratios), key: [r[2][key] for r in runs],
             "wall_s": [r[3] for r in runs], **richardson([r[2][key] for r in runs], ratios)}
    study["meets_tolerance"] = study["estimated_error"] <= TOLERANCE
    entries = [_write(out_dir, name, "steady", kind, levels[-1], runs[-1][2], study, sum(study["wall_s"]))]
    if name in TRANSIENT_SCENES:
        entries.append(build_transient(name, levels[-1], out_dir, log,
                                       time_level=None if scene.is_axisymmetric else SOLID_TIME_STUDY_LEVEL))
    return entries


def build_transient(name: str, level: str, out_dir: Path, log=print, time_level: str | None = None) -> dict:
    """The time protocol at the default schedule and at half its steps, at `time_level`
    (default: `level`); backward Euler is first order, so t_ext = 2 t(h/2) − t(h) for
    t63, t90 and instant_fraction. When time_level differs (3D: the time study at fine,
    the reference at paper, where one protocol costs hours; docs/fullfield.md), the
    reference level runs the default schedule and adds the correction t_ext − t(h)
    measured at time_level: the time-step error of these normalised quantities is
    taken as the mesh's least concern (the file keeps the raw values of both)."""
    time_level = time_level or level
    transient = load_scene(name, ["protocol.steady=false"])
    kind, default, wall_default = _run(transient, time_level)
    _, halved, wall_halved = _run(transient, time_level, refined_time=True)
    walls = [wall_default, wall_halved]
    data = halved
    if time_level != level:
        kind, data, wall = _run(transient, level)
        walls.append(wall)
    log(f"  {name} transient: [{time_level}] {wall_default:.1f} s + {wall_halved:.1f} s (steps halved)"
        + (f", [{level}] {walls[-1]:.1f} s" if time_level != level else ""))
    time_study = {"level": time_level}
    for key in ("t63_s", "t90_s", "instant_fraction"):
        a, b = default[key], halved[key]
        extrapolated = None if a is None or b is None else 2 * b - a
        error = None if extrapolated in (None, 0) else abs(b - extrapolated) / abs(extrapolated)
        time_study[key] = {"steps": a, "steps_halved": b, "extrapolated": extrapolated, "estimated_error": error}
        if time_level != level:
            time_study[key]["reference_level_steps"] = data[key]
        if extrapolated is not None:
            data[key] = extrapolated if time_level == level else data[key] + (extrapolated - a)
    data["time_study"] = time_study
    return _write(out_dir, name, "transient", kind, level, data, None, sum(walls))


def _write(out_dir: Path, name: str, protocol: str, kind: str, level: str, data: dict, study, wall: float) -> dict:
    file = f"{name}.json" if protocol == "steady" else f"{name}-{protocol}.json"
    write_json_atomic(out_dir / file, to_json({"scene": name, "protocol": protocol, "kind": kind, "level": level,
                                                "data": data, "study": study}))
    entry = {"scene": name, "protocol": protocol, "kind": kind, "level": level, "file": file, "wall_s": wall}
    if study is not None:
        entry.update(estimated_error=study["estimated_error"], meets_tolerance=study["meets_tolerance"])
    return entry


def _source_commit() -> str:
    """The git commit of the code that builds the data ('+dirty' if files other than
    the reference data itself had uncommitted changes)."""
    import subprocess

    root = REFERENCE_DIR.parents[1]  # the repository that holds the data
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reference"],
                               cwd=root, capture_output=True, text=True)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def build(names: list[str] | None = None, out_dir: Path = REFERENCE_DIR, log=print) -> Path:
    """Build the reference for `names` (default: the whole catalog); the manifest
    keeps the entries of scenes built earlier, or meanwhile by another build, and
    not rebuilt now."""
    from contractile.fullfield.solver import newton

    names = names or catalog_names()
    unknown = sorted(set(names) - set(catalog_names()))
    if unknown:
        raise ValueError(f"not catalog scenes: {', '.join(unknown)}")
    out_dir = Path(out_dir)
    manifest_path = out_dir / "manifest.json"
    entries, commit = [], _source_commit()
    for name in names:
        log(f"{name}:")
        entries += [{**entry, "source_commit": commit} for entry in build_scene(name, out_dir, log)]
    old = []  # read now, not at the start: a build running beside this one may have added entries
    if manifest_path.exists():
        old = [e for e in json.loads(manifest_path.read_text())["entries"] if e["scene"] not in names]
    defaults = newton.__defaults__
    manifest = {
        "command": "contractile reference build --scenes " + " ".join(sorted({e["scene"] for e in old + entries})),
        "tolerance_peak_deflection": TOLERANCE,
        "newton": {"rtol": defaults[0], "max_iter": defaults[1]},
        "studies": {"axisymmetric": list(AXI_STUDY), "solid": list(SOLID_STUDY), "solid_time_study": SOLID_TIME_STUDY_LEVEL},
        "machine": {"python": platform.python_version(), "platform": platform.platform(), "processor": platform.machine()},
        "versions": versions(),
        "entries": sorted(old + entries, key=lambda e: (e["scene"], e["protocol"])),
    }
    write_json_atomic(manifest_path, manifest)
    return manifest_path
