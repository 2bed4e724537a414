"""`contractile sweep SPEC.toml`: many cases of one model on one scene, each a dask.distributed task.

A spec (TOML) names the scene, the model and its options, and the keys to vary,
with the dotted keys of `contractile run --set`:

    scene = "circle-spiral45-fiber12"       # catalog name, or a scene file (relative to the spec)
    model = "reduced"                        # or "fullfield"
    set = ["zones.0.fiber_field_MV_per_m=12"]  # fixed overrides of every case (optional)
    cases_per_task = 1                       # batch small cases into one task (optional)
    compiled = true                          # reduced: the compiled path, where it serves a case (optional)

    [options]                                # the model's options, as `contractile run` takes them
    rung = "shell"
    nodes = 40

    [grid]                                   # every combination of these
    "fibers.angle_deg" = {start = 0, stop = 90, num = 7}
    "material.mu_feq_ratio" = [0, 1, 2.5, 5]

    [random]                                 # and/or a seeded design, uniform in each range
    seed = 1
    samples = 20
    ranges = {"load.pressure_Pa" = [50, 150]}

Each case writes into OUT/cases/NAME/ what `contractile run` would (result.json
or limit.json, atomically), or error.json with the reason it has neither. NAME
reads the case's values and ends with a hash of everything that decides its
result (scene, model, options, overrides), so a rerun of the same spec finds
the finished cases and skips them, and a changed spec does not mistake another
spec's results for its own. Workers write the files themselves: on a cluster,
OUT must be on a file system every worker sees.

dask does the scheduling: a task lost with its worker is run again on another
(the scheduler's `allowed-failures`), and its files are replaced whole, so a
case never has two outcomes. At the end sweep_table.py collects the case files
into the table and the plots.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import itertools
import json
import re
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from contractile import results
from contractile.app import tasks
from contractile.app.run_case import (
    MODEL_OPTIONS,
    CompiledModels,
    OptionError,
    model_options,
    run_case,
    run_case_compiled,
)
from contractile.fullfield.build import mesh_levels
from contractile.fullfield.run import DEFAULT_MESH
from contractile.params import ParameterError
from contractile.reduced.ladder import DEFAULT_RUNG, UnknownRung, check_rung
from contractile.scene import (
    SCHEMA,
    SceneError,
    apply_overrides,
    read_raw,
    scene_from_dict,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

SPEC_KEYS = ("scene", "model", "set", "cases_per_task", "compiled", "options", "grid", "random")
RANDOM_KEYS = ("seed", "samples", "ranges")
ERROR_FILE = "error.json"
CASE_FILE = "case.json"
OUTCOME_FILES = {"result": results.RESULT_FILE, "limit": results.LIMIT_FILE, "error": ERROR_FILE}
_COMPILED = CompiledModels()  # this process's (a worker's): compiled once per structure, kept for the next tasks


class SpecError(ValueError):
    """A sweep spec that cannot describe a sweep; names the key at fault."""


@dataclass(frozen=True)
class Case:
    name: str
    values: dict  # dotted key -> value
    overrides: tuple[str, ...]  # the fixed ones, then the case's own, as --set takes them


@dataclass
class Spec:
    scene_raw: dict  # the base scene as read, before any override
    model: str
    options: dict
    keys: tuple[str, ...]  # the swept keys, in column order
    cases: list[Case] = field(default_factory=list)
    cases_per_task: int = 1
    source: str = ""  # the spec's text, kept beside the results
    compiled: bool = True  # reduced cases on the compiled path (run_case.run_case_compiled); false: all on the Python path


# --- reading a spec ----------------------------------------------------------
def _toml_literal(key: str, value: object) -> str:
    """A value as --set parses it (a TOML literal)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if not np.isfinite(value):
            raise SpecError(f"{key}: the value {value!r} is not finite")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    raise SpecError(f"{key}: a value must be a number, a boolean or a string, got {value!r}")


def _check_key(key: str, raw: dict) -> None:
    """A swept key must be a scene key: section.key, or zones.I.key of an existing zone."""
    parts = key.split(".")
    if len(parts) == 2 and parts[0] in SCHEMA and parts[0] != "zone" and parts[1] in SCHEMA[parts[0]]:
        return
    zones = raw.get("zones", [])
    if len(parts) == 3 and parts[0] == "zones":
        if not parts[1].isdigit() or int(parts[1]) >= len(zones):
            raise SpecError(f"{key}: the scene has no zone {parts[1]} (it has {len(zones)})")
        if parts[2] in SCHEMA["zone"]:
            return
        raise SpecError(f"{key} is not a scene key; a zone takes {', '.join(SCHEMA['zone'])}")
    section = parts[0]
    if section in SCHEMA and section != "zone" and len(parts) == 2:
        raise SpecError(f"{key} is not a scene key; {section} takes {', '.join(SCHEMA[section])}")
    raise SpecError(f"{key} is not a scene key: give section.key ({', '.join(s for s in SCHEMA if s != 'zone')}) "
                    "or zones.I.key")


def _grid_values(key: str, entry: object) -> list:
    """A list of values, or {start, stop, num} (num values, both ends included)."""
    if isinstance(entry, list):
        if not entry:
            raise SpecError(f"grid.{key}: the list of values is empty")
        return list(entry)
    if isinstance(entry, dict):
        if set(entry) != {"start", "stop", "num"}:
            raise SpecError(f"grid.{key}: a range takes start, stop and num; got {', '.join(entry) or 'nothing'}")
        num = entry["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SpecError(f"grid.{key}.num must be an integer >= 1, got {num!r}")
        for bound in ("start", "stop"):
            if isinstance(entry[bound], bool) or not isinstance(entry[bound], (int, float)):
                raise SpecError(f"grid.{key}.{bound} must be a number, got {entry[bound]!r}")
        return [float(v) for v in np.linspace(entry["start"], entry["stop"], num)]
    raise SpecError(f"grid.{key} must be a list of values or {{start, stop, num}}, got {entry!r}")


def _random_design(table: object) -> tuple[list[str], list[tuple]]:
    if not isinstance(table, dict):
        raise SpecError(f"random must be a table (seed, samples, ranges), got {table!r}")
    for key in table:
        if key not in RANDOM_KEYS:
            raise SpecError(f"random.{key} is not a spec key; random takes {', '.join(RANDOM_KEYS)}")
    seed, samples, ranges = table.get("seed"), table.get("samples"), table.get("ranges")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise SpecError(f"random.seed must be an integer (the design is reproducible), got {seed!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SpecError(f"random.samples must be an integer >= 1, got {samples!r}")
    if not isinstance(ranges, dict) or not ranges:
        raise SpecError("random.ranges must be a table of key = [low, high]")
    for key, bounds in ranges.items():
        if (not isinstance(bounds, list) or len(bounds) != 2
                or any(isinstance(b, bool) or not isinstance(b, (int, float)) for b in bounds) or bounds[0] > bounds[1]):
            raise SpecError(f"random.ranges.{key} must be [low, high] with low <= high, got {bounds!r}")
    rng = np.random.default_rng(seed)
    keys = list(ranges)
    draws = rng.uniform([ranges[k][0] for k in keys], [ranges[k][1] for k in keys], size=(samples, len(keys)))
    return keys, [tuple(float(v) for v in row) for row in draws]


def _label(value: object) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]", "_", text)


def case_name(values: dict, identity: dict) -> str:
    """Readable (the last part of each key and its value) and unique (a hash of what
    decides the result: `identity` and the values)."""
    digest = hashlib.sha256(json.dumps({**identity, "values": values}, sort_keys=True).encode()).hexdigest()[:10]
    readable = "__".join(f"{key.split('.')[-1]}={_label(value)}" for key, value in values.items())
    return f"{readable[:180]}-{digest}"  # a file name has 255 bytes at most


def _scene_raw(name: object, spec_dir: Path) -> dict:
    if not isinstance(name, str) or not name:
        raise SpecError(f"scene must be a catalog name or a scene file, got {name!r}")
    beside = spec_dir / name
    try:
        return read_raw(str(beside) if beside.is_file() else name)
    except SceneError as err:
        raise SpecError(f"scene: {err}") from None


def _options(model: object, options: object, scene) -> dict:
    """The model's options as `contractile run` checks them, and its mesh level or rung."""
    if model not in MODEL_OPTIONS:
        raise SpecError(f"model must be one of {', '.join(MODEL_OPTIONS)}, got {model!r}")
    if not isinstance(options, dict):
        raise SpecError(f"options must be a table, got {options!r}")
    try:
        options = model_options(model, options)
    except OptionError as err:
        raise SpecError(f"options: {err}".replace("--", "")) from None
    if model == "fullfield":
        if options.get("mesh", DEFAULT_MESH) not in mesh_levels(scene):
            raise SpecError(f"options.mesh = {options['mesh']!r} does not serve scene {scene.name!r}; "
                            f"choose one of {', '.join(mesh_levels(scene))}")
    else:
        try:
            check_rung(options.get("rung", DEFAULT_RUNG), 1)
        except UnknownRung as err:
            raise SpecError(f"options.rung: {err}") from None
    return options


def read_spec(path: Path) -> Spec:
    """Read and check a spec; every case is known (named, its overrides written) before any runs."""
    path = Path(path)
    try:
        text = path.read_text()
        table = tomllib.loads(text)
    except OSError as err:
        raise SpecError(f"{path}: {err.strerror}") from None
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    for key in table:
        if key not in SPEC_KEYS:
            raise SpecError(f"{key} is not a spec key; a spec takes {', '.join(SPEC_KEYS)}")
    for key in ("scene", "model"):
        if key not in table:
            raise SpecError(f"{key} is required")
    raw = _scene_raw(table["scene"], path.parent)
    fixed = table.get("set", [])
    if not isinstance(fixed, list) or not all(isinstance(s, str) for s in fixed):
        raise SpecError(f"set must be a list of \"dotted.key=value\" strings, got {fixed!r}")
    try:
        base_raw = apply_overrides(copy.deepcopy(raw), fixed)
        base = scene_from_dict(copy.deepcopy(base_raw))
    except SceneError as err:
        raise SpecError(f"the base scene (scene and set): {err}") from None
    options = _options(table["model"], table.get("options", {}), base)
    per_task = table.get("cases_per_task", 1)
    if isinstance(per_task, bool) or not isinstance(per_task, int) or per_task < 1:
        raise SpecError(f"cases_per_task must be an integer >= 1, got {per_task!r}")
    compiled = table.get("compiled", True)
    if not isinstance(compiled, bool):
        raise SpecError(f"compiled must be true or false, got {compiled!r}")
    if "compiled" in table and table["model"] != "reduced":
        raise SpecError("compiled chooses the reduced model's path; the full field has one")

    grid = table.get("grid", {})
    if not isinstance(grid, dict):
        raise SpecError(f"grid must be a table of key = values, got {grid!r}")
    grid_keys, grid_values = list(grid), [_grid_values(k, v) for k, v in grid.items()]
    random_keys, random_rows = _random_design(table["random"]) if "random" in table else ([], [()])
    keys = grid_keys + random_keys
    if not keys:
        raise SpecError("nothing to vary: give a [grid] or a [random] table")
    if len(set(keys)) < len(keys):
        raise SpecError(f"a key is both in grid and in random.ranges: {sorted(k for k in keys if keys.count(k) > 1)[0]}")
    for key in keys:
        _check_key(key, base_raw)
    identity = {"scene": raw, "set": fixed, "model": table["model"], "options": options}
    cases, names = [], set()
    for combination in itertools.product(*grid_values, random_rows):
        values = dict(zip(keys, [*combination[:-1], *combination[-1]]))
        name = case_name(values, identity)
        if name in names:
            raise SpecError(f"two cases have the same values ({name}): a value is repeated in the grid")
        names.add(name)
        cases.append(Case(name, values, (*fixed, *(f"{k}={_toml_literal(k, v)}" for k, v in values.items()))))
    return Spec(raw, table["model"], options, tuple(keys), cases, per_task, text, compiled)


# --- one task ------------------------------------------------------------------
def finished(case_dir: Path) -> str | None:
    """The outcome a case folder holds ("result" or "limit"), None if it must run (case.json, written
    last, missing too: the run was killed before it could say which path ran the case)."""
    if not (case_dir / CASE_FILE).exists():
        return None
    for outcome in ("result", "limit"):
        if (case_dir / OUTCOME_FILES[outcome]).exists():
            return outcome
    return None


def run_cases(cases: list[Case], scene_raw: dict, model: str, options: dict, out_dir: str,
              compiled: bool = True) -> list[dict]:
    """A task: run each case as `contractile run` would, into out_dir/NAME (a reduced case on the
    compiled path, run_case.run_case_compiled). A case that fails records why in error.json, and
    the task goes on with the next. case.json, written last, says which path ran it."""
    records, canonical = [], _canonical(scene_raw) if model == "reduced" and compiled else None
    for case in cases:
        case_dir = Path(out_dir) / case.name
        start, cpu = time.perf_counter(), time.process_time()
        case_dir.mkdir(parents=True, exist_ok=True)
        (case_dir / ERROR_FILE).unlink(missing_ok=True)
        for partial in case_dir.glob(".*"):  # a temporary file of a run killed mid-write (results.write_file_atomic)
            partial.unlink()
        path = {}
        try:
            scene = scene_from_dict(apply_overrides(copy.deepcopy(scene_raw), list(case.overrides)))
            if model == "reduced" and compiled:
                outcome, _, _, path = run_case_compiled(scene, case_dir, options, _COMPILED, canonical)
            else:
                outcome, _, _ = run_case(model, scene, case_dir, options)
            error = None
        except Exception as err:  # recorded, not raised: one bad case must not stop the sweep
            outcome, error = "error", {"error": f"{type(err).__name__}: {err}", "kind": _error_kind(err),
                                       "traceback": traceback.format_exc(limit=-3)}
            results.clear_outputs(case_dir)
            results.write_json_atomic(case_dir / ERROR_FILE, {"name": case.name, "values": case.values, **error})
        results.write_json_atomic(case_dir / CASE_FILE, {"name": case.name, "values": case.values, "set": list(case.overrides),
                                                         "model": model, "options": options, **path})
        records.append({"name": case.name, "outcome": outcome, "wall_s": time.perf_counter() - start,
                        "cpu_s": time.process_time() - cpu, "error": error and error["error"], **path})
    return records


def _canonical(scene_raw: dict):
    """The spec's scene as read: what the compiled models are built from (run_case.CompiledModels)."""
    try:
        return scene_from_dict(copy.deepcopy(scene_raw))
    except SceneError:  # it needs the spec's fixed overrides: each structure is built from its first case
        return None


def _error_kind(err: Exception) -> str:
    """The exit status `contractile run` would give, in words (app/cli.py)."""
    if isinstance(err, (SceneError, ParameterError, results.SceneNotModelled, OptionError)):
        return "bad input"
    if isinstance(err, (results.RunFailed, results.ResultError)):
        return "run failed"
    return "error"


# --- the sweep -----------------------------------------------------------------
def connect(scheduler: str | None, workers: int | None):
    """A dask Client: on the scheduler at `scheduler`, else on a LocalCluster of `workers`
    processes with one thread each (default: one per core), whose scheduler's and workers' scratch
    folders (dask's temporary-directory, else a dask-scratch-space left in the system's temporary
    folder) are in a temporary folder of ours. Returns (client, close): close() shuts the client
    and the local cluster and removes that folder; a failed start undoes what it had started."""
    import dask
    from dask.distributed import Client, LocalCluster

    with contextlib.ExitStack() as opened:
        if scheduler:
            client = opened.enter_context(Client(scheduler))
        else:
            scratch = opened.enter_context(tempfile.TemporaryDirectory(prefix="contractile_dask_",
                                                                       ignore_cleanup_errors=True))
            # No memory limit: the tasks hold no dask data to spill, and a large solve (a full field at
            # paper takes GBs) must not be killed by the nanny for the share of the machine it was given.
            with dask.config.set({"temporary-directory": scratch}):
                cluster = opened.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                            dashboard_address=":0", memory_limit=0))
            client = opened.enter_context(Client(cluster))
        return client, opened.pop_all().close


def run(spec: Spec, out_dir: Path, client, log=print) -> list[dict]:
    """Submit the cases not finished in out_dir; return the records of those that ran
    (the finished ones are left as they are)."""
    cases_dir = Path(out_dir) / "cases"
    cases_dir.mkdir(parents=True, exist_ok=True)
    results.write_file_atomic(Path(out_dir) / "spec.toml", lambda tmp: Path(tmp).write_text(spec.source))
    todo = tasks.pending(spec.cases, lambda case: finished(cases_dir / case.name) is not None, log, "cases",
                         "finished earlier (skipped)")
    batches = [todo[i:i + spec.cases_per_task] for i in range(0, len(todo), spec.cases_per_task)]
    outcomes = tasks.run_tasks(client, run_cases, batches, [batch[0].name for batch in batches], "case", "sweep", "case",
                               size=len, lines=_lines, scene_raw=spec.scene_raw, model=spec.model, options=spec.options,
                               out_dir=str(cases_dir.resolve()), compiled=spec.compiled)
    return [record for outcome in outcomes for record in _records(outcome)]


def _records(outcome: tasks.Outcome) -> list[dict]:
    """A task's case records; a lost task's cases stay unfinished (a rerun runs them)."""
    if outcome.error is None:
        return outcome.value
    return [{"name": case.name, "outcome": "lost", "error": outcome.error} for case in outcome.item]


def _lines(outcome: tasks.Outcome) -> list[str]:
    if outcome.error is not None:
        return [f"a task of {len(outcome.item)} case(s) lost: {outcome.error}; they will run on a rerun"]
    return [f"{record['name']}: {record['error']}" for record in outcome.value if record["outcome"] == "error"]
