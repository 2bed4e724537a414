"""The reduced model as CasADi objects for control and system engineers.

    model = build(load_scene("circle-spiral45-fiber12"), nodes=40)
    print(model.describe())               # what was built, and its size
    F = model.integrator([0.0, 0.1, 0.2]) # casadi IDAS integrator over a grid
    out = F(x0=model.x0, z0=model.z0, p=model.u0)
    model.outputs(out["zf"][:, -1], out["xf"][:, -1], model.u0)

A semi-explicit index-1 DAE with the scene's geometry and material baked in:

    dx/dt = ode(x, z, u)      x: viscous log stretches q = ln λv, one per element
    0     = alg(x, z, u)      z: membrane unknowns (z_i, r_i, ψ_i), ∇Π = 0 scaled by 1/(p R H)
    y     = outputs(x, z, u)  peak deflection [m], volume [m³], twist at ρ = R/10 [rad],
                              min thickness stretch [-], min in-plane principal stress [Pa]
    model.pullin_margin(x, z, u)  the stability margin (numpy; the FMU's output of that name)

Inputs u = (pressure [Pa], matrix field [V/m], fiber field [V/m]), fewer when
the scene needs fewer: only what the scene requires is built (no ψ unless the
fibers are spiral, no x when the branch is absent (μ_fneq = 0) or the scene is
steady, no field inputs when it is passive). x0, z0, u0 are the relaxed
passive state under the scene's pressure and the scene's loads.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

from contractile import law, quantities
from contractile.reduced.averaged import check_averageable
from contractile.reduced.ladder import (
    DEFAULT_RUNG,
    INPUT_NAMES,
    OUTPUT_KEYS,
    OUTPUT_NAMES,
    rung_for,
)
from contractile.reduced.membrane import MembraneScene
from contractile.reduced.rung import Rung
from contractile.reduced.steady import follow, solve_steady
from contractile.viscous import relaxed_log_viscous_stretch

PEAK = OUTPUT_NAMES.index("peak_deflection")


@dataclass
class ReducedModel:
    rung_name: str
    rung: Rung  # reduced.ladder: any rung
    input_names: tuple[str, ...]
    alg: ca.Function
    ode: ca.Function | None
    outputs: ca.Function
    x0: np.ndarray
    z0: np.ndarray
    u0: np.ndarray
    dae: dict
    stiffness: ca.Function  # ∂²Π/∂z² [N/m, N, N·m], the Hessian of the energy at x held
    radius: float
    thickness: float
    mu: float

    @property
    def layout(self):
        return self.rung.layout

    @property
    def n_x(self) -> int:
        return 0 if self.ode is None else self.layout.viscous_states

    @property
    def n_z(self) -> int:
        return self.layout.size

    def describe(self) -> str:
        families = getattr(self.layout, "families", 1)
        shape = (f"{self.rung_name} rung, {self.layout.nodes} elements" if self.rung_name != "cap"
                 else "cap rung (spherical cap, uniform stretch)")
        if families > 1:
            shape += f", uniform fibers averaged over {families} orientations"
        unknowns = ("z, r" + (", twist ψ" if self.layout.twist else "")) if self.rung_name == "membrane" else "apex height"
        parts = [shape, f"{self.n_z} algebraic states ({unknowns})", f"{self.n_x} differential (viscous) states",
                 f"inputs {', '.join(self.input_names)}", f"outputs {', '.join(OUTPUT_KEYS)}"]
        return "; ".join(parts)

    def pullin_margin(self, x, z, u) -> float:
        """The smallest eigenvalue λ of K v = λ M v: K the stiffness ∂²Π/∂z² at x held,
        lengths scaled by R and energy by μ H R² (dimensionless), M the unknowns'
        area fractions. Positive on stable states, 0 at pull-in or snap-through; the
        FMU's `pullin_margin` is the same number (docs/fmu.md). Not a CasADi output:
        an eigenvalue is computed here with numpy, at a given state."""
        K = np.array(self.stiffness(x, z, u).full())
        D = np.diag(np.where(self.layout.is_position, self.radius, 1.0))
        K = D @ K @ D / (self.mu * self.thickness * self.radius**2)
        return float(scipy.linalg.eigh(K, np.diag(self.layout.area_weights()), eigvals_only=True)[0])

    def integrator(self, grid, options: dict | None = None) -> ca.Function:
        """IDAS over the time grid [s] (first entry: the initial time); inputs held constant."""
        if self.ode is None:
            raise ValueError("this model has no differential states (steady or no viscous branch): "
                             "solve alg = 0 with casadi.rootfinder instead")
        return ca.integrator("reduced", "idas", self.dae, grid[0], list(grid[1:]), {"abstol": 1e-10, "reltol": 1e-8,
                                                                                   **(options or {})})


def build(scene, nodes: int = 40, steady: bool | None = None, rung: str = DEFAULT_RUNG, families: int = 1) -> ReducedModel:
    """A rung (reduced.ladder) of an axisymmetric scene as CasADi DAE Functions; families > 1:
    uniform fibers orientation-averaged on the membrane rung (reduced/averaged.py)."""
    if families > 1:
        check_averageable(scene)
    elif not scene.is_axisymmetric:
        raise ValueError(f"the reduced model is axisymmetric; scene {scene.name!r} is not")
    steady = scene.protocol.steady if steady is None else steady
    viscous_data = MembraneScene.from_scene(scene, relaxed=False)
    relaxed = MembraneScene.from_scene(scene, relaxed=True)
    rung_name, rung = rung, rung_for(rung, nodes, relaxed.twist, families=families)
    nodes = rung.layout.viscous_states  # one per element (the shell: per layer; the cap: one)
    e = rung.expressions
    with_fields = scene.is_active
    viscous = scene.material.has_viscous_branch and not steady and scene.fibers.architecture != "isotropic"
    Sym = ca.MX if isinstance(e["x"], ca.MX) else ca.SX  # the shell's expressions are MX (reduced/shell.py)
    u = Sym.sym("u", len(INPUT_NAMES) if with_fields else 1)
    names = INPUT_NAMES[: u.numel()]
    data = viscous_data if viscous else relaxed
    fields = (u[1], u[2]) if with_fields else (0.0, 0.0)
    x = e["q"] if viscous else Sym.sym("x", 0)
    z = e["x"]
    scale = abs(scene.load.pressure_Pa) * data.radius * data.thickness
    symbols = [e["R"], e["H"], e["a0"], e["p"], e["pressure"], e["Em"], e["Ef"]]
    values = [ca.DM(data.radius), ca.DM(data.thickness), ca.DM(data.a0), ca.DM(data.params), u[0], *fields]
    if not viscous:  # q = 0 when there are no viscous states (μ_fneq passed as 0)
        symbols, values = symbols + [e["q"]], values + [ca.DM.zeros(nodes)]

    def close(expr):
        """The scene's geometry and material baked in, the inputs for the load symbols."""
        return ca.substitute([expr], symbols, values)[0]

    alg_expr = close(e["grad"]) / scale
    outputs_expr = close(rung.output_expressions(e))
    alg = ca.Function("reduced_alg", [x, z, u], [alg_expr], ["x", "z", "u"], ["alg"])
    stiffness = ca.Function("reduced_stiffness", [x, z, u], [ca.jacobian(alg_expr, z) * scale], ["x", "z", "u"], ["K"])
    outputs = ca.Function("reduced_outputs", [x, z, u], [outputs_expr], ["x", "z", "u"], ["y"])
    ode, dae = None, {}
    if viscous:
        rate = close(law.viscous_rate(e["I4"], e["q"])) / scene.material.eta_bar_s
        ode = ca.Function("reduced_ode", [x, z, u], [rate], ["x", "z", "u"], ["ode"])
        dae = {"x": x, "z": z, "p": u, "ode": rate, "alg": alg_expr}
    z0, _ = follow(rung, relaxed, None, "pressure", np.zeros(nodes))
    I4 = np.array(rung.functions["fiber_invariant"](z0, relaxed.radius, relaxed.thickness, relaxed.a0)).ravel()
    x0 = relaxed_log_viscous_stretch(I4) if viscous else np.zeros(0)
    u0 = np.array([scene.load.pressure_Pa, data.matrix_field, data.fiber_field][: u.numel()])
    return ReducedModel(rung_name, rung, names, alg, ode, outputs, x0, z0, u0, dae, stiffness, data.radius,
                        data.thickness, data.params[0])


def instant_state(scene, model: ReducedModel) -> np.ndarray:
    """z right after the field step, q held: followed from the passive state by
    continuation in the field with the stability check (reduced.steady.follow).
    A bare Newton solve from the passive state can land on an unstable
    equilibrium: it does for circle-circumferential-fiber12 (a lower peak with an
    indefinite Hessian, beside the stable one)."""
    if not scene.is_active:
        return model.z0
    data = MembraneScene.from_scene(scene, relaxed=False)
    z, _ = follow(model.rung, data, model.z0, "field", model.x0)
    return z


def step_response(scene, nodes: int = 40, samples: int = 1200, rung: str = DEFAULT_RUNG, families: int = 1) -> dict:
    """docs/theory.md §6 time protocol with IDAS: the relaxed passive state, the instant
    (alg = 0 at the new fields with x held, followed by continuation), then IDAS on
    quantities.response_times (`samples` intervals to end_s); the relaxed reference value from the steady
    relaxed solve. Same keys as reduced.transient.solve_transient."""
    model = build(scene, nodes, steady=False, rung=rung, families=families)
    if model.ode is None:
        raise ValueError("the scene has no viscous branch: its response is instantaneous (use the steady solve)")
    protocol = scene.protocol
    w_before = model.z0[0]  # the apex height of the relaxed passive state
    z_instant = instant_state(scene, model)
    times = quantities.response_times(protocol.activation_on_s, protocol.end_s, scene.material.eta_bar_s, samples)
    out = model.integrator(times)(x0=model.x0, z0=z_instant, p=model.u0)
    xs, zs = np.array(out["xf"]), np.array(out["zf"])
    peaks = [float(model.outputs(model.x0, z_instant, model.u0)[PEAK])]
    peaks += [float(model.outputs(xs[:, i], zs[:, i], model.u0)[PEAK]) for i in range(len(times) - 1)]
    w_final = solve_steady(scene, nodes, rung=rung, families=families).profile()["z"][0]
    metrics = quantities.step_response(times, peaks, protocol.activation_on_s, w_before, w_final)
    return {"t_s": [0.0, protocol.activation_on_s, *times], "peak_m": [w_before, w_before, *peaks],
            "metrics": {**metrics, "final_relaxed_peak_deflection_m": w_final},
            "x": xs[:, -1], "z": zs[:, -1], "model": model}
