"""`contractile system run`: the SSP in a co-simulation engine, and the exchange's stability estimate.

The engine is ecos (the `ecospy` package, `pip install "contractile[system]"`):
it reads the SSP, instantiates the FMUs, applies their parameter sets and
steps them at a fixed communication step, exchanging the connected values
after every step (Jacobi; ecos offers no other order). The source protocol,
which SSP 1.0 cannot express, is the SSP's org.contractile.protocol
annotation, applied by an ecos listener at the start of the step at its time. Where ecos cannot serve (a
Gauss–Seidel order, a step iterated with get/set FMU state), run_fmpy is a
small master of our own on fmpy, reading the same SSP.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lxml import etree

from contractile.fmu.host import open_fmu
from contractile.system import stability
from contractile.system.spec import table_value
from contractile.system.ssp import SSD, read_protocol

SSD_NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
MEMBRANE_OUTPUTS = ("volume", "peak_deflection")


class EngineMissing(RuntimeError):
    """The co-simulation engine is not installed."""


class CouplingFailed(RuntimeError):
    """The co-simulation left the models' domain (an FMU refused a value): the exchange diverged."""


@dataclass
class System:
    """What a run needs from the SSP: components (name → FMU path in the archive), their parameter
    values, the connections (start element, connector, end element, connector) and the protocol."""

    components: dict
    parameters: dict
    connections: list
    protocol: dict

    @property
    def membranes(self) -> list[str]:
        return [name for name in self.components if name != "supply"]


def read_system(ssp_path) -> System:
    with zipfile.ZipFile(ssp_path) as archive:
        doc = etree.fromstring(archive.read(SSD))
    components, parameters = {}, {}
    for c in doc.iterfind(".//ssd:Component", SSD_NS):
        components[c.get("name")] = c.get("source")
        parameters[c.get("name")] = {p.get("name"): float(p[0].get("value"))
                                     for p in c.iterfind(".//ssv:Parameter", SSD_NS)}
    connections = [(k.get("startElement"), k.get("startConnector"), k.get("endElement"), k.get("endConnector"))
                   for k in doc.iterfind(".//ssd:Connection", SSD_NS)]
    return System(components, parameters, connections, read_protocol(ssp_path))


def protocol_actions(system: System, step: float) -> list[tuple[float, str, float]]:
    """(time, 'component::variable', value) for every change of the protocol; a change must fall on
    a communication point (the engine applies it at the step that starts there)."""
    actions = []
    for key, target in system.protocol["inputs"].items():
        for t, v in system.protocol[key]:
            if abs(t / step - round(t / step)) > 1e-6:
                raise ValueError(f"the protocol's {key} changes at t = {t} s, not a multiple of the step {step} s")
            actions.append((t, target.replace(".", "::"), v))
    return sorted(actions)


def _load_ecospy():
    """ecospy, its binaries' TBB (the `tbb` package puts libtbb in the environment's lib) found first."""
    try:
        import ecospy
    except OSError:
        tbb = Path(sys.prefix, "lib", "libtbb.so.12")
        if not tbb.exists():
            raise EngineMissing("ecospy cannot load its library (libtbb.so.12 missing): pip install tbb") from None
        ctypes.CDLL(str(tbb), mode=ctypes.RTLD_GLOBAL)
        import ecospy
    except ModuleNotFoundError:
        raise EngineMissing('the co-simulation engine ecos is not installed: pip install "contractile[system]"') from None
    return ecospy


def _series(system: System) -> list[str]:
    names = ["supply::pressure", "supply::source_pressure", "supply::valve_opening"]
    return names + [f"{m}::{o}" for m in system.membranes for o in MEMBRANE_OUTPUTS]


def run_ecos(ssp_path, step: float, until: float) -> dict:
    """The SSP in ecos at communication step `step` to `until` [s]: each series sampled at every step."""
    ecospy = _load_ecospy()
    system = read_system(ssp_path)
    names = _series(system)
    rows = []
    ecospy.EcosLib.set_log_level("err")

    actions = protocol_actions(system, step)
    pending = [a for a in actions if a[0] > 0]

    class Record(ecospy.SimulationListener):
        """Applies the protocol's changes at the step that starts at their time (ecospy's scenario
        actions did not apply here, measured with 0.7.2), and records every series after each step."""

        def pre(self, info):
            while pending and pending[0][0] <= info.time + 1e-9 * max(1.0, info.time):
                _, target, value = pending.pop(0)
                sim.set_real(target, value)

        def post(self, info):
            rows.append([info.time] + [sim.get_real(n) for n in names])

    steps = int(round(until / step))
    # ecos unpacks an SSP archive into an ecos_ssp_* folder of the system's temporary folder and
    # leaves it there; given an unpacked folder it reads that in place, and ours goes when the run ends
    with tempfile.TemporaryDirectory(prefix="contractile_ssp_") as unpacked, \
            ecospy.EcosSimulation(ssp_path=_unpacked(ssp_path, unpacked), step_size=step) as sim:
        for _, target, value in (a for a in actions if a[0] == 0):
            sim.set_real(target, value)
        sim.add_listener("record", Record())
        if not sim.init():
            raise CouplingFailed(f"ecos could not initialize the system: {ecospy.EcosLib.get_last_error()}")
        rows.insert(0, [0.0] + [sim.get_real(n) for n in names])
        sim.step(steps)
        sim.terminate()
    return _as_result(np.array(rows), names)


def _unpacked(ssp_path, folder: str) -> str:
    """The SSP archive's files extracted into `folder`: its path."""
    with zipfile.ZipFile(ssp_path) as archive:
        archive.extractall(folder)
    return folder


def _as_result(values: np.ndarray, names: list[str]) -> dict:
    out = {"t_s": values[:, 0]}
    for k, n in enumerate(names):
        out[n.replace("::", ".")] = values[:, k + 1]
    return out


class _Slave:
    """One FMU instance in fmpy with the few calls the master makes (FMI 2)."""

    def __init__(self, path: Path, name: str, parameters: dict):
        self._opened = open_fmu(path, instance=name)
        self.md, self.fmu = self._opened.description, self._opened.slave
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        try:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
            for k, v in parameters.items():
                self.fmu.setReal([self.vr[k]], [v])
        except BaseException:
            self._opened.close()
            raise

    def get(self, name: str) -> float:
        return self.fmu.getReal([self.vr[name]])[0]

    def set(self, name: str, value: float) -> None:
        self.fmu.setReal([self.vr[name]], [value])

    def derivative(self, unknown: str, known: str) -> float:
        return self.fmu.getDirectionalDerivative([self.vr[unknown]], [self.vr[known]], [1.0])[0]

    def free(self):
        """Terminate and free; the unpacked folder goes even when a failed instance refuses terminate."""
        try:
            self.fmu.terminate()
        finally:
            self._opened.close()


def _open(system: System, ssp_path, workdir: Path) -> dict:
    """A slave per component; if one fails to open, those opened before it are freed."""
    with zipfile.ZipFile(ssp_path) as archive:
        archive.extractall(workdir)
    slaves = {}
    try:
        for name, src in system.components.items():
            slaves[name] = _Slave(workdir / src, name, system.parameters.get(name, {}))
    except BaseException:
        _free(slaves)
        raise
    return slaves


def _free(slaves: dict) -> None:
    """Free every slave, each one even if an earlier one raised (the first error is raised after)."""
    with contextlib.ExitStack() as stack:
        for s in slaves.values():
            stack.callback(s.free)


def _start(slaves: dict, system: System, protocol_inputs) -> None:
    sup = slaves["supply"]
    for key, target in system.protocol["inputs"].items():
        sup.set(target.split(".")[1], protocol_inputs[key])
    for s in slaves.values():
        s.fmu.exitInitializationMode()


SCHEMES = ("jacobi", "gauss-seidel", "iterated")


def run_fmpy(ssp_path, step: float, until: float, scheme: str = "jacobi", tolerance: float = 1e-9,
             max_iterations: int = 20) -> dict:
    """The SSP with our master on fmpy. jacobi: every FMU steps on the values of the last
    communication point (as ecos); gauss-seidel: the supply steps first, the membranes on its new
    pressure; iterated: each step repeated from the saved FMU states until the volumes the supply
    held and those the membranes reached agree (relative `tolerance`), the next volume by Newton with
    the membranes' compliance dV/dp and the supply's dp/dV from their directional derivatives; both
    hold the step's end values (an implicit exchange)."""
    if scheme not in SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    system = read_system(ssp_path)
    names = _series(system)
    links = [(a, b, c, d) for a, b, c, d in system.connections]
    to_membrane = [(c, d) for a, b, c, d in links if a == "supply"]  # supply.pressure → membrane.pressure
    to_supply = [(a, b, d) for a, b, c, d in links if c == "supply"]  # membrane.volume → supply.<volume input>
    actions = protocol_actions(system, step)
    steps = int(round(until / step))
    iterations = []
    with tempfile.TemporaryDirectory() as tmp:
        slaves = _open(system, ssp_path, Path(tmp))
        sup = slaves["supply"]
        try:
            protocol = {key: table_value(system.protocol[key], 0.0) for key in system.protocol["inputs"]}
            _start(slaves, system, protocol)

            def read():
                return [slaves[n.split("::")[0]].get(n.split("::")[1]) for n in names]

            def push_pressure(p):
                for m, port in to_membrane:
                    slaves[m].set(port, p)

            def push_volumes(values):
                for (m, port, target), v in zip(to_supply, values):
                    sup.set(target, v)

            def step_all(t, members):
                for s in members:
                    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)

            rows = [[0.0] + read()]
            membranes = [slaves[m] for m, _ in to_membrane]
            for j in range(steps):
                t = j * step
                for when, target, value in actions:
                    if abs(when - t) < 1e-9 * max(1.0, t):
                        sup.set(target.split("::")[1], value)
                volumes = [slaves[m].get(port) for m, port, _ in to_supply]
                if scheme == "jacobi":
                    push_pressure(sup.get("pressure"))
                    push_volumes(volumes)
                    step_all(t, [sup, *membranes])
                elif scheme == "gauss-seidel":
                    push_volumes(volumes)
                    step_all(t, [sup])
                    push_pressure(sup.get("pressure"))
                    step_all(t, membranes)
                else:
                    iterations.append(_iterated_step(sup, membranes, to_supply, t, step, volumes, tolerance,
                                                     max_iterations))
                row = [(j + 1) * step] + read()
                if not all(math.isfinite(v) for v in row):
                    raise CouplingFailed(f"a value is not finite at t = {row[0]:g} s")
                rows.append(row)
        except Exception as err:
            if type(err).__name__ == "FMICallException" or isinstance(err, CouplingFailed):
                why = "" if isinstance(err, CouplingFailed) else " (an FMU refused a value the exchange produced)"
                raise CouplingFailed(f"{scheme} exchange at step {step:g} s failed at t = {len(rows) * step:.4g} s: "
                                     f"{err}{why}") from None
            raise
        finally:
            _free(slaves)
    result = _as_result(np.array(rows), names)
    if iterations:
        result["iterations"] = np.array(iterations)
    return result


def _iterated_step(sup, membranes, to_supply, t, step, volumes, tolerance, max_iterations) -> int:
    """One step repeated from the saved states to a consistent end (see run_fmpy): the iterations it took."""
    saved = [(s, s.fmu.getFMUstate()) for s in (sup, *membranes)]
    guess = np.array(volumes)
    try:
        for k in range(1, max_iterations + 1):
            for (m, port, target), v in zip(to_supply, guess):
                sup.set(target, v)
            sup.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
            p = sup.get("pressure")
            dp_dv = [sup.derivative("pressure", target) for _, _, target in to_supply]
            reached, compliance = [], []
            for s in membranes:
                s.set("pressure", p)
                s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
                reached.append(s.get("volume"))
                compliance.append(s.derivative("volume", "pressure"))
            residual = np.array(reached) - guess
            if np.all(np.abs(residual) <= tolerance * np.maximum(np.abs(guess), 1e-12)):
                return k
            # Newton on r(V) = V_reached(p(V)) − V, with dV_reached/dV = C_i dp/dV_j
            jac = np.outer(compliance, dp_dv) - np.eye(len(guess))
            guess = guess - np.linalg.solve(jac, residual)
            for s, state in saved:
                s.fmu.setFMUstate(state)
        raise CouplingFailed(f"the iterated step at t = {t:g} s did not converge in {max_iterations} iterations")
    finally:
        for s, state in saved:
            s.fmu.freeFMUstate(state)


def estimate(ssp_path) -> dict:
    """The coupling's numbers at the start (stability module): the membranes' compliance dV/dp from their
    FMUs' directional derivatives, the ratio a, and the shortest stable step of each explicit scheme with
    the valve as the protocol opens it (and shut, if it ever shuts)."""
    system = read_system(ssp_path)
    with tempfile.TemporaryDirectory() as tmp:
        slaves = _open(system, ssp_path, Path(tmp))
        try:
            _start(slaves, system, {key: table_value(system.protocol[key], 0.0) for key in system.protocol["inputs"]})
            compliance = sum(slaves[m].derivative("volume", "pressure") for m in system.membranes)
            volume_m = sum(slaves[m].get("volume") for m in system.membranes)
            pressure = slaves["supply"].get("pressure")
        finally:
            _free(slaves)
    theta = system.parameters["supply"]
    p_abs = theta["atmospheric_pressure"] + pressure
    volume = theta["dead_volume"] + volume_m
    a = stability.coupling_ratio(p_abs, compliance, volume)
    openings = sorted({v for _, v in system.protocol["valve_opening"]})
    out = {"compliance_m3_per_Pa": compliance, "chamber_volume_m3": volume, "coupling_ratio": a,
           "smallest_stable_step_s": {}}
    for scheme in stability.SCHEMES:
        out["smallest_stable_step_s"][scheme] = max(
            stability.smallest_stable_step(a, theta["conductance"], s, p_abs, volume, scheme) for s in openings)
    out["relaxation_time_s"] = volume / (theta["conductance"] * p_abs * max(openings)) if max(openings) > 0 else math.inf
    return out


def warning(estimated: dict, step: float, scheme: str = "jacobi") -> str | None:
    """The words of the warning when `step` lies outside the explicit exchange's stable range, else None."""
    smallest = estimated["smallest_stable_step_s"][scheme]
    if step >= smallest:
        return None
    a = estimated["coupling_ratio"]
    where = ("no step is stable (the valve shuts, or no relaxation within a step can tame it)" if math.isinf(smallest)
             else f"stable only for communication steps >= {smallest * 1e3:.3g} ms")
    return (f"the {scheme} exchange is unstable at step {step * 1e3:g} ms: the membranes' compliance against the "
            f"gas's, a = p_abs dV/dp / V = {a:.3g} > 1, and {where}; run the iterated exchange "
            "(--coupling iterated) or enlarge the dead volume (docs/system.md)")
