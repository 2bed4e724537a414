"""The reduced model as C: CasADi generates it from the rung's expressions.

The C runtime (reduced/runtime/solver.c: simplified Newton, continuation
with the stability check, TR-BDF2) is generic and reads the sizes, tables
and defaults from the generated header. reduced/native.py compiles both
into a library for Python; the FMU (fmu/) wraps the same two in the FMI
layers. The scene fixes the structure (fiber architecture, field
mode, which states exist); geometry and material stay parameters θ:

    θ = (μ [Pa], μ̄_feq, μ̄_fneq, η̄ [s], ε_mr, ε_fr, R [m], H [m])   (and α, a spiral's angle, for reduced.native)

Unknowns of one implicit stage, lengths scaled by R, in the rung's stage
order (reduced.ladder; for the membrane node by node, so that the Jacobian
is banded):

    membrane: per node i: z_i/R (i < N), r_i/R (0 < i < N), ψ_i (i < N,
              spiral fibers only), q_i (element i, viscous branch only)
    shell:    per node i: z_i/R, r_i/R, β_i (the director angle), ψ_i, and
              element i's q, one per layer
    cap:      h/R, q

Stage residual (both TR-BDF2 stages and the instantaneous solve share it):

    G(w; b, c, u, θ) = [ ∇Π(z, q; u, θ) / (μ H R) ;  q − b − c·rate(z, q) ]

with rate = dq/dt = (x_e − 1) x_e / (2 η̄) [1/s] (docs/theory.md §3). c = 0 is the
equilibrium with q = b held: the initial state, input jumps, and the
algebraic solve of Model Exchange.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from contractile import law
from contractile.csource import c_array, generate_c
from contractile.params import law_parameters
from contractile.reduced.averaged import check_averageable
from contractile.reduced.ladder import DEFAULT_RUNG, INPUT_NAMES, OUTPUT_NAMES, rung_for
from contractile.reduced.membrane import MembraneScene
from contractile.reduced.steady import START_FRACTION
from contractile.viscous import relaxed_log_viscous_stretch

RUNTIME = Path(__file__).parent / "runtime"  # solver.c / solver.h: the generic integrator


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    display_unit: str | None
    description: str
    minimum: float
    maximum: float


# The compiled model's parameters θ, in order (the FMU's too); ranges are where the reduced model is tested.
PARAMETERS = (
    Parameter("mu", "Pa", "kPa", "matrix shear modulus", 1.0, 1e9),
    Parameter("mu_feq_ratio", "1", None, "equilibrium fiber modulus / mu", 0.0, 100.0),
    Parameter("mu_fneq_ratio", "1", None, "viscous fiber modulus / mu", 0.0, 100.0),
    Parameter("eta_bar", "s", None, "small-strain relaxation time of the viscous fiber branch", 1e-4, 1e4),
    Parameter("eps_mr", "1", None, "matrix relative permittivity", 0.0, 1e3),
    Parameter("eps_fr", "1", None, "fiber coupling coefficient (relative permittivity)", 0.0, 1e3),
    Parameter("radius", "m", "mm", "disc radius R", 1e-6, 10.0),
    Parameter("thickness", "m", "mm", "sheet thickness H", 1e-8, 1.0),
)
# Spiral fibers' angle from radial, a0 = (cos α, sin α): a parameter of the compiled path
# (reduced.native) so that one library serves every angle of a sweep; the FMU bakes it in.
SPIRAL_ANGLE = Parameter("spiral_angle", "rad", "deg", "spiral fibers' angle from radial", 0.0, np.pi / 2)


def parameters_of(scene, angle_parameter: bool = False) -> tuple:
    """θ's parameters: PARAMETERS, and the spiral angle when asked for and the fibers are a spiral."""
    return PARAMETERS + (SPIRAL_ANGLE,) if angle_parameter and scene.fibers.architecture == "spiral" else PARAMETERS


@dataclass
class GeneratedModel:
    """What the C runtime needs: the CasADi Functions and the tables of the header."""

    scene_name: str
    rung: str
    layout: object  # reduced.ladder: MembraneLayout or CapLayout
    viscous: bool
    functions: list[ca.Function]
    order: np.ndarray  # stage unknown k is unknown order[k] of reduced.membrane's (x, q)
    n_w: int
    n_q: int
    q_index: np.ndarray  # positions of q in w
    z_rows: np.ndarray  # positions of the membrane unknowns in w
    jac_row: np.ndarray
    jac_col: np.ndarray
    lower: int
    upper: int
    weights: np.ndarray  # M: nodal area fraction per membrane unknown, 0 for q
    theta_default: np.ndarray
    input_start: np.ndarray
    w_start: np.ndarray  # the load path's start: the rung's closed-form guess at start_pressure, theta_default
    start_pressure: float
    true_mode: bool
    parameters: tuple = PARAMETERS  # θ's, in order (parameters_of)

    def function(self, name: str) -> ca.Function:
        return next(f for f in self.functions if f.name() == name)

    @property
    def z_of(self) -> np.ndarray:
        """Index of each stage unknown in the stiffness block K (membrane unknowns only), −1 for q."""
        out = -np.ones(self.n_w, dtype=int)
        out[self.z_rows] = np.arange(len(self.z_rows))
        return out

    @property
    def stiffness_positions(self) -> np.ndarray:
        """Where each Jacobian nonzero goes in the runtime's LDLᵀ storage of K's lower triangle (row i
        holds K(i, i), K(i, i−1), …, K(i, i−KB) at i (KB + 1) + i − j), −1 outside it (solver.c, ldl_of)."""
        z, kw = self.z_of, self.stiffness_band + 1
        i, j = z[self.jac_row], z[self.jac_col]
        return np.where((i >= 0) & (j >= 0) & (i >= j), i * kw + i - j, -1)

    @property
    def stiffness_band(self) -> int:
        """Half-bandwidth of K = ∂(equilibrium)/∂(membrane unknowns) in node order."""
        z = self.z_of
        inside = (z[self.jac_row] >= 0) & (z[self.jac_col] >= 0)
        return int(np.abs(z[self.jac_row[inside]] - z[self.jac_col[inside]]).max())

    @cached_property
    def guid(self) -> str:
        """A digest of everything that defines the model: the FMU's GUID / instantiation token."""
        digest = hashlib.sha256()
        for f in self.functions:
            digest.update(f.serialize().encode())
        for a in (self.w_start, self.theta_default, self.input_start, self.jac_row, self.jac_col):
            digest.update(np.ascontiguousarray(a).tobytes())
        h = digest.hexdigest()
        return f"{{{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}}}"


def law_vector_of(theta: dict, material, true_mode):
    """The law's p (params.law_parameters) from θ by name (PARAMETERS) for μ, μ̄_feq, μ̄_fneq, ε_mr, ε_fr;
    ε0 and κ/μ are the scene's, baked in (κ does not act: every rung has J = 1)."""
    fields = {**material.as_dict(), "mu_Pa": theta["mu"], "mu_feq_ratio": theta["mu_feq_ratio"],
              "mu_fneq_ratio": theta["mu_fneq_ratio"], "eps_mr": theta["eps_mr"], "eps_fr": theta["eps_fr"]}
    return ca.vertcat(*law_parameters(fields, true_mode))


def theta_of(scene, parameters: tuple = PARAMETERS) -> np.ndarray:
    m, g = scene.material, scene.geometry
    theta = [m.mu_Pa, m.mu_feq_ratio, m.mu_fneq_ratio, m.eta_bar_s, m.eps_mr, m.eps_fr, g.radius_m, g.thickness_m]
    if SPIRAL_ANGLE in parameters:
        theta.append(np.radians(scene.fibers.angle_deg))
    return np.array(theta)


def inputs_of(scene) -> np.ndarray:
    """u = (pressure [Pa], matrix field [V/m], fiber field [V/m]) of an axisymmetric scene (one zone)."""
    zone = scene.zones[0] if scene.zones else None
    return np.array([scene.load.pressure_Pa, zone.matrix_field_V_per_m if zone else 0.0,
                     zone.fiber_field_V_per_m if zone else 0.0])


def check_generatable(scene, families: int = 1) -> None:
    """ValueError naming why the scene has no compiled model: not axisymmetric, or not averageable."""
    if families > 1:
        check_averageable(scene)
    elif not scene.is_axisymmetric:
        raise ValueError(f"the compiled reduced model is axisymmetric; scene {scene.name!r} is not (uniform fibers on "
                         "the disc: ask for the orientation average)")


def generate(scene, nodes: int = 40, rung: str = DEFAULT_RUNG, families: int = 1,
             angle_parameter: bool = False) -> GeneratedModel:
    """A rung (reduced.ladder) of an axisymmetric scene as the FMU's CasADi Functions; families > 1:
    uniform fibers orientation-averaged (reduced/averaged.py); angle_parameter: a spiral's angle
    is θ's last entry (SPIRAL_ANGLE) rather than baked in."""
    check_generatable(scene, families)
    data = MembraneScene.from_scene(scene, relaxed=True)
    rung_name, rung = rung, rung_for(rung, nodes, data.twist, families=families)
    layout = rung.layout
    e = rung.expressions
    viscous = scene.material.has_viscous_branch and scene.fibers.architecture != "isotropic"
    N = layout.viscous_states

    Sym = ca.MX if isinstance(e["x"], ca.MX) else ca.SX  # the shell's expressions are MX (reduced/shell.py)
    parameters = parameters_of(scene, angle_parameter)
    theta = Sym.sym("theta", len(parameters))
    named = dict(zip((p.name for p in parameters), (theta[i] for i in range(len(parameters)))))
    mu, eta, R, H = named["mu"], named["eta_bar"], named["radius"], named["thickness"]
    true_mode = law.field_mode_flag(scene.load.field_mode)
    p_law = law_vector_of(named, scene.material, true_mode)
    u = Sym.sym("u", len(INPUT_NAMES))
    load = {name: u[i] for i, name in enumerate(INPUT_NAMES)}
    w = Sym.sym("w", layout.size + (N if viscous else 0))
    order = layout.stage_order(viscous)
    scale_of = np.concatenate([layout.is_position, np.zeros(N if viscous else 0, dtype=bool)])  # lengths / R
    where = np.argsort(order)  # natural unknown j is stage unknown where[j]
    natural = [w[int(where[j])] * R if scale_of[j] else w[int(where[j])] for j in range(w.numel())]
    x_natural = ca.vertcat(*natural[:layout.size])
    q = ca.vertcat(*natural[layout.size:]) if viscous else ca.DM.zeros(N)

    symbols = [e["x"], e["q"], e["R"], e["H"], e["pressure"], e["a0"], e["Em"], e["Ef"], e["p"]]
    a0 = (ca.vertcat(ca.cos(named[SPIRAL_ANGLE.name]), ca.sin(named[SPIRAL_ANGLE.name])) if SPIRAL_ANGLE in parameters
          else ca.DM(data.a0))
    values = [x_natural, q, R, H, load["pressure"], a0, load["matrix_field"], load["fiber_field"], p_law]

    def close(expr):
        return ca.substitute([expr], symbols, values)[0]

    equilibrium = close(e["grad"])
    b, c = Sym.sym("b", N if viscous else 0), Sym.sym("c")
    rate = close(law.viscous_rate(e["I4"], e["q"])) / eta if viscous else Sym(0, 1)
    residual = []
    for j in order:  # ∂Π/∂(x/R) = R ∂Π/∂x for lengths, ∂Π/∂x for angles; over μ H R²
        if j < layout.size:
            residual.append(equilibrium[int(j)] * (R if scale_of[j] else 1.0) / (mu * H * R * R))
        else:
            i = int(j) - layout.size
            residual.append(q[i] - b[i] - c * rate[i])
    G = ca.vertcat(*residual)
    J = ca.jacobian(G, w)
    outputs = close(rung.output_expressions(e))
    I4 = close(e["I4"])
    relaxed_q = relaxed_log_viscous_stretch(I4)

    args, names = [w, b, c, u, theta], ["w", "b", "c", "u", "theta"]
    dw, db, du = Sym.sym("dw", w.numel()), Sym.sym("db", b.numel()), Sym.sym("du", u.numel())
    # forward products for the directional derivatives (implicit function theorem, docs/fmu.md)
    directional = [
        ca.Function("gen_residual_fwd", args + [db, du], [ca.jtimes(G, ca.vertcat(b, u), ca.vertcat(db, du))],
                    names + ["db", "du"], ["dg"]),
        ca.Function("gen_outputs_fwd", [w, u, theta, dw, du], [ca.jtimes(outputs, ca.vertcat(w, u), ca.vertcat(dw, du))],
                    ["w", "u", "theta", "dw", "du"], ["dy"]),
        ca.Function("gen_rate_fwd", [w, u, theta, dw, du], [ca.jtimes(rate, ca.vertcat(w, u), ca.vertcat(dw, du))],
                    ["w", "u", "theta", "dw", "du"], ["drate"]),
    ]
    relaxed_q_function = ca.Function("gen_relaxed_q", [w, theta], [relaxed_q], ["w", "theta"], ["q"])
    # G is linear in c: J(c) = J(c') + (c − c') ∂J/∂c, with ∂J/∂c = −∂rate/∂w in the q rows (J's
    # sparsity, zero elsewhere), so that the runtime moves a kept Jacobian to another c without a
    # Jacobian evaluation
    J_c = ca.project(ca.jacobian(ca.jacobian(G, c), w), J.sparsity())
    functions = [
        ca.Function("gen_residual", args, [G, rate], names, ["g", "rate"]),  # the rate at w too: it is G's q rows
        ca.Function("gen_jacobian", args, [J], names, ["J"]),
        ca.Function("gen_jacobian_c", [w, u, theta], [J_c], ["w", "u", "theta"], ["J_c"]),
        ca.Function("gen_rate", [w, u, theta], [rate], ["w", "u", "theta"], ["rate"]),
        ca.Function("gen_outputs", [w, u, theta], [outputs], ["w", "u", "theta"], ["y"]),
        relaxed_q_function,
        *directional,
    ]
    functions = [_compact(f) for f in functions]
    sp = J.sparsity()
    jac_row, jac_col = np.array(sp.get_triplet()[0]), np.array(sp.get_triplet()[1])
    lower, upper = int(max(0, (jac_row - jac_col).max())), int(max(0, (jac_col - jac_row).max()))

    # position in w of each q, in the rung's q order (the order of b, the rate and the FMU's states);
    # the stage order interleaves them by node, and with several layers or families that is another order
    q_index = np.array([int(where[layout.size + i]) for i in range(len(order) - layout.size)], dtype=int)
    z_rows = np.array([k for k, j in enumerate(order) if j < layout.size], dtype=int)
    area = layout.area_weights()
    weights = np.array([area[j] if j < layout.size else 0.0 for j in order])

    theta_default = theta_of(scene, parameters)
    input_start = inputs_of(scene)
    start_pressure = START_FRACTION * scene.load.pressure_Pa
    natural0 = np.concatenate([layout.initial_guess(data, start_pressure), np.zeros(N if viscous else 0)])
    w_start = np.array([natural0[j] / (scene.geometry.radius_m if scale_of[j] else 1.0) for j in order])
    if viscous:
        w_start[q_index] = np.array(relaxed_q_function(w_start, theta_default)).ravel()
    return GeneratedModel(scene.name, rung_name, layout, viscous, functions, order, w.numel(), len(q_index), q_index, z_rows,
                          jac_row, jac_col, lower, upper, weights, theta_default, input_start, w_start,
                          start_pressure, bool(true_mode), parameters)


def _compact(f: ca.Function) -> ca.Function:
    """f in SX with its common subexpressions shared. The shell's expressions are MX, through one
    element Function mapped over the elements: expanded, the generated C has no copies between
    element calls and computes only the outputs each function uses; shared, a node's sin, cos and
    exp are evaluated once, not once per element that touches it (docs/fmu.md, "Where the time goes")."""
    f = f.expand()
    inputs = f.sx_in()
    return ca.Function(f.name(), inputs, ca.cse(f.call(inputs)), f.name_in(), f.name_out())


def write_sources(model: GeneratedModel, directory) -> list[str]:
    """model.c / model.h (generate_c) and model_data.h (sizes, tables, defaults) into `directory`;
    returns the file names."""
    directory = Path(directory)
    sizes = generate_c(model.functions, directory)
    names = [p.name for p in model.parameters]
    header = [
        "/* Generated by contractile (reduced/codegen.py) from the reduced model; do not edit. */",
        "#ifndef CONTRACTILE_MODEL_DATA_H", "#define CONTRACTILE_MODEL_DATA_H",
        f"#define CX_SCENE \"{model.scene_name}\"",
        f"#define CX_NODES {model.layout.nodes}",
        f"#define CX_NW {model.n_w}", f"#define CX_NQ {model.n_q}", f"#define CX_NU {len(INPUT_NAMES)}",
        f"#define CX_NP {len(model.parameters)}", f"#define CX_NY {model.function('gen_outputs').numel_out(0)}",
        f"#define CX_KL {model.lower}", f"#define CX_KU {model.upper}", f"#define CX_NNZ {len(model.jac_row)}",
        f"#define CX_THETA_FNEQ {names.index('mu_fneq_ratio')}", f"#define CX_THETA_ETA {names.index('eta_bar')}",
        f"#define CX_TRUE_MODE {int(model.true_mode)}",
        "#define CX_PARAMETER_NAMES {" + ", ".join(f'"{n}"' for n in names) + "}",
        "#define CX_INPUT_NAMES {" + ", ".join(f'"{n}"' for n in INPUT_NAMES) + "}",
        *(f"#define CX_IN_{n.upper()} {k}" for k, n in enumerate(INPUT_NAMES)),
        *(f"#define CX_OUT_{n.upper()} {k}" for k, n in enumerate(OUTPUT_NAMES)),
        *(f"#define CX_{k.upper()} {v}" for k, v in sizes.items()),
        c_array("int", "CX_JAC_ROW", model.jac_row), c_array("int", "CX_JAC_COL", model.jac_col),
        c_array("int", "CX_Q_INDEX", model.q_index), c_array("double", "CX_WEIGHT", model.weights),
        f"#define CX_NZ {len(model.z_rows)}", f"#define CX_KB {model.stiffness_band}",
        c_array("int", "CX_Z_OF", model.z_of), c_array("int", "CX_Z_ROWS", model.z_rows),
        c_array("int", "CX_K_POSITION", model.stiffness_positions),
        c_array("double", "CX_THETA_DEFAULT", model.theta_default),
        c_array("double", "CX_THETA_MIN", [p.minimum for p in model.parameters]),
        c_array("double", "CX_THETA_MAX", [p.maximum for p in model.parameters]),
        c_array("double", "CX_INPUT_START", model.input_start), c_array("double", "CX_W_START", model.w_start),
        f"#define CX_W_START_PRESSURE {model.start_pressure!r}",
        "#endif", ""]
    (directory / "model_data.h").write_text("\n".join(header))
    return ["model.c", "model.h", "model_data.h"]
