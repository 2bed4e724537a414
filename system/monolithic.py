"""The monolithic truth: the membranes' reduced DAEs and the chamber as one CasADi DAE, by IDAS.

    dq_k/dt = ode_k(q_k, z_k, [p, fields_k])        each membrane k (reduced.dae)
    0       = alg_k(q_k, z_k, [p, fields_k])
    dm/dt   = ṁ(m, Σ_k V_k(z_k), ps, s)             the chamber (system/supply.py)
    p       = m R T / (V0 + Σ_k V_k) − p_atm

The protocol (ps, s) is piecewise constant: IDAS restarts at each break from
the state it reached. The start: each membrane's relaxed passive state at the
initial pressure with its fields applied at once (reduced.dae.instant_state),
the FMU's start too, and the chamber at the initial pressure.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from contractile.reduced.dae import PEAK, build, instant_state
from contractile.reduced.ladder import OUTPUT_NAMES
from contractile.system import supply

VOLUME = OUTPUT_NAMES.index("volume")


def supply_theta(spec) -> np.ndarray:
    return supply.default_theta(spec.dead_volume_m3, spec.conductance, spec.initial_pressure_Pa)


def start_volumes(spec) -> list[float]:
    """Each membrane's volume at the start [m³]: the relaxed passive state at the initial pressure, fields on."""
    out = []
    for m in spec.membranes:
        model = build(m.scene, m.nodes, steady=False, rung=m.rung)
        out.append(float(model.outputs(model.x0, instant_state(m.scene, model), model.u0)[VOLUME]))
    return out


def solve(spec, dt: float = 1e-3, rtol: float = 1e-10, atol: float = 1e-12) -> dict:
    """The circuit on the grid 0, dt, …, stop: t [s], pressure [Pa], volume_k [m³], peak_k [m] per membrane."""
    models, xs, zs, z0s, x0s, fields = [], [], [], [], [], []
    for m in spec.membranes:
        scene = m.scene
        model = build(scene, m.nodes, steady=False, rung=m.rung)
        if model.ode is None:
            raise ValueError(f"membrane {m.name}: scene {m.scene_name} has no viscous states; the system needs them")
        models.append(model)
        xs.append(ca.MX.sym(f"x_{m.name}", model.n_x))
        zs.append(ca.MX.sym(f"z_{m.name}", model.n_z))
        x0s.append(model.x0)
        z0s.append(instant_state(scene, model))
        fields.append(model.u0[1:])
    mass = ca.MX.sym("mass")
    protocol = ca.MX.sym("protocol", 2)  # source pressure, valve opening
    theta = supply_theta(spec)
    volumes = [mod.outputs(x, z, ca.vertcat(spec.initial_pressure_Pa, f))[VOLUME]
               for mod, x, z, f in zip(models, xs, zs, fields)]
    total = sum(volumes[1:], volumes[0])
    e = supply.equations(mass, ca.vertcat(total, protocol[0], protocol[1]), theta)  # the volumes summed
    p = e["pressure"]
    inputs = [ca.vertcat(p, f) for f in fields]
    ode = ca.vertcat(*[mod.ode(x, z, u) for mod, x, z, u in zip(models, xs, zs, inputs)], e["mass_flow"])
    alg = ca.vertcat(*[mod.alg(x, z, u) for mod, x, z, u in zip(models, xs, zs, inputs)])
    X, Z = ca.vertcat(*xs, mass), ca.vertcat(*zs)
    dae = {"x": X, "z": Z, "p": protocol, "ode": ode, "alg": alg}
    probe = ca.Function("probe", [X, Z, protocol], [p, *volumes, *[mod.outputs(x, z, u)[PEAK]
                                                                     for mod, x, z, u in zip(models, xs, zs, inputs)]])
    z_start = np.concatenate(z0s)
    v_start = sum(float(mod.outputs(x0, z0, ca.vertcat(spec.initial_pressure_Pa, f))[VOLUME])
                  for mod, x0, z0, f in zip(models, x0s, z0s, fields))
    m_start = float(supply.initial_mass(v_start, theta))
    x_start = np.concatenate([*x0s, [m_start]])

    grid = np.round(np.arange(0.0, spec.protocol.stop_s + 0.5 * dt, dt) / dt) * dt
    cuts = [0.0, *spec.protocol.breaks(), spec.protocol.stop_s]
    rows = [probe(x_start, z_start, spec.protocol.inputs_at(0.0))]
    x, z = x_start, z_start
    for a, b in zip(cuts[:-1], cuts[1:]):
        inside = grid[(grid > a + 1e-12) & (grid <= b + 1e-12)]
        if len(inside) == 0:
            continue
        F = ca.integrator("circuit", "idas", dae, a, list(inside), {"abstol": atol, "reltol": rtol})
        u = spec.protocol.inputs_at(a)
        out = F(x0=x, z0=z, p=u)
        X_out, Z_out = np.array(out["xf"]), np.array(out["zf"])
        rows += [probe(X_out[:, i], Z_out[:, i], u) for i in range(X_out.shape[1])]
        x, z = X_out[:, -1], Z_out[:, -1]
    n = len(spec.membranes)
    values = np.array([[float(v) for v in r] for r in rows])
    result = {"t_s": grid[: len(values)], "pressure_Pa": values[:, 0]}
    for k, m in enumerate(spec.membranes):
        result[f"{m.name}.volume_m3"] = values[:, 1 + k]
        result[f"{m.name}.peak_m"] = values[:, 1 + n + k]
    return result
