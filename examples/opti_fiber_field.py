"""The reduced model in casadi.Opti: pick the fiber field for a wanted deflection.

    python examples/opti_fiber_field.py [--rung membrane|shell] [--nodes 12] [--plot out.png]

1. Steady design: the fiber field [MV/m] whose fully relaxed state has a
   peak deflection of 1.90 mm (circle-spiral45-fiber12, 100 Pa). The
   equilibrium alg(z, u) = 0 is a constraint; ipopt finds z and the field
   together. Checked afterwards by the steady solver and the pull-in margin.
2. A field trajectory: piecewise-constant fiber fields on 0.05 s intervals,
   switched on at t = 0 from the relaxed passive state, that bring the peak
   to 1.90 mm by 0.5 s and hold it there. The viscous branch relaxes under
   the field and the sheet keeps flattening, so the field has to ease off. The DAE is discretised by backward Euler inside Opti
   (dx = h·ode, alg = 0 at each interval's end); the controls are then
   replayed through IDAS (model.integrator) to show the discretisation error.

docs/control.md explains each line for people who do not want the mechanics.
"""

from __future__ import annotations

import argparse

import casadi as ca
import numpy as np

from contractile.scene import load_scene
from contractile.reduced.dae import build
from contractile.reduced.steady import solve_steady

SCENE = "circle-spiral45-fiber12"
TARGET_M = 1.90e-3
FIELD_MAX_MV_PER_M = 15.0


def quiet_ipopt(opti: ca.Opti) -> None:
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10})


def steady_field(rung: str, nodes: int) -> dict:
    """The fiber field [V/m] whose relaxed steady peak is TARGET_M, Opti's peak, the steady
    solver's peak at that field, and the pull-in margin there."""
    scene = load_scene(SCENE)
    model = build(scene, nodes, steady=True, rung=rung)  # no viscous states: alg(z, u) only
    none = ca.DM.zeros(0)
    opti = ca.Opti()
    z, field = opti.variable(model.n_z), opti.variable()  # field in MV/m: well scaled for ipopt
    u = ca.vertcat(model.u0[0], 0.0, 1e6 * field)  # pressure [Pa], matrix field, fiber field [V/m]
    opti.subject_to(model.alg(none, z, u) == 0)
    opti.subject_to(opti.bounded(0.0, field, FIELD_MAX_MV_PER_M))
    peak = model.outputs(none, z, u)[0]
    opti.minimize(((peak - TARGET_M) / 1e-3) ** 2)
    opti.set_initial(z, model.z0)
    quiet_ipopt(opti)
    solution = opti.solve()
    found = 1e6 * float(solution.value(field))
    margin = model.pullin_margin(none, solution.value(z), [model.u0[0], 0.0, found])
    check = solve_steady(load_scene(SCENE, [f"zones.0.fiber_field_MV_per_m={found / 1e6}"]), nodes, rung=rung)
    print(f"steady: fiber field {found / 1e6:.4f} MV/m gives {1e3 * float(solution.value(peak)):.5f} mm in Opti, "
          f"{1e3 * check.profile()['z'][0]:.5f} mm by the steady solver; pull-in margin {margin:.3f} (> 0: stable)")
    return {"field_V_per_m": found, "opti_peak_m": float(solution.value(peak)), "steady_peak_m": check.profile()["z"][0],
            "pullin_margin": margin}


def field_trajectory(rung: str, nodes: int, intervals: int = 20, step: float = 0.05, substeps: int = 5):
    """Piecewise-constant fiber fields [V/m] tracking TARGET_M from 0.5 s on; the Opti and IDAS peaks."""
    scene = load_scene(SCENE, ["protocol.steady=false"])
    model = build(scene, nodes, rung=rung)  # x: viscous log stretches, z: membrane unknowns
    h = step / substeps
    opti = ca.Opti()
    fields = opti.variable(intervals)  # MV/m
    x, z = ca.DM(model.x0), opti.variable(model.n_z, intervals * substeps)
    peaks, cost = [], 0
    for k in range(intervals):
        u = ca.vertcat(model.u0[0], 0.0, 1e6 * fields[k])
        for j in range(substeps):  # backward Euler: x+ = x + h ode(x+, z+, u), alg(x+, z+, u) = 0
            zk = z[:, k * substeps + j]
            x_next = opti.variable(model.n_x)
            opti.subject_to(x_next == x + h * model.ode(x_next, zk, u))
            opti.subject_to(model.alg(x_next, zk, u) == 0)
            opti.set_initial(zk, model.z0)
            opti.set_initial(x_next, model.x0)
            x = x_next
        peak = model.outputs(x, zk, u)[0]
        peaks.append(peak)
        weight = 1.0 if (k + 1) * step >= 0.5 else 0.0  # free for 0.5 s, then hold the target
        cost += weight * ((peak - TARGET_M) / 1e-3) ** 2
        if k:
            cost += 1e-4 * (fields[k] - fields[k - 1]) ** 2  # a little smoothness
    opti.minimize(cost)
    opti.subject_to(opti.bounded(0.0, fields, FIELD_MAX_MV_PER_M))
    opti.set_initial(fields, 10.0)
    quiet_ipopt(opti)
    solution = opti.solve()
    applied = 1e6 * np.array(solution.value(fields)).ravel()
    # replay through IDAS, interval by interval, from the relaxed passive state
    xk, zk, replay = model.x0, model.z0, []
    for k in range(intervals):
        u = [model.u0[0], 0.0, applied[k]]
        out = model.integrator([0.0, step])(x0=xk, z0=zk, p=u)
        xk, zk = np.array(out["xf"]).ravel(), np.array(out["zf"]).ravel()
        replay.append(float(model.outputs(xk, zk, u)[0]))
    opti_peaks = np.array([float(solution.value(p)) for p in peaks])
    times = step * np.arange(1, intervals + 1)
    held = times >= 0.5
    print("trajectory: t [s]  field [MV/m]  peak Opti [mm]  peak IDAS [mm]")
    for t, f, a, b in zip(times, applied, opti_peaks, replay):
        print(f"  {t:5.2f}  {f / 1e6:10.4f}  {1e3 * a:12.5f}  {1e3 * b:12.5f}")
    print(f"held part: Opti within {1e3 * np.abs(opti_peaks[held] - TARGET_M).max():.2e} mm of the target, IDAS within "
          f"{1e3 * np.abs(np.array(replay)[held] - TARGET_M).max():.2e} mm (backward Euler at h = {h} s)")
    return times, applied, opti_peaks, np.array(replay)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rung", default="membrane", choices=["membrane", "shell"])
    parser.add_argument("--nodes", type=int, default=12)
    parser.add_argument("--plot", help="write a PNG of the trajectory (needs matplotlib)")
    opts = parser.parse_args(argv)
    steady_field(opts.rung, opts.nodes)
    times, applied, opti_peaks, replay = field_trajectory(opts.rung, opts.nodes)
    if opts.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
        top.step(times, applied / 1e6, where="post")
        top.set_ylabel("fiber field [MV/m]")
        bottom.plot(times, 1e3 * opti_peaks, "o-", label="Opti (backward Euler)")
        bottom.plot(times, 1e3 * replay, "x--", label="IDAS replay")
        bottom.axhline(1e3 * TARGET_M, color="k", lw=0.5)
        bottom.set_xlabel("time after the start [s]")
        bottom.set_ylabel("peak deflection [mm]")
        bottom.legend()
        fig.tight_layout()
        fig.savefig(opts.plot, dpi=120)
        print(f"wrote {opts.plot}")


if __name__ == "__main__":
    main()
