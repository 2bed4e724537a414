"""result.json and limit.json (docs/theory.md §8), the one format both models write.

Files are written atomically (a temporary file in the same folder, then
os.replace), so a failed or interrupted run leaves no half-written result.
Values are SI; every key carries its unit in its name. NaN and Inf are
refused at writing time: a result is finite or absent (null, e.g. t63_s of a
steady run), never silently NaN.
"""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import tempfile
import zipfile
from importlib import metadata
from pathlib import Path

from contractile import __version__

RESULT_FILE = "result.json"
LIMIT_FILE = "limit.json"
LIMIT_EXIT_STATUS = 3

# key -> (kind, may be null). Kinds: "number", "string", "dict", "int".
RESULT_SCHEMA = {
    "scene": ("string", False),
    "model": ("string", False),
    "peak_deflection_m": ("number", False),
    "volume_m3": ("number", False),
    "twist_center_deg": ("number", False),
    "min_principal_stress_Pa": ("number", False),
    "centerline": ("dict", False),  # x_m, w_m (+ slope, curvature_per_m, twist_deg where known)
    "time": ("dict", True),  # t_s, peak_deflection_m when transient
    "t63_s": ("number", True),
    "t90_s": ("number", True),
    "instant_fraction": ("number", True),
    "wall_s": ("number", False),
    "size": ("dict", False),  # {"count": int, "unit": "dofs" | "states"}
    "versions": ("dict", False),
}
# Keys a result of this version writes and an earlier one did not (the committed references
# built before it): checked where present.
OPTIONAL_SCHEMA = {"viscous_tau_s": ("number", True)}
LIMIT_KINDS = {"snap-through": ("Pa", 1.0), "pull-in": ("MV/m", 1e-6)}  # display unit, factor from SI


class ResultError(ValueError):
    """A result that does not follow the format; names the key."""


class SceneNotModelled(ValueError):
    """A model cannot represent what the scene asks for (it says what and why)."""


class RunFailed(RuntimeError):
    """A model run stopped without a result and without a limit point."""


class LimitPointReached(Exception):
    """The load path met a limit point before the requested load (docs/theory.md §8).

    kind: "snap-through" (pressure maximum) or "pull-in" (voltage maximum);
    critical_load: the critical pressure [Pa] or nominal field [V/m];
    last_state: the quantities of the last converged state (result keys).
    """

    def __init__(self, kind: str, critical_load: float, last_state: dict, detail: str = ""):
        if kind not in LIMIT_KINDS:
            raise ValueError(f"limit point kind must be one of {tuple(LIMIT_KINDS)}, got {kind!r}")
        self.kind, self.critical_load, self.last_state, self.detail = kind, float(critical_load), last_state, detail
        super().__init__(self.line())

    @property
    def critical_unit_si(self) -> str:
        return "Pa" if self.kind == "snap-through" else "V/m"

    def line(self) -> str:
        unit, factor = LIMIT_KINDS[self.kind]
        return f"limit point: {self.kind} at {self.critical_load * factor:.6g} {unit}"


def versions() -> dict:
    """Versions of what produced a result, for reproducibility: read from the installed packages'
    metadata, so that a reduced run does not import scikit-fem to name its version."""
    return dict(_versions())


@functools.cache
def _versions() -> dict:
    out = {"contractile": __version__, "python": platform.python_version()}
    for name in ("numpy", "scipy", "casadi", "scikit-fem"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:  # the reduced model needs no scikit-fem
            pass
    return out


def _check_finite(value: object, where: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ResultError(f"{where} is {value}: a result must be finite")
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}")
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")


def validate_result(result: dict) -> None:
    """Raise ResultError naming the first key that breaks RESULT_SCHEMA."""
    schema = RESULT_SCHEMA | {k: v for k, v in OPTIONAL_SCHEMA.items() if k in result}
    for key, (kind, nullable) in schema.items():
        if key not in result:
            raise ResultError(f"result key {key} is missing")
        value = result[key]
        if value is None:
            if not nullable:
                raise ResultError(f"result key {key} must not be null")
            continue
        ok = {
            "number": isinstance(value, (int, float)) and not isinstance(value, bool),
            "string": isinstance(value, str),
            "dict": isinstance(value, dict),
        }[kind]
        if not ok:
            raise ResultError(f"result key {key} must be a {kind}, got {value!r:.80}")
        _check_finite(value, key)
    for key in ("x_m", "w_m"):
        if key not in result["centerline"]:
            raise ResultError(f"result key centerline.{key} is missing")
    if result["time"] is not None:
        for key in ("t_s", "peak_deflection_m"):
            if key not in result["time"]:
                raise ResultError(f"result key time.{key} is missing")
    size = result["size"]
    if not isinstance(size.get("count"), int) or size.get("unit") not in ("dofs", "states"):
        raise ResultError(f"result key size must be {{'count': int, 'unit': 'dofs'|'states'}}, got {size!r}")


def to_json(value: object) -> object:
    """numpy arrays and scalars to plain lists and floats."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, dict):
        return {k: to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    return value


def write_file_atomic(path: Path, write) -> Path:
    """Call write(tmp_path) on a temporary file beside `path`, then os.replace it
    into place: readers see the old file or the whole new one, never a part.
    The file gets the usual permissions (0666 less the umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_zip_atomic(path: Path, root: Path) -> Path:
    """Zip every file under `root` (deflated, named relative to it, in sorted order) to `path`
    atomically: an FMU or an SSP is whole or absent, never half-written."""
    def write(tmp):
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
            for file in sorted(Path(root).rglob("*")):
                if file.is_file():
                    archive.write(file, file.relative_to(root).as_posix())
    return write_file_atomic(path, write)


def write_json_atomic(path: Path, data: dict) -> Path:
    """Write JSON to `path` atomically; NaN and Inf are refused."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    return write_file_atomic(path, lambda tmp: Path(tmp).write_text(text))


def write_result(out_dir: Path, result: dict) -> Path:
    result = to_json(result)
    validate_result(result)
    return write_json_atomic(Path(out_dir) / RESULT_FILE, result)


def read_result(path: Path) -> dict:
    """Read and check a result.json (a file or the folder holding one)."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULT_FILE
    result = json.loads(path.read_text())
    validate_result(result)
    return result


def clear_outputs(out_dir: Path) -> None:
    """Remove the result.json and limit.json of an earlier run in `out_dir`, so
    that what a run leaves there is its own outcome and nothing else."""
    for name in (RESULT_FILE, LIMIT_FILE):
        (Path(out_dir) / name).unlink(missing_ok=True)


def write_limit(out_dir: Path, scene: str, model: str, limit: LimitPointReached) -> Path:
    unit, factor = LIMIT_KINDS[limit.kind]
    data = {
        "scene": scene,
        "model": model,
        "kind": limit.kind,
        "critical_load": limit.critical_load,
        "critical_load_unit": limit.critical_unit_si,
        "critical_load_display": f"{limit.critical_load * factor:.6g} {unit}",
        "detail": limit.detail,
        "last_state": to_json(limit.last_state),
        "versions": versions(),
    }
    _check_finite(data, "limit")
    return write_json_atomic(Path(out_dir) / LIMIT_FILE, data)
