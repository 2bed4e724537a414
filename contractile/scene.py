"""Scenes (docs/theory.md §6, §8): the TOML schema, the shipped catalog, --set overrides.

A scene file is read into plain dicts, overridden, then checked key by key
against SCHEMA; every error is a SceneError whose message starts with the
dotted key at fault. Scene files hold people's units (mm, kPa, MV/m); the
typed objects below convert to SI at their properties (`radius_m`, ...).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from contractile import inputs, regions
from contractile.fibers import ARCHITECTURES, AXISYMMETRIC_ARCHITECTURES
from contractile.law import FIELD_MODES
from contractile.params import Material, ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

DEFAULT_SCENE = "circle-circumferential-fiber12"
SHAPES = ("circle", "rectangle")


class SceneError(ValueError):
    """A scene file or override that cannot describe a run; names the key."""


# key -> (type, default); REQUIRED has no default. Types: float, bool, str.
REQUIRED = object()
SCHEMA: dict[str, dict[str, tuple[type, object]]] = {
    "geometry": {
        "shape": (str, REQUIRED),
        "radius_mm": (float, None),
        "length_mm": (float, None),
        "width_mm": (float, None),
        "thickness_mm": (float, 0.5),
    },
    "material": {
        "mu_kPa": (float, 10.0),
        "mu_feq_ratio": (float, None),  # default 1, or 0 for isotropic sheets
        "mu_fneq_ratio": (float, None),
        "eta_bar_s": (float, 0.25),
        "eps_mr": (float, 4.7),
        "eps_fr": (float, 2.7),
        "kappa_ratio": (float, 1e3),
    },
    "fibers": {
        "architecture": (str, REQUIRED),
        "angle_deg": (float, 0.0),
        "pattern": (str, None),
    },
    "load": {
        "pressure_Pa": (float, None),  # default: the shape's bias pressure
        "field_mode": (str, "true"),
    },
    "zone": {
        "region": (str, REQUIRED),
        "matrix_field_MV_per_m": (float, None),
        "fiber_field_MV_per_m": (float, None),
    },
    "protocol": {
        "steady": (bool, False),
        "activation_on_s": (float, 0.5),
        "end_s": (float, 3.5),
    },
}
# Keys the format once had and no model reads: each says which model would need it.
RETIRED = {
    "protocol.inertia": "every model is quasi-static (the full field, the reduced rungs, the FMU); a dynamic model "
                        "would need it, with a density",
    "protocol.density_kg_per_m3": "no model has inertia; a dynamic model would need it",
    "protocol.pressure_ramp_s": "every model's time protocol starts from the relaxed passive state under the bias "
                                "pressure; a model of the inflation in time would need it",
}
TOP_LEVEL = ("name", "description", "geometry", "material", "fibers", "load", "zones", "protocol")
BIAS_PRESSURE_PA = {"circle": 100.0, "rectangle": 50.0}
DEFAULT_SIZE_MM = {"radius_mm": 10.0, "length_mm": 40.0, "width_mm": 30.0}
MATERIAL_KEY_OF = {  # Material field -> (scene key, factor from scene units to SI)
    "mu_Pa": ("mu_kPa", 1e3),
    "mu_feq_ratio": ("mu_feq_ratio", 1.0),
    "mu_fneq_ratio": ("mu_fneq_ratio", 1.0),
    "eta_bar_s": ("eta_bar_s", 1.0),
    "eps_mr": ("eps_mr", 1.0),
    "eps_fr": ("eps_fr", 1.0),
    "kappa_ratio": ("kappa_ratio", 1.0),
}


# --- typed scene -----------------------------------------------------------
@dataclass(frozen=True)
class Geometry:
    shape: str
    thickness_mm: float
    radius_mm: float | None = None
    length_mm: float | None = None
    width_mm: float | None = None

    @property
    def thickness_m(self) -> float:
        return self.thickness_mm * 1e-3

    @property
    def radius_m(self) -> float:
        if self.shape != "circle":
            raise SceneError(f"geometry.radius_mm: a {self.shape} has no radius")
        return self.radius_mm * 1e-3

    @property
    def half_length_m(self) -> float:
        """Half the x extent (the radius of a disc)."""
        return (self.radius_mm if self.shape == "circle" else self.length_mm / 2) * 1e-3

    @property
    def half_width_m(self) -> float:
        """Half the y extent (the radius of a disc)."""
        return (self.radius_mm if self.shape == "circle" else self.width_mm / 2) * 1e-3


@dataclass(frozen=True)
class Fibers:
    architecture: str
    angle_deg: float = 0.0
    pattern: str | None = None


@dataclass(frozen=True)
class Load:
    pressure_Pa: float
    field_mode: str = "true"


@dataclass(frozen=True)
class Zone:
    region: str
    matrix_field_MV_per_m: float = 0.0
    fiber_field_MV_per_m: float = 0.0

    @property
    def matrix_field_V_per_m(self) -> float:
        return self.matrix_field_MV_per_m * 1e6

    @property
    def fiber_field_V_per_m(self) -> float:
        return self.fiber_field_MV_per_m * 1e6


@dataclass(frozen=True)
class Protocol:
    steady: bool = False
    activation_on_s: float = 0.5
    end_s: float = 3.5


@dataclass(frozen=True)
class Scene:
    name: str
    geometry: Geometry
    material_spec: dict  # the [material] section in scene units, defaults filled
    fibers: Fibers
    load: Load
    zones: tuple[Zone, ...] = ()
    protocol: Protocol = field(default_factory=Protocol)
    description: str = ""

    @property
    def material(self) -> Material:
        """The SI material parameters of this scene."""
        return Material(**{name: self.material_spec[key] * factor for name, (key, factor) in MATERIAL_KEY_OF.items()})

    @property
    def is_active(self) -> bool:
        return any(z.matrix_field_MV_per_m or z.fiber_field_MV_per_m for z in self.zones)

    @property
    def is_axisymmetric(self) -> bool:
        """Geometry, fibers and loads all invariant under rotation about the disc axis."""
        return (
            self.geometry.shape == "circle"
            and self.fibers.architecture in AXISYMMETRIC_ARCHITECTURES
            and all(z.region == "all" for z in self.zones)
        )

    def to_dict(self) -> dict:
        """The complete scene as TOML-ready nested dicts (scene units)."""
        geometry = {"shape": self.geometry.shape}
        for key in ("radius_mm", "length_mm", "width_mm", "thickness_mm"):
            if getattr(self.geometry, key) is not None:
                geometry[key] = getattr(self.geometry, key)
        fibers = {"architecture": self.fibers.architecture, "angle_deg": self.fibers.angle_deg}
        if self.fibers.pattern is not None:
            fibers["pattern"] = self.fibers.pattern
        return {
            "name": self.name,
            "description": self.description,
            "geometry": geometry,
            "material": dict(self.material_spec),
            "fibers": fibers,
            "load": {"pressure_Pa": self.load.pressure_Pa, "field_mode": self.load.field_mode},
            "zones": [
                {"region": z.region, "matrix_field_MV_per_m": z.matrix_field_MV_per_m, "fiber_field_MV_per_m": z.fiber_field_MV_per_m}
                for z in self.zones
            ],
            "protocol": {k: getattr(self.protocol, k) for k in SCHEMA["protocol"]},
        }

    def to_toml(self) -> str:
        return dumps_toml(self.to_dict())


# --- parsing -------------------------------------------------------------
def _typed(key: str, value: object, kind: type) -> object:
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{key} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise SceneError(f"{key} must be finite, got {value!r}")
        return float(value)
    if not isinstance(value, kind):
        raise SceneError(f"{key} must be a {kind.__name__}, got {value!r}")
    return value


def _section(raw: object, section: str, schema_name: str | None = None) -> dict:
    """Check one table's keys and types; fill the defaults that do not depend on others."""
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise SceneError(f"{section} must be a table, got {raw!r}")
    schema = SCHEMA[schema_name or section]
    for key in raw:
        if f"{section}.{key}" in RETIRED:
            raise SceneError(f"{section}.{key} is not a scene key: {RETIRED[f'{section}.{key}']}")
        if key not in schema:
            raise SceneError(f"{section}.{key} is not a scene key; {section} takes {', '.join(schema)}")
    out = {}
    for key, (kind, default) in schema.items():
        if key in raw:
            out[key] = _typed(f"{section}.{key}", raw[key], kind)
        elif default is REQUIRED:
            raise SceneError(f"{section}.{key} is required")
        else:
            out[key] = default
    return out


def _choice(key: str, value: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise SceneError(f"{key} must be one of {', '.join(allowed)}; got {value!r}")


def _positive(key: str, value: float) -> None:
    if value <= 0:
        raise SceneError(f"{key} must be > 0, got {value!r}")


def _geometry(raw: object) -> Geometry:
    g = _section(raw, "geometry")
    _choice("geometry.shape", g["shape"], SHAPES)
    needed = ("radius_mm",) if g["shape"] == "circle" else ("length_mm", "width_mm")
    for key in ("radius_mm", "length_mm", "width_mm"):
        if key in needed:
            if g[key] is None:
                g[key] = DEFAULT_SIZE_MM[key]
            _positive(f"geometry.{key}", g[key])
        elif g[key] is not None:
            raise SceneError(f"geometry.{key} is not a key of a {g['shape']}; it takes {', '.join(needed)}")
    _positive("geometry.thickness_mm", g["thickness_mm"])
    smallest = g["radius_mm"] if g["shape"] == "circle" else min(g["length_mm"], g["width_mm"]) / 2
    if g["thickness_mm"] >= smallest / 2:
        raise SceneError(
            f"geometry.thickness_mm = {g['thickness_mm']} is not a sheet: it must be less than half of "
            f"{'the radius' if g['shape'] == 'circle' else 'half the smaller side'} ({smallest} mm)"
        )
    return Geometry(**g)


def _fibers(raw: object, geometry: Geometry) -> Fibers:
    f = _section(raw, "fibers")
    _choice("fibers.architecture", f["architecture"], ARCHITECTURES)
    arch = f["architecture"]
    if arch in ("radial", "circumferential", "spiral") and geometry.shape != "circle":
        raise SceneError(f"fibers.architecture = {arch!r} needs a circle (geometry.shape = {geometry.shape!r})")
    if arch == "spiral" and not 0.0 <= f["angle_deg"] <= 90.0:
        raise SceneError(f"fibers.angle_deg of a spiral is measured from radial and must lie in [0, 90]; got {f['angle_deg']}")
    if arch in ("radial", "circumferential", "isotropic") and f["angle_deg"] != 0.0:
        raise SceneError(f"fibers.angle_deg has no meaning for {arch!r} fibers; leave it at 0")
    if arch == "patterned":
        if f["pattern"] is None:
            raise SceneError("fibers.pattern is required for patterned fibers: the region that holds them")
        _choice("fibers.pattern", f["pattern"], regions.regions_for(geometry.shape))
    elif f["pattern"] is not None:
        raise SceneError(f"fibers.pattern applies only to patterned fibers, not {arch!r}")
    return Fibers(**f)


def _material(raw: object, fibers: Fibers) -> dict:
    m = _section(raw, "material")
    isotropic = fibers.architecture == "isotropic"
    for key in ("mu_feq_ratio", "mu_fneq_ratio"):
        if m[key] is None:
            m[key] = 0.0 if isotropic else 1.0
        elif isotropic and m[key] != 0.0:
            raise SceneError(f"material.{key} must be 0 for fibers.architecture = 'isotropic' (no fibers); got {m[key]}")
    try:
        Material(**{name: m[key] * factor for name, (key, factor) in MATERIAL_KEY_OF.items()})
    except ParameterError as err:
        key = MATERIAL_KEY_OF[err.name][0]
        raise SceneError(f"material.{key} {err.requirement}, got {m[key]!r}") from None
    return m


def _load(raw: object, geometry: Geometry) -> Load:
    load = _section(raw, "load")
    if load["pressure_Pa"] is None:
        load["pressure_Pa"] = BIAS_PRESSURE_PA[geometry.shape]
    _choice("load.field_mode", load["field_mode"], FIELD_MODES)
    return Load(**load)


def _zones(raw: object, geometry: Geometry, fibers: Fibers) -> tuple[Zone, ...]:
    if raw is None:
        raw = []
    if not isinstance(raw, list):
        raise SceneError(f"zones must be an array of tables ([[zones]]), got {raw!r}")
    allowed = regions.regions_for(geometry.shape)
    zones = []
    for i, entry in enumerate(raw):
        z = _section(entry, f"zones[{i}]", "zone")
        _choice(f"zones[{i}].region", z["region"], allowed)
        if z["matrix_field_MV_per_m"] is None and z["fiber_field_MV_per_m"] is None:
            raise SceneError(f"zones[{i}] is empty: it sets neither matrix_field_MV_per_m nor fiber_field_MV_per_m")
        for key in ("matrix_field_MV_per_m", "fiber_field_MV_per_m"):
            z[key] = 0.0 if z[key] is None else z[key]
            problem = inputs.field_problem(z[key] * 1e6)
            if problem:
                raise SceneError(f"zones[{i}].{key} = {z[key]} MV/m {problem}")
        if fibers.architecture == "isotropic" and z["fiber_field_MV_per_m"] > 0:
            raise SceneError(f"zones[{i}].fiber_field_MV_per_m = {z['fiber_field_MV_per_m']} needs fibers, but fibers.architecture = 'isotropic'")
        zones.append(Zone(**z))
    X, Y = regions.sample_points(geometry.shape, geometry.half_length_m, geometry.half_width_m)
    masks = [regions.region_mask(z.region, X, Y, geometry.half_length_m, geometry.half_width_m) for z in zones]
    for i in range(len(zones)):
        for j in range(i):
            if (masks[i] & masks[j]).any():
                raise SceneError(f"zones[{i}].region {zones[i].region!r} overlaps zones[{j}].region {zones[j].region!r}")
    return tuple(zones)


def _protocol(raw: object) -> Protocol:
    p = _section(raw, "protocol")
    if p["activation_on_s"] < 0:
        raise SceneError(f"protocol.activation_on_s must be >= 0, got {p['activation_on_s']}")
    if p["end_s"] <= p["activation_on_s"]:
        raise SceneError(f"protocol.end_s = {p['end_s']} must be later than protocol.activation_on_s = {p['activation_on_s']}")
    return Protocol(**p)


def scene_from_dict(raw: dict) -> Scene:
    """Check a whole scene (nested dicts in scene units) and build the typed Scene."""
    if not isinstance(raw, dict):
        raise SceneError("a scene must be a TOML table")
    for key in raw:
        if key not in TOP_LEVEL:
            raise SceneError(f"{key} is not a scene key; a scene takes {', '.join(TOP_LEVEL)}")
    if "name" not in raw:
        raise SceneError("name is required")
    name = _typed("name", raw["name"], str)
    if not name:
        raise SceneError("name must not be empty")
    description = _typed("description", raw.get("description", ""), str)
    geometry = _geometry(raw.get("geometry"))
    fibers = _fibers(raw.get("fibers"), geometry)
    return Scene(
        name=name,
        description=description,
        geometry=geometry,
        material_spec=_material(raw.get("material"), fibers),
        fibers=fibers,
        load=_load(raw.get("load"), geometry),
        zones=_zones(raw.get("zones"), geometry, fibers),
        protocol=_protocol(raw.get("protocol")),
    )


# --- overrides -----------------------------------------------------------
def _parse_value(text: str) -> object:
    """A --set value as a TOML literal (10, 1e-3, true, "x"), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict, overrides: list[str]) -> dict:
    """Apply `dotted.key=value` overrides (zones indexed: zones.0.fiber_field_MV_per_m=10)."""
    for item in overrides:
        if "=" not in item:
            raise SceneError(f"--set {item!r}: expected dotted.key=value")
        path, text = item.split("=", 1)
        keys = path.strip().split(".")
        if not all(keys):
            raise SceneError(f"--set {item!r}: empty key")
        node = raw
        for depth, key in enumerate(keys[:-1]):
            where = ".".join(keys[: depth + 1])
            if isinstance(node, list):
                if not key.isdigit() or int(key) >= len(node):
                    raise SceneError(f"--set {path}: {where} is not an existing zone index (0..{len(node) - 1})")
                node = node[int(key)]
            elif isinstance(node, dict):
                if key == "zones":
                    node = node.setdefault(key, [])
                elif key in SCHEMA:
                    node = node.setdefault(key, {})
                elif key in node and isinstance(node[key], (dict, list)):
                    node = node[key]
                else:
                    raise SceneError(f"--set {path}: {where} is not a scene section")
            else:
                raise SceneError(f"--set {path}: {where} is not a scene section")
        if isinstance(node, list):
            raise SceneError(f"--set {path}: give a zone index and a key, e.g. zones.0.fiber_field_MV_per_m=10")
        node[keys[-1]] = _parse_value(text.strip())
    return raw


# --- files and catalog ---------------------------------------------------
def catalog_dir() -> Path:
    return Path(str(resources.files("contractile") / "catalog"))


def catalog_names() -> list[str]:
    return sorted(p.stem for p in catalog_dir().glob("*.toml"))


def read_raw(name_or_path: str) -> dict:
    """The raw TOML of a catalog scene name or a scene file path."""
    path = Path(name_or_path)
    if not path.is_file():
        path = catalog_dir() / f"{name_or_path}.toml"
        if not path.is_file():
            raise SceneError(f"unknown scene {name_or_path!r}: not a file and not in the catalog (see `contractile scenes list`)")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SceneError(f"{path}: not valid TOML: {err}") from None


def load_scene(name_or_path: str, overrides: list[str] | None = None) -> Scene:
    """Read, override and check a scene."""
    return scene_from_dict(apply_overrides(read_raw(name_or_path), list(overrides or [])))


# --- writing -------------------------------------------------------------
def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    raise TypeError(f"cannot write {value!r} to a scene file")


def dumps_toml(scene: dict) -> str:
    """Scene dicts as TOML in docs/theory.md §8's layout (tables, then [[zones]])."""
    lines = [f"name = {_toml_value(scene['name'])}"]
    if scene.get("description"):
        lines.append(f"description = {_toml_value(scene['description'])}")
    for section in ("geometry", "material", "fibers", "load", "protocol"):
        lines += ["", f"[{section}]"] + [f"{k} = {_toml_value(v)}" for k, v in scene[section].items()]
    for zone in scene["zones"]:
        lines += ["", "[[zones]]"] + [f"{k} = {_toml_value(v)}" for k, v in zone.items()]
    return "\n".join(lines) + "\n"
