"""The system spec (SPEC.toml): which membranes, which supply, which source protocol.

    [[membrane]]                 # one per finger; two for a two-finger gripper
    name = "finger"              # the SSP component's name
    scene = "circle-radial-fiber12"
    rung = "membrane"            # reduced.ladder
    nodes = 10

    [supply]
    dead_volume_mL = 10.0        # V0
    initial_pressure_Pa = 100.0  # the chamber at the start (default: the first membrane's scene pressure)

    [supply.restriction]         # laminar: a tube, G = π d⁴ / (128 μ L)
    diameter_mm = 1.0
    length_mm = 500.0

    [protocol]                   # piecewise constant from each time on (seconds)
    source_pressure_Pa = [[0.0, 100.0], [0.1, 200.0]]
    valve_opening = [[0.0, 1.0]]
    stop_s = 3.0

The source pressure starts, by default, at the chamber's initial pressure, and
the membranes' fields are held at their scenes' values (their FMUs' start
values): the circuit's pressure is the only input that changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from contractile.fmu.build import FMUBuildError, check_build
from contractile.reduced.run import SHEET_RUNG
from contractile.scene import load_scene
from contractile.system.supply import Restriction


class SystemSpecError(ValueError):
    """A system spec that cannot describe a circuit; the message names the key."""


@dataclass(frozen=True)
class Membrane:
    name: str
    scene_name: str
    rung: str
    nodes: int
    pressure_Pa: float | None = None  # the circuit's initial pressure, in place of the scene's

    @property
    def scene(self):
        """The scene at the circuit's initial pressure: the FMU's start value and the monolithic start."""
        overrides = [] if self.pressure_Pa is None else [f"load.pressure_Pa={self.pressure_Pa!r}"]
        return load_scene(self.scene_name, overrides)


def table_value(table, t: float) -> float:
    """A protocol table's value holding at t: that of its last (from time, value) entry at or before t."""
    out = table[0][1]
    for start, v in table:
        if start <= t + 1e-12:
            out = v
    return out


@dataclass(frozen=True)
class Protocol:
    source_pressure: tuple[tuple[float, float], ...]  # (from time [s], value [Pa gauge])
    valve_opening: tuple[tuple[float, float], ...]  # (from time [s], opening in [0, 1])
    stop_s: float

    def breaks(self) -> list[float]:
        """The times at which an input changes, inside (0, stop)."""
        times = {t for t, _ in self.source_pressure + self.valve_opening if 0.0 < t < self.stop_s}
        return sorted(times)

    def inputs_at(self, t: float) -> tuple[float, float]:
        return table_value(self.source_pressure, t), table_value(self.valve_opening, t)


@dataclass(frozen=True)
class SystemSpec:
    name: str
    membranes: tuple[Membrane, ...]
    dead_volume_m3: float
    restriction: Restriction
    initial_pressure_Pa: float
    protocol: Protocol
    fmi_version: int = 2

    @property
    def conductance(self) -> float:
        return self.restriction.conductance


def _number(table: dict, key: str, where: str, default=None, positive=True) -> float:
    value = table.get(key, default)
    if value is None:
        raise SystemSpecError(f"{where}.{key} is required")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SystemSpecError(f"{where}.{key} must be a finite number, got {value!r}")
    if positive and not value > 0:
        raise SystemSpecError(f"{where}.{key} must be > 0, got {value!r}")
    return float(value)


def _table(rows, key: str, low: float, high: float) -> tuple[tuple[float, float], ...]:
    if not (isinstance(rows, list) and rows and all(isinstance(r, list) and len(r) == 2 for r in rows)):
        raise SystemSpecError(f"protocol.{key} must be a list of [time_s, value] pairs, got {rows!r}")
    out = []
    for t, v in rows:
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in (t, v)):
            raise SystemSpecError(f"protocol.{key}: [{t!r}, {v!r}] is not a pair of finite numbers")
        if not low <= v <= high:
            raise SystemSpecError(f"protocol.{key}: {v!r} at t = {t!r} s must lie in [{low:g}, {high:g}]")
        out.append((float(t), float(v)))
    times = [t for t, _ in out]
    if times[0] != 0.0 or times != sorted(times) or len(set(times)) != len(times):
        raise SystemSpecError(f"protocol.{key} must start at t = 0 and its times increase, got {times}")
    return tuple(out)


def parse_spec(data: dict, name: str = "circuit") -> SystemSpec:
    known = {"membrane", "supply", "protocol", "name", "fmi"}
    unknown = set(data) - known
    if unknown:
        raise SystemSpecError(f"unknown key(s) {', '.join(sorted(unknown))}: a system spec has {', '.join(sorted(known))}")
    rows = data.get("membrane")
    if not (isinstance(rows, list) and rows):
        raise SystemSpecError("the spec needs at least one [[membrane]] table")
    membranes = []
    for k, row in enumerate(rows):
        where = f"membrane[{k}]"
        rung = row.get("rung", "membrane")
        nodes = row.get("nodes", 10)
        scene_name = row.get("scene")
        if not isinstance(scene_name, str):
            raise SystemSpecError(f"{where}.scene must name a catalog scene")
        if rung == SHEET_RUNG:  # the monolithic reference (system/monolithic.py) is the 1D rungs' DAE
            raise SystemSpecError(f"{where}: the system carries the 1D rungs (cap, membrane, shell), whose DAE is its "
                                  "monolithic reference; the sheet rung's FMU runs in a host on its own "
                                  "(contractile fmu build)")
        membrane = Membrane(row.get("name", f"membrane{k + 1}" if len(rows) > 1 else "membrane"), scene_name, rung, nodes)
        try:
            check_build(membrane.scene, rung, nodes)  # a bad scene name is the scene's own error
        except FMUBuildError as err:
            raise SystemSpecError(f"{where}: {err}") from None
        membranes.append(membrane)
    names = [m.name for m in membranes]
    if len(set(names)) != len(names) or "supply" in names:
        raise SystemSpecError(f"membrane names must differ from each other and from 'supply', got {names}")
    supply = data.get("supply", {})
    restriction = supply.get("restriction", {})
    try:
        tube = Restriction(_number(restriction, "diameter_mm", "supply.restriction") * 1e-3,
                           _number(restriction, "length_mm", "supply.restriction") * 1e-3)
    except ValueError as err:
        raise SystemSpecError(str(err)) from None
    p0 = _number(supply, "initial_pressure_Pa", "supply", membranes[0].scene.load.pressure_Pa, positive=False)
    membranes = [Membrane(m.name, m.scene_name, m.rung, m.nodes, p0) for m in membranes]
    protocol = data.get("protocol", {})
    source = _table(protocol.get("source_pressure_Pa", [[0.0, p0]]), "source_pressure_Pa", -1e5, 1e7)
    valve = _table(protocol.get("valve_opening", [[0.0, 1.0]]), "valve_opening", 0.0, 1.0)
    stop = _number(protocol, "stop_s", "protocol", 3.0)
    fmi = data.get("fmi", 2)
    if fmi not in (2, 3):
        raise SystemSpecError(f"fmi must be 2 or 3, got {fmi!r}")
    return SystemSpec(data.get("name", name), tuple(membranes), _number(supply, "dead_volume_mL", "supply") * 1e-6,
                      tube, p0, Protocol(source, valve, stop), fmi)


def load_spec(path) -> SystemSpec:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SystemSpecError(f"no system spec at {path}") from None
    except tomllib.TOMLDecodeError as err:
        raise SystemSpecError(f"{path} is not valid TOML: {err}") from None
    return parse_spec(data, path.stem)
