"""modelDescription.xml (FMI 2.0 and 3.0) and buildDescription.xml from the generated model.

One variable table serves both versions: the names, value references, units
and start values users rely on do not change with the FMI version.
"""

from __future__ import annotations

import datetime
import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

from contractile import inputs
from contractile.fmu.interface import (VR_DERIVATIVE, VR_INPUT, VR_OUTPUT, VR_PARAMETER, VR_STATE, VR_TIME, inputs_of,
                                       outputs_of, pressure_min)
from contractile.reduced.codegen import GeneratedModel
from contractile.reduced.sheet_codegen import SheetModel

LOG_CATEGORIES = ('  <LogCategories>\n    <Category name="logStatusError" description="errors: misuse, or no state to go on from"/>\n'
                  '    <Category name="logStatusDiscard" description="refusals the host can recover from: no stable '
                  'equilibrium at these inputs or states, the state kept"/>\n'
                  '    <Category name="logAll" description="every message"/>\n  </LogCategories>')
COMMON_SOURCES = ("model.c", "solver.c", "component.c")
SHEET_SOURCES = ("model.c", "solver.c", "sparse.c", "component.c")  # the sheet's runtime has its sparse LU

# unit name: (SI exponents, display units as (name, factor, offset))
UNITS = {
    "Pa": ({"kg": 1, "m": -1, "s": -2}, [("kPa", 1e-3)]),
    "V/m": ({"kg": 1, "m": 1, "s": -3, "A": -1}, [("MV/m", 1e-6)]),
    "m": ({"m": 1}, [("mm", 1e3)]),
    "m3": ({"m": 3}, [("mm3", 1e9)]),
    "rad": ({"rad": 1}, [("deg", 57.29577951308232)]),
    "s": ({"s": 1}, []),
    "1/s": ({"s": -1}, []),
    "kg": ({"kg": 1}, [("g", 1e3)]),
    "kg/s": ({"kg": 1, "s": -1}, [("g/s", 1e3)]),
    "K": ({"K": 1}, []),
    "m3/(s.Pa)": ({"kg": -1, "m": 4, "s": 1}, []),
}


def model_identifier(model: GeneratedModel) -> str:
    """contractile_RUNG_SCENE_HASH, a C identifier: the binary's name and the prefix of the FMU's own
    symbols (fmu/build.py). The hash (of the GUID, which digests the whole model) tells two builds of
    one rung and scene apart (another N, other fibers), so that two FMUs of a project link side by side."""
    return identifier_of(f"{model.rung}_{model.scene_name}", model.guid)


def identifier_of(name: str, guid: str) -> str:
    """contractile_NAME_HASH with NAME made a C identifier and HASH the GUID's first 8 hex digits."""
    return f"contractile_{re.sub(r'[^0-9A-Za-z]+', '_', name).strip('_')}_{guid[1:9]}"


def _attrs(**values) -> str:
    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in values.items() if v is not None)


def _unit_definitions(version: int, used: set[str] | None = None) -> str:
    """The units of UNITS that `used` names (all of them when None)."""
    lines = ["  <UnitDefinitions>"]
    for name, (base, display) in UNITS.items():
        if used is not None and name not in used:
            continue
        lines.append(f"    <Unit name={quoteattr(name)}>")
        lines.append(f"      <BaseUnit {_attrs(**base)}/>")
        for d_name, factor in display:
            # FMI 2: value_display = factor * value_unit; FMI 3 likewise (factor, offset)
            lines.append(f"      <DisplayUnit name={quoteattr(d_name)} factor=\"{factor!r}\"/>")
        lines.append("    </Unit>")
    lines.append("  </UnitDefinitions>")
    return "\n".join(lines)


def variables(model: GeneratedModel | SheetModel) -> list[dict]:
    """Every variable: name, vr, causality, variability, unit, display unit, start, min, max, description."""
    out = []
    for k, (name, unit, display, text) in enumerate(inputs_of(model)):
        out.append(dict(name=name, vr=VR_INPUT + k, causality="input", variability="continuous", unit=unit,
                        display=display, start=model.input_start[k],
                        min=pressure_min(model.rung) if k == 0 else 0.0,
                        max=None if k == 0 else inputs.FIELD_MAX_V_PER_M, description=text))
    for k, (name, unit, display, text) in enumerate(outputs_of(model)):
        out.append(dict(name=name, vr=VR_OUTPUT + k, causality="output", variability="continuous",
                        unit=None if unit == "1" else unit,
                        display=display, description=text))
    for k in acting_parameters(model):
        p = model.parameters[k]
        out.append(dict(name=p.name, vr=VR_PARAMETER + k, causality="parameter", variability="fixed",
                        unit=None if p.unit == "1" else p.unit, display=p.display_unit, start=model.theta_default[k],
                        min=p.minimum, max=p.maximum, description=p.description))
    for i in range(model.n_q):
        order = "element, layer: reduced/sheet_codegen.py" if model.rung == "sheet" else "family, element, layer: reduced/codegen.py"
        out.append(dict(name=f"q[{i + 1}]", vr=VR_STATE + i, causality="local", variability="continuous", unit=None,
                        display=None, description=f"viscous log stretch ln(lambda_v), state {i + 1} (by {order}); a "
                                                "continuous state",
                        state=True))
        out.append(dict(name=f"der(q[{i + 1}])", vr=VR_DERIVATIVE + i, causality="local", variability="continuous",
                        unit="1/s", display=None, description=f"d q[{i + 1}]/dt", derivative_of=VR_STATE + i))
    return out


def acting_parameters(model: GeneratedModel | SheetModel) -> list[int]:
    """The indices k of the parameters θ_k that some generated Function depends on. The FMU
    exposes these only: one that changes nothing (the fiber moduli of an isotropic sheet)
    would mislead. The others keep their default values; their value references stay unused."""
    acting = [False] * len(model.parameters)
    for f in (f for f in model.functions if "theta" in f.name_in()):
        f = f.expand() if f.is_a("MXFunction") else f  # SX folds the products with a zero fiber direction; MX keeps them
        for out in (out for out in f.name_out() if f.nnz_out(out) > 0):
            acting = [a or d for a, d in zip(acting, f.which_depends("theta", [out], 1, False))]
    return [k for k, a in enumerate(acting) if a]


def write_parameter_header(model: GeneratedModel | SheetModel, directory) -> str:
    """fmu_parameters.h: which parameters the runtime accepts (those modelDescription.xml lists)."""
    acting = set(acting_parameters(model))
    flags = ", ".join("1" if k in acting else "0" for k in range(len(model.parameters)))
    lines = ["/* Generated by contractile (fmu/description.py); do not edit. */",
             "#ifndef CONTRACTILE_FMU_PARAMETERS_H", "#define CONTRACTILE_FMU_PARAMETERS_H",
             "/* 1: parameter k can act in this model and is exposed; 0: no generated Function depends on it */",
             f"static const int CX_PARAMETER_EXPOSED[{len(model.parameters)}] = {{{flags}}};", "#endif", ""]
    (Path(directory) / "fmu_parameters.h").write_text("\n".join(lines))
    return "fmu_parameters.h"


def _float(x) -> str:
    return repr(float(x))


def model_description(model: GeneratedModel | SheetModel, version: int) -> str:
    """The modelDescription.xml text for FMI `version` (2 or 3)."""
    if isinstance(model, SheetModel):
        mesh = model.problem.mesh
        shape = (f"sheet rung, a {mesh.part} mesh of {len(mesh.triangles)} triangles "
                 f"(resolution {model.resolution}), zones {', '.join(model.regions)}")
    elif model.rung == "cap":
        shape = "cap rung"
    else:
        shape = f"{model.rung} rung, {model.layout.nodes} elements"
    if getattr(getattr(model, "layout", None), "families", 1) > 1:
        shape += f", uniform fibers averaged over {model.layout.families} orientations"
    description = f"contractile reduced model ({shape}) of scene {model.scene_name}"
    return description_xml(variables(model), model.guid, description, model.n_q, version, model_identifier(model),
                           sources(version, model))


def description_xml(table: list[dict], guid: str, description: str, n_states: int, version: int,
                    identifier: str, files: tuple[str, ...]) -> str:
    """modelDescription.xml for FMI `version` from a variable table (as variables() makes it), with n_states
    continuous states at VR_STATE + i and their derivatives at VR_DERIVATIVE + i."""
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    default = '  <DefaultExperiment startTime="0.0" stopTime="3.0" tolerance="1e-06" stepSize="0.001"/>'
    index = {v["vr"]: i + 1 for i, v in enumerate(table)}  # FMI 2 indices are 1-based positions
    units = {v["unit"] for v in table if v.get("unit")}
    if version == 2:
        caps = 'canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"'
        head = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}"',
            f'  description={quoteattr(description)} generationTool="contractile" generationDateAndTime="{stamp}"',
            '  variableNamingConvention="structured" numberOfEventIndicators="0">',
            f'  <ModelExchange modelIdentifier="{identifier}" needsExecutionTool="false" '
            f'completedIntegratorStepNotNeeded="true" canNotUseMemoryManagementFunctions="false" {caps}>',
            _source_files(files), "  </ModelExchange>",
            f'  <CoSimulation modelIdentifier="{identifier}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" '
            f'canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" '
            f'canNotUseMemoryManagementFunctions="false" {caps}>', _source_files(files), "  </CoSimulation>",
            _unit_definitions(2, units),
            LOG_CATEGORIES,
            default, "  <ModelVariables>"]
        body = []
        for v in table:
            attrs = _attrs(name=v["name"], valueReference=v["vr"], description=v["description"], causality=v["causality"],
                           variability=v["variability"],
                           initial=("exact" if v["causality"] == "parameter" else
                                    "calculated" if v["causality"] in ("output", "local") else None))
            real = {"unit": v.get("unit"), "displayUnit": v.get("display")}
            if "start" in v:
                real["start"] = _float(v["start"])
            real.update({bound: _float(v[bound]) for bound in ("min", "max") if v.get(bound) is not None})
            if "derivative_of" in v:
                real["derivative"] = index[v["derivative_of"]]
            body.append(f"    <ScalarVariable {attrs}>\n      <Real {_attrs(**real)}/>\n    </ScalarVariable>")
        outputs = [index[v["vr"]] for v in table if v["causality"] == "output"]
        inputs_idx = [index[v["vr"]] for v in table if v["causality"] == "input"]
        states = [index[VR_STATE + i] for i in range(n_states)]
        deps = " ".join(str(i) for i in inputs_idx + states)
        structure = ["  <ModelStructure>", "    <Outputs>"]
        structure += [f'      <Unknown index="{i}" dependencies="{deps}"/>' for i in outputs]
        structure += ["    </Outputs>"]
        if n_states:
            structure += ["    <Derivatives>"]
            structure += [f'      <Unknown index="{index[VR_DERIVATIVE + i]}" dependencies="{deps}"/>' for i in range(n_states)]
            structure += ["    </Derivatives>"]
        structure += ["    <InitialUnknowns>"]
        initial = sorted(outputs + [index[VR_DERIVATIVE + i] for i in range(n_states)] + states)
        structure += [f'      <Unknown index="{i}"/>' for i in initial]
        structure += ["    </InitialUnknowns>", "  </ModelStructure>"]
        return "\n".join(head + body + ["  </ModelVariables>"] + structure + ["</fmiModelDescription>", ""])
    if version == 3:
        caps = 'canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="true"'
        head = [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="3.0" modelName="{identifier}" instantiationToken="{guid}"',
            f'  description={quoteattr(description)} generationTool="contractile" generationDateAndTime="{stamp}"',
            '  variableNamingConvention="structured">',
            f'  <ModelExchange modelIdentifier="{identifier}" needsCompletedIntegratorStep="false" {caps}/>',
            f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true" '
            f'hasEventMode="false" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" {caps}/>',
            _unit_definitions(3, units),
            LOG_CATEGORIES,
            default, "  <ModelVariables>",
            f'    <Float64 name="time" valueReference="{VR_TIME}" causality="independent" variability="continuous" '
            'description="simulation time"/>']
        body = []
        for v in table:
            attrs = {"name": v["name"], "valueReference": v["vr"], "description": v["description"],
                     "causality": v["causality"], "variability": v["variability"],
                     "initial": ("exact" if v["causality"] == "parameter" else
                                 "calculated" if v["causality"] in ("output", "local") else None),
                     "unit": v.get("unit"), "displayUnit": v.get("display")}
            if "start" in v:
                attrs["start"] = _float(v["start"])
            attrs.update({bound: _float(v[bound]) for bound in ("min", "max") if v.get(bound) is not None})
            if "derivative_of" in v:
                attrs["derivative"] = v["derivative_of"]
            body.append(f"    <Float64 {_attrs(**attrs)}/>")
        outputs = [v["vr"] for v in table if v["causality"] == "output"]
        deps = " ".join(str(v["vr"]) for v in table if v["causality"] == "input")
        deps = " ".join([deps] + [str(VR_STATE + i) for i in range(n_states)])
        structure = ["  <ModelStructure>"]
        structure += [f'    <Output valueReference="{vr}" dependencies="{deps}"/>' for vr in outputs]
        structure += [f'    <ContinuousStateDerivative valueReference="{VR_DERIVATIVE + i}" dependencies="{deps}"/>'
                      for i in range(n_states)]
        initial = outputs + [VR_STATE + i for i in range(n_states)] + [VR_DERIVATIVE + i for i in range(n_states)]
        structure += [f'    <InitialUnknown valueReference="{vr}"/>' for vr in initial]
        structure += ["  </ModelStructure>"]
        return "\n".join(head + body + ["  </ModelVariables>"] + structure + ["</fmiModelDescription>", ""])
    raise ValueError(f"FMI version must be 2 or 3, got {version!r}")


def build_description(version: int, files: tuple[str, ...] | None, identifier: str) -> str:
    """sources/buildDescription.xml (FMI 3): what an importer compiles to rebuild the binary."""
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in (files or sources(version)))
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{identifier}" description="C99; link with the math library (-lm)">\n'
            f'    <SourceFileSet language="C99">\n{files}\n    </SourceFileSet>\n'
            '  </BuildConfiguration>\n</fmiBuildDescription>\n')


def sources(version: int, model=None) -> tuple[str, ...]:
    """The C files compiled into the binary of an FMI `version` FMU (of `model`: the sheet's adds its LU)."""
    return (*(SHEET_SOURCES if isinstance(model, SheetModel) else COMMON_SOURCES), f"fmi{version}.c")


def _source_files(names) -> str:
    files = "\n".join(f'      <File name="{name}"/>' for name in names)
    return f"    <SourceFiles>\n{files}\n    </SourceFiles>"
