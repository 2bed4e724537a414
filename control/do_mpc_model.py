"""A rung as a do-mpc model, with the FMU's names: the convention do-mpc users know.

    model = do_mpc_model(scene, rung="membrane", nodes=8)     # a do_mpc.model.Model, set up

The continuous DAE the FMU integrates (reduced.codegen.generate: the FMU's own CasADi Functions):

    d q/dt = rate(w, u, θ)                    _x  q[1] … q[n]   the viscous log stretches (the FMU's states)
    0      = equilibrium(w, u, θ)             _z  shape[1] … shape[m]  the sheet's unknowns, lengths / R
                                                   (internal to the FMU, in its stage order)
    u = pressure [Pa], matrix_field, fiber_field [V/m]              _u  (the FMU's inputs)
    θ = the parameters the FMU exposes (radius, thickness, mu, ...)  _p  (the FMU's parameter names)
    aux: peak_deflection, volume, twist_center, min_thickness_stretch, min_principal_stress (the FMU's outputs)

do-mpc is an optional dependency (pip install "contractile[control]"); the model is built with
the FMU's parameters as do-mpc parameters, so an MPC sets their values (defaults: the scene's,
`default_parameters`).
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np

from contractile.fmu.description import acting_parameters
from contractile.reduced.codegen import PARAMETERS, generate
from contractile.reduced.dae import build
from contractile.reduced.ladder import INPUT_NAMES, OUTPUT_NAMES


def _generated(scene, rung: str, nodes: int):
    generated = generate(scene, nodes, rung)
    if not generated.viscous:
        raise ValueError(f"scene {scene.name!r} has no viscous fiber branch: the do-mpc model needs the FMU's "
                         f"states (protocol.steady = false and fibers)")
    return generated


def default_parameters(scene, rung: str = "membrane", nodes: int = 8) -> dict:
    """The FMU's parameters at the scene's values: {name: value}, as do_mpc_model names them."""
    generated = _generated(scene, rung, nodes)
    return {PARAMETERS[k].name: float(generated.theta_default[k]) for k in acting_parameters(generated)}


def do_mpc_model(scene, rung: str = "membrane", nodes: int = 8, setup: bool = True):
    """The rung of `scene` as a do_mpc.model.Model ('continuous', SX), named as in the FMU; setup=False
    leaves it open for the user's own variables (a reference as _tvp, say), then model.setup()."""
    try:
        with warnings.catch_warnings():  # do-mpc warns at import about its optional features (ONNX, opcua, torch)
            warnings.simplefilter("ignore")
            import do_mpc
    except ImportError as err:
        raise ImportError("do_mpc_model needs do-mpc: pip install \"contractile[control]\"") from err

    generated = _generated(scene, rung, nodes)
    functions = {f.name(): (f.expand() if f.is_a("MXFunction") else f) for f in generated.functions}
    model = do_mpc.model.Model("continuous", "SX")
    q = [model.set_variable("_x", f"q[{i + 1}]") for i in range(generated.n_q)]
    shape = [model.set_variable("_z", f"shape[{i + 1}]") for i in range(len(generated.z_rows))]
    u = ca.vertcat(*[model.set_variable("_u", name) for name in INPUT_NAMES])
    acting = acting_parameters(generated)
    given = {k: model.set_variable("_p", PARAMETERS[k].name) for k in acting}
    theta = ca.vertcat(*[given.get(k, ca.SX(float(generated.theta_default[k]))) for k in range(len(PARAMETERS))])
    w = [None] * generated.n_w
    for i, position in enumerate(generated.q_index):
        w[int(position)] = q[i]
    for i, position in enumerate(generated.z_rows):
        w[int(position)] = shape[i]
    w = ca.vertcat(*w)
    b, c = ca.SX.zeros(generated.n_q), ca.SX(0.0)  # the residual's time-step terms act on the q rows only
    rate = functions["gen_rate"](w, u, theta)
    for i in range(generated.n_q):
        model.set_rhs(f"q[{i + 1}]", rate[i])
    equilibrium = functions["gen_residual"](w, b, c, u, theta)[0][[int(r) for r in generated.z_rows]]  # (g, rate)
    model.set_alg("equilibrium", equilibrium)
    outputs = functions["gen_outputs"](w, u, theta)
    for i, name in enumerate(OUTPUT_NAMES):
        model.set_expression(name, outputs[i])
    if setup:
        model.setup()
    return model


def shape_in_model_order(scene, rung: str, nodes: int, zeta) -> np.ndarray:
    """The shape ζ of reduced.dae (lengths / R, the controller model's order) in do_mpc_model's order
    (the FMU's stage order)."""
    generated = _generated(scene, rung, nodes)
    stage = {int(position): i for i, position in enumerate(generated.z_rows)}
    where = np.argsort(generated.order)  # natural unknown j sits at stage position where[j]
    out = np.empty(len(generated.z_rows))
    for j, value in enumerate(np.asarray(zeta, dtype=float)):
        out[stage[int(where[j])]] = value
    return out


def initial_state(scene, rung: str = "membrane", nodes: int = 8):
    """(x0, z0) for do_mpc_model: the relaxed passive state under the scene's pressure (reduced.dae),
    in the model's order (the FMU's q, the shape in its stage order, lengths / R)."""
    reduced = build(scene, nodes=nodes, steady=False, rung=rung)
    zeta = np.asarray(reduced.z0, dtype=float) / np.where(reduced.layout.is_position, reduced.radius, 1.0)
    return np.asarray(reduced.x0, dtype=float), shape_in_model_order(scene, rung, nodes, zeta)
