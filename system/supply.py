"""The pneumatic supply: a chamber fed from a source through a laminar restriction.

One state, the gas mass m in the chamber (dead volume V0 plus the membrane's
volume Vm, an input). Isothermal ideal gas (docs/theory.md §9: the chamber's
walls hold the gas at the temperature T over the membrane's time scales):

    p_abs = m R T / (V0 + Vm),              p = p_abs − p_atm   (gauge, the output)
    dm/dt = s G (Ps² − p_abs²) / (2 R T),   Ps = p_atm + ps

the isothermal Hagen–Poiseuille flow of a gas through a tube of conductance
G = π r⁴ / (8 μ L) [m³/(s·Pa)], with s ∈ [0, 1] the valve's opening (an input)
and ps the source's gauge pressure (an input). Reversible: the chamber vents
back to the source when p > ps.

The same expressions serve the FMU (generate(): CasADi Functions for the plain
ODE runtime, fmu/runtime/ode.c) and the monolithic system DAE
(contractile.system.monolithic).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from contractile.fmu.description import identifier_of
from contractile.reduced.codegen import Parameter

GAS_CONSTANT_AIR = 287.05  # J/(kg K), dry air (ISO 2533)
AIR_VISCOSITY = 1.81e-5  # Pa s, dry air at 20 °C (the restriction's default in Restriction.conductance)

# θ, in order: the FMU's parameters (value references VR_PARAMETER + k).
PARAMETERS = (
    Parameter("dead_volume", "m3", "mm3", "chamber volume with the membrane flat, V0", 1e-12, 10.0),
    Parameter("conductance", "m3/(s.Pa)", None, "laminar conductance of the restriction, G = pi r^4 / (8 mu L)",
              0.0, 1e-3),
    Parameter("atmospheric_pressure", "Pa", "kPa", "ambient absolute pressure: the gauge pressures' zero", 1e3, 1e7),
    Parameter("temperature", "K", None, "gas temperature (isothermal)", 1.0, 2000.0),
    Parameter("initial_pressure", "Pa", "kPa", "chamber gauge pressure at the start", -1e6, 1e7),
)
# u, in order: (name, unit, display unit, lower bound, upper bound, rule's words, description)
INPUTS = (
    ("membrane_volume", "m3", "mm3", -1.0, 1.0, "must lie in [-1, 1] m3",
     "volume the membrane adds to the chamber (its output volume)"),
    ("source_pressure", "Pa", "kPa", -1e5, 1e7, "must lie in [-1e+05, 1e+07] Pa (gauge: above vacuum)",
     "gauge pressure of the source upstream of the restriction"),
    ("valve_opening", "1", None, 0.0, 1.0, "must lie in [0, 1]: closed to fully open",
     "opening of the valve in the restriction, multiplies its conductance"),
)
OUTPUTS = (
    ("pressure", "Pa", "kPa", "chamber gauge pressure (the membrane's input)"),
    ("mass_flow", "kg/s", None, "gas mass flow into the chamber through the restriction"),
)
STATE = ("mass", "kg", "gas mass in the chamber")
DOMAIN_RULE = "the chamber's volume dead_volume + membrane_volume and its gas mass must stay > 0"


@dataclass(frozen=True)
class Restriction:
    """A tube of inner diameter d and length L carrying laminar flow: G = π d⁴ / (128 μ L)."""

    diameter_m: float
    length_m: float
    viscosity_Pa_s: float = AIR_VISCOSITY

    def __post_init__(self):
        for name in ("diameter_m", "length_m", "viscosity_Pa_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"restriction {name} must be a positive number, got {value!r}")

    @property
    def conductance(self) -> float:
        return math.pi * self.diameter_m**4 / (128.0 * self.viscosity_Pa_s * self.length_m)


def inputs_for(membranes: int) -> tuple:
    """The inputs with `membranes` volume inputs (SSP has no summing connection: one per membrane)."""
    if membranes == 1:
        return INPUTS
    first = INPUTS[0]
    volumes = tuple((volume_input(k), *first[1:6], f"volume membrane {k + 1} adds to the chamber")
                    for k in range(membranes))
    return volumes + INPUTS[1:]


def volume_input(k: int, membranes: int = 1) -> str:
    """The name of membrane k's volume input (0-based)."""
    return "membrane_volume" if k == 0 else f"membrane_volume_{k + 1}"


def equations(m, u, theta, membranes: int = 1) -> dict:
    """The supply's expressions (CasADi) in the state m, the inputs u (the membranes' volumes, then
    source pressure and valve opening) and the parameters θ, by name."""
    V0, G, p_atm, T = theta[0], theta[1], theta[2], theta[3]
    Vm = sum((u[k] for k in range(1, membranes)), u[0])
    ps, s = u[membranes], u[membranes + 1]
    volume = V0 + Vm
    # outside the domain (no volume, no gas) NaN, which the runtime refuses with DOMAIN_RULE's words
    p_abs = ca.if_else(ca.logic_and(volume > 0, m > 0), m * GAS_CONSTANT_AIR * T / volume, np.nan)
    source = p_atm + ps
    flow = s * G * (source**2 - p_abs**2) / (2.0 * GAS_CONSTANT_AIR * T)
    return {"volume": volume, "p_abs": p_abs, "pressure": p_abs - p_atm, "mass_flow": flow}


def initial_mass(volume, theta):
    """m at the start: the chamber at its initial gauge pressure θ[4], with volume V0 + `volume`
    (the membranes' together)."""
    return (theta[2] + theta[4]) * (theta[0] + volume) / (GAS_CONSTANT_AIR * theta[3])


@dataclass
class SupplyModel:
    """What the plain ODE runtime needs (fmu/runtime/ode.c): the CasADi Functions and the defaults."""

    functions: list[ca.Function]
    theta_default: np.ndarray
    input_start: np.ndarray
    n_q: int = 1
    n_y: int = len(OUTPUTS)
    scene_name: str = "pneumatic supply"
    parameters: tuple = PARAMETERS
    inputs: tuple = INPUTS
    outputs: tuple = OUTPUTS
    states: tuple = (STATE,)
    domain_rule: str = DOMAIN_RULE
    description: str = ("contractile pneumatic supply: an isothermal chamber (dead volume plus the membrane's volume) "
                        "fed from a source through a laminar restriction with a valve")

    def function(self, name: str) -> ca.Function:
        return next(f for f in self.functions if f.name() == name)

    @cached_property
    def guid(self) -> str:
        digest = hashlib.sha256()
        for f in self.functions:
            digest.update(f.serialize().encode())
        for a in (self.theta_default, self.input_start):
            digest.update(np.ascontiguousarray(a).tobytes())
        h = digest.hexdigest()
        return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"

    @property
    def identifier(self) -> str:
        """contractile_supply_HASH: a model identifier per build (fmu/description.py)."""
        return identifier_of("supply", self.guid)


def default_theta(dead_volume_m3: float, conductance: float, initial_pressure_Pa: float,
                  atmospheric_pressure_Pa: float = 101325.0, temperature_K: float = 293.15) -> np.ndarray:
    return np.array([dead_volume_m3, conductance, atmospheric_pressure_Pa, temperature_K, initial_pressure_Pa])


def generate(theta_default, input_start, membranes: int = 1) -> SupplyModel:
    """The supply as the plain ODE runtime's Functions: rate f(x, u, θ), its Jacobian ∂f/∂x, outputs
    g(x, u, θ), the initial state x0(u, θ), and the forward products for the directional derivatives."""
    inputs = inputs_for(membranes)
    x, u, theta = ca.SX.sym("x", 1), ca.SX.sym("u", len(inputs)), ca.SX.sym("theta", len(PARAMETERS))
    e = equations(x[0], u, theta, membranes)
    rate = e["mass_flow"]
    y = ca.vertcat(e["pressure"], e["mass_flow"])
    dx, du = ca.SX.sym("dx", 1), ca.SX.sym("du", len(inputs))
    both, seed = ca.vertcat(x, u), ca.vertcat(dx, du)
    functions = [
        ca.Function("gen_rate", [x, u, theta], [rate], ["x", "u", "theta"], ["rate"]),
        ca.Function("gen_jacobian", [x, u, theta], [ca.jacobian(rate, x)], ["x", "u", "theta"], ["J"]),
        ca.Function("gen_outputs", [x, u, theta], [y], ["x", "u", "theta"], ["y"]),
        ca.Function("gen_initial", [u, theta], [initial_mass(e["volume"] - theta[0], theta)], ["u", "theta"], ["x0"]),
        ca.Function("gen_volume", [x, u, theta], [e["volume"]], ["x", "u", "theta"], ["V"]),
        ca.Function("gen_outputs_fwd", [x, u, theta, dx, du], [ca.jtimes(y, both, seed)],
                    ["x", "u", "theta", "dx", "du"], ["dy"]),
        ca.Function("gen_rate_fwd", [x, u, theta, dx, du], [ca.jtimes(rate, both, seed)],
                    ["x", "u", "theta", "dx", "du"], ["drate"]),
    ]
    theta_default, input_start = np.asarray(theta_default, float), np.asarray(input_start, float)
    check_parameters(theta_default)
    if len(input_start) != len(inputs):
        raise ValueError(f"the supply with {membranes} membrane(s) has {len(inputs)} inputs, got {len(input_start)} start values")
    return SupplyModel(functions, theta_default, input_start, inputs=inputs)


def check_parameters(theta) -> None:
    """Each θ within its range, by name (the runtime refuses the same)."""
    for p, value in zip(PARAMETERS, theta):
        if not (math.isfinite(value) and p.minimum <= value <= p.maximum):
            raise ValueError(f"supply parameter {p.name} must lie in [{p.minimum:g}, {p.maximum:g}] {p.unit}, "
                             f"got {value!r}")
