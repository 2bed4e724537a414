"""The FMU's interface: variable names, units and value references, and the header the FMI layers read.

The model itself (its Functions, tables and parameters θ) comes from
reduced.codegen (a 1D rung) or reduced.sheet_codegen (the sheet rung); this
module adds only what FMI needs on top of it.
"""

from __future__ import annotations

from pathlib import Path

from contractile import inputs
from contractile.csource import c_double, c_string
from contractile.reduced.codegen import GeneratedModel
from contractile.reduced.ladder import INPUT_NAMES, OUTPUT_NAMES, OUTPUT_UNITS
from contractile.reduced.sheet_codegen import SHEET_OUTPUT_NAMES, SHEET_OUTPUT_UNITS, SheetModel

# What FMI adds to the model's inputs and outputs (reduced.ladder names them, in order): unit, display unit, text.
_INPUT_TEXT = {
    "pressure": ("Pa", "kPa", "pressure on the bottom face, following the surface (cap, membrane: >= 1e-6 Pa)"),
    "matrix_field": ("V/m", "MV/m", "field through the thickness (true or nominal, as the scene's field_mode)"),
    "fiber_field": ("V/m", "MV/m", "field along the fibers"),
}
_OUTPUT_TEXT = {
    "peak_deflection": ("mm", "largest out-of-plane displacement of the mid-surface (at the centre)"),
    "volume": (None, "volume displaced under the membrane"),
    "twist_center": ("deg", "azimuthal rotation at the material radius R/10 (spiral fibers; 0 otherwise)"),
    "min_thickness_stretch": (None, "smallest thickness stretch lambda3 = 1/sqrt(det C2)"),
    "min_principal_stress": ("kPa", "smallest in-plane principal Cauchy stress (< 0: the membrane would wrinkle)"),
}
_SHEET_OUTPUT_TEXT = {
    "peak_deflection": ("mm", "out-of-plane displacement of the mid-surface of largest magnitude, with its sign"),
    "peak_x": ("mm", "reference x of the peak (the stationary point of the quadratic fitted around the nodal peak)"),
    "peak_y": ("mm", "reference y of the peak"),
    "volume": (None, "volume displaced under the mid-surface"),
    "slope_center": (None, "slope dw/dx of the centerline y = 0 at the centre"),
    "min_principal_stress": ("kPa", "smallest in-plane principal Cauchy stress over the elements (< 0: compression, "
                             "which the sheet carries by bending; a wrinkle shorter than an element is not resolved)"),
}
MARGIN = ("pullin_margin", "1", None,
          "smallest eigenvalue of the scaled stiffness, K v = lambda M v; 0 at pull-in or snap-through")
INPUTS = tuple((name, *_INPUT_TEXT[name]) for name in INPUT_NAMES)
OUTPUTS = tuple((name, unit, *_OUTPUT_TEXT[name]) for name, unit in zip(OUTPUT_NAMES, OUTPUT_UNITS)) + (MARGIN,)
SHEET_OUTPUTS = tuple((name, unit, *_SHEET_OUTPUT_TEXT[name])
                      for name, unit in zip(SHEET_OUTPUT_NAMES, SHEET_OUTPUT_UNITS)) + (MARGIN,)


def inputs_of(model) -> tuple:
    """(name, unit, display unit, description) of each input, in u's order: the 1D rungs' three, or
    the sheet's pressure and each zone's two fields (reduced/sheet_codegen.py: sheet_input_names)."""
    if not isinstance(model, SheetModel):
        return INPUTS
    zones = [(region, kind) for region in model.regions for kind in ("matrix_field", "fiber_field")]
    return (INPUTS[0], *((name, "V/m", "MV/m", f"{_INPUT_TEXT[kind][2]} in zone {region} (contractile/regions.py)")
                         for name, (region, kind) in zip(model.input_names[1:], zones)))


def outputs_of(model) -> tuple:
    """(name, unit, display unit, description) of each output, the pull-in margin last."""
    return SHEET_OUTPUTS if isinstance(model, SheetModel) else OUTPUTS


# Value references, fixed across versions so that users' models keep working.
VR_TIME, VR_INPUT, VR_OUTPUT, VR_PARAMETER, VR_STATE, VR_DERIVATIVE = 0, 1, 11, 21, 1000, 2000



def pressure_min(rung: str) -> float | None:
    """The pressure input's lower bound in Pa by contractile.inputs' rule for the rung; None: any finite pressure."""
    return inputs.PRESSURE_MIN_PA if inputs.pressure_rule(rung) else None


def input_table(names, units, minima, maxima, rules) -> list[str]:
    """Each input's bounds, unit and rule as the C runtime checks them (component.c: check_input)."""
    return [f"#define CX_INPUT_MIN {{{', '.join(c_double(x) for x in minima)}}}",
            f"#define CX_INPUT_MAX {{{', '.join(c_double(x) for x in maxima)}}}",
            "#define CX_INPUT_UNITS {" + ", ".join(c_string("" if u == "1" else f" {u}") for u in units) + "}",
            "#define CX_INPUT_RULES {" + ", ".join(c_string(r) for r in rules) + "}"]


def _input_rules(model) -> list[str]:
    """contractile.inputs' rules as the C runtime checks them: the same bounds, the same words."""
    low = pressure_min(model.rung)
    pressure = (-float("inf") if low is None else low, float("inf"), inputs.pressure_rule(model.rung) or "")
    field = (0.0, inputs.FIELD_MAX_V_PER_M, inputs.FIELD_RULE)
    table = inputs_of(model)
    rows = [pressure if name == "pressure" else field for name, *_ in table]
    return input_table([name for name, *_ in table], [unit for _, unit, _, _ in table], *zip(*rows))


def write_interface_header(model: GeneratedModel | SheetModel, directory) -> str:
    """fmu_data.h: the GUID (instantiation token), the value references and the input bounds."""
    lines = [
        "/* Generated by contractile (fmu/interface.py); do not edit. */",
        "#ifndef CONTRACTILE_FMU_DATA_H", "#define CONTRACTILE_FMU_DATA_H",
        "#define CX_MODEL_HEADER \"solver.h\" /* the integrator: reduced/runtime/cx_model.h */",
        f"#define CX_GUID \"{model.guid}\"",
        *_input_rules(model),
        f"#define CX_VR_INPUT {VR_INPUT}", f"#define CX_VR_OUTPUT {VR_OUTPUT}", f"#define CX_VR_PARAMETER {VR_PARAMETER}",
        f"#define CX_VR_STATE {VR_STATE}", f"#define CX_VR_DERIVATIVE {VR_DERIVATIVE}",
        "#endif", ""]
    (Path(directory) / "fmu_data.h").write_text("\n".join(lines))
    return "fmu_data.h"
