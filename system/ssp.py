"""`contractile system build`: the circuit as an SSP 1.0 file (System Structure and Parameterization).

    circuit.ssp (a zip)
      SystemStructure.ssd      the system: one supply and the membranes, their connectors,
                               connections (supply.pressure → each membrane's pressure, the
                               membranes' volumes → the supply; two membranes: a summing
                               connection is not SSP's, so the second finger's volume goes to
                               the supply's membrane_volume_2), the parameters as an inline
                               parameter set per component, the default experiment, and the
                               source protocol as an annotation (org.contractile.protocol)
      resources/supply.fmu     the pneumatic supply (system/supply.py), a plain ODE FMU
      resources/NAME.fmu       each membrane's FMU (fmu/build.py)

The schema is the standard's, as fmpy carries it (fmpy/ssp/schema): validate().
"""

from __future__ import annotations

import json
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from lxml import etree

from contractile.fmu.build import build, build_ode
from contractile.fmu.description import UNITS
from contractile.reduced.ladder import OUTPUT_NAMES, OUTPUT_UNITS
from contractile.results import write_zip_atomic
from contractile.system import supply
from contractile.system.monolithic import start_volumes, supply_theta

SSD = "SystemStructure.ssd"
PROTOCOL_ANNOTATION = "org.contractile.protocol"
NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
MEMBRANE_INPUTS = (("pressure", "Pa"), ("matrix_field", "V/m"), ("fiber_field", "V/m"))
MEMBRANE_OUTPUTS = tuple((n, u) for n, u in zip(OUTPUT_NAMES, OUTPUT_UNITS) if n in ("peak_deflection", "volume"))


def supply_model(spec, membrane_volumes):
    """The supply's generated model with the spec's parameters and the membranes' start volumes as start inputs."""
    source, valve = spec.protocol.inputs_at(0.0)
    return supply.generate(supply_theta(spec), [*map(float, membrane_volumes), source, valve],
                           membranes=len(spec.membranes))


def _a(**values) -> str:
    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in values.items() if v is not None)


def _unit(u: str) -> str | None:
    return None if u == "1" else u


def _connector(name: str, kind: str, unit: str) -> str:
    unit = _unit(unit)
    real = f"<ssc:Real {_a(unit=unit)}/>" if unit else "<ssc:Real/>"
    return f'        <ssd:Connector {_a(name=name, kind=kind)}>{real}</ssd:Connector>'


def _parameter_set(name: str, values: list[tuple[str, float, str]]) -> list[str]:
    lines = ["        <ssd:ParameterBindings>", "          <ssd:ParameterBinding>", "            <ssd:ParameterValues>",
             f'              <ssv:ParameterSet version="1.0" {_a(name=name)}>', "                <ssv:Parameters>"]
    for pname, value, unit in values:
        real = _a(value=repr(float(value)), unit=_unit(unit))
        lines.append(f'                  <ssv:Parameter {_a(name=pname)}><ssv:Real {real}/></ssv:Parameter>')
    lines += ["                </ssv:Parameters>", "              </ssv:ParameterSet>", "            </ssd:ParameterValues>",
              "          </ssd:ParameterBinding>", "        </ssd:ParameterBindings>"]
    return lines


def system_description(spec, supply_parameters: list[tuple[str, float, str]], membrane_parameters: dict,
                       sources: dict) -> str:
    """SystemStructure.ssd for the spec; sources: component name → its FMU's path in the SSP."""
    n = len(spec.membranes)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssd:SystemStructureDescription {NS} version="1.0" {_a(name=spec.name)} generationTool="contractile">',
             f'  <ssd:System {_a(name=spec.name)}>', "    <ssd:Elements>",
             f'      <ssd:Component name="supply" {_a(source=sources["supply"])} type="application/x-fmu-sharedlibrary">',
             "        <ssd:Connectors>"]
    for name, unit, *_ in supply.inputs_for(n):
        lines.append(_connector(name, "input", unit))
    for name, unit, *_ in supply.OUTPUTS:
        lines.append(_connector(name, "output", unit))
    lines.append("        </ssd:Connectors>")
    lines += _parameter_set("supply", supply_parameters)
    lines.append("      </ssd:Component>")
    for m in spec.membranes:
        lines += [f'      <ssd:Component {_a(name=m.name, source=sources[m.name])} type="application/x-fmu-sharedlibrary">',
                  "        <ssd:Connectors>"]
        lines += [_connector(name, "input", unit) for name, unit in MEMBRANE_INPUTS]
        lines += [_connector(name, "output", unit) for name, unit in MEMBRANE_OUTPUTS]
        lines.append("        </ssd:Connectors>")
        lines += _parameter_set(m.name, membrane_parameters[m.name])
        lines.append("      </ssd:Component>")
    lines += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for k, m in enumerate(spec.membranes):
        lines.append(f'      <ssd:Connection startElement="supply" startConnector="pressure" '
                     f'{_a(endElement=m.name)} endConnector="pressure"/>')
        lines.append(f'      <ssd:Connection {_a(startElement=m.name)} startConnector="volume" endElement="supply" '
                     f'{_a(endConnector=supply.volume_input(k))}/>')
    lines += ["    </ssd:Connections>", "  </ssd:System>", "  <ssd:Units>"]
    used = ({_unit(u) for _, u, *_ in supply.inputs_for(n) + supply.OUTPUTS} |
            {_unit(u) for _, u in MEMBRANE_INPUTS + MEMBRANE_OUTPUTS} |
            {_unit(u) for _, _, u in supply_parameters} |
            {_unit(u) for rows in membrane_parameters.values() for _, _, u in rows})
    used = sorted(used - {None})
    for name in used:
        base = _a(**UNITS[name][0])
        lines.append(f'    <ssc:Unit {_a(name=name)}><ssc:BaseUnit {base}/></ssc:Unit>')
    protocol = {"source_pressure_Pa": spec.protocol.source_pressure, "valve_opening": spec.protocol.valve_opening,
                "stop_s": spec.protocol.stop_s, "inputs": {"source_pressure_Pa": "supply.source_pressure",
                                                           "valve_opening": "supply.valve_opening"}}
    lines += ["  </ssd:Units>", f'  <ssd:DefaultExperiment startTime="0.0" {_a(stopTime=repr(spec.protocol.stop_s))}/>',
              "  <ssd:Annotations>", f'    <ssc:Annotation type="{PROTOCOL_ANNOTATION}">',
              f'      <contractile:Protocol xmlns:contractile="urn:contractile:system" '
              f'{_a(json=json.dumps(protocol, separators=(",", ":")))}/>',
              "    </ssc:Annotation>", "  </ssd:Annotations>", "</ssd:SystemStructureDescription>", ""]
    return "\n".join(lines)


def membrane_parameter_values(fmu_path) -> list[tuple[str, float, str]]:
    """The membrane FMU's parameters with their start values (the scene's), as its modelDescription lists them."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    return [(v.name, float(v.start), v.unit or "1") for v in md.modelVariables if v.causality == "parameter"]


def build_ssp(spec, out) -> Path:
    """Build the FMUs and write the SSP to `out` (atomically); returns its path."""
    out = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "resources").mkdir()
        sources, built, membrane_parameters = {}, {}, {}
        for m in spec.membranes:
            key = (m.scene_name, m.rung, m.nodes)
            if key not in built:  # one FMU file per distinct membrane, instantiated once per component
                path = root / "resources" / f"{m.name}.fmu"
                build(m.scene, path, spec.fmi_version, nodes=m.nodes, rung=m.rung)
                built[key] = path
            sources[m.name] = built[key].relative_to(root).as_posix()
            membrane_parameters[m.name] = membrane_parameter_values(built[key])
        model = supply_model(spec, start_volumes(spec))
        build_ode(model, root / "resources" / "supply.fmu", spec.fmi_version)
        sources["supply"] = "resources/supply.fmu"
        values = [(p.name, float(v), p.unit) for p, v in zip(supply.PARAMETERS, model.theta_default)]
        (root / SSD).write_text(system_description(spec, values, membrane_parameters, sources))
        write_zip_atomic(out, root)
    return out


def schema_directory() -> Path:
    """The SSP 1.0 schema as fmpy ships it (the standard's XSD files)."""
    import fmpy

    return Path(fmpy.__file__).parent / "ssp" / "schema"


def validate(ssp_path) -> list[str]:
    """The schema errors of the SSP's SystemStructure.ssd (empty: valid), and of its structure: every
    component's FMU inside the archive, every connection between declared connectors."""
    with zipfile.ZipFile(ssp_path) as archive:
        names = set(archive.namelist())
        if SSD not in names:
            return [f"{SSD} is missing"]
        text = archive.read(SSD)
    schema = etree.XMLSchema(etree.parse(str(schema_directory() / "SystemStructureDescription.xsd")))
    doc = etree.fromstring(text)
    errors = [] if schema.validate(doc) else [str(e) for e in schema.error_log]
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    connectors = {}
    for c in doc.iterfind(".//ssd:Component", ns):
        if c.get("source") not in names:
            errors.append(f"component {c.get('name')}: {c.get('source')} is not in the archive")
        connectors[c.get("name")] = {k.get("name"): k.get("kind") for k in c.iterfind(".//ssd:Connector", ns)}
    for link in doc.iterfind(".//ssd:Connection", ns):
        start, end = (link.get("startElement"), link.get("startConnector")), (link.get("endElement"), link.get("endConnector"))
        if connectors.get(start[0], {}).get(start[1]) != "output" or connectors.get(end[0], {}).get(end[1]) != "input":
            errors.append(f"connection {start} -> {end} is not from an output to an input")
    return errors


def read_protocol(ssp_path) -> dict:
    """The source protocol the SSP carries (its org.contractile.protocol annotation)."""
    with zipfile.ZipFile(ssp_path) as archive:
        doc = etree.fromstring(archive.read(SSD))
    for annotation in doc.iter("{http://ssp-standard.org/SSP1/SystemStructureCommon}Annotation"):
        if annotation.get("type") == PROTOCOL_ANNOTATION:
            return json.loads(annotation[0].get("json"))
    raise ValueError(f"{ssp_path} carries no {PROTOCOL_ANNOTATION} annotation: it was not written by contractile system build")
