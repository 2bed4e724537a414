"""The 3D time protocol's mesh study: each time measure at medium, fine and paper, and Richardson's estimate.

    python benchmarks/fullfield_transient_mesh.py [--scenes S ...] [--record NAME]

Runs the default time protocol (the default step schedule) of each scene at 3D `medium` and `fine`
(one thread, the factorization kept across stages: solve_transient's keep_factorization) and reads
`paper` from the committed reference (reference/fullfield/S-transient.json: its raw values at the
default schedule, `reference_level_default_steps`, before the time study's correction; the viscous τ
from its stored curve). Each measure (the instantaneous fraction, the viscous remainder's time
constant, t90) gets the three-level study of the steady reference (app/reference_build.richardson,
in-plane ratios 2 and 3: fullfield/mesh.py STUDY_RATIOS), and the normalized response's largest
distance of each level from paper's (quantities.response_distance, at paper's samples). `--record NAME`
writes docs/data/NAME.json (benchmarks/record.py).
"""

from __future__ import annotations

import argparse
import json
import time

from fullfield import threads_env  # benchmarks/fullfield.py

LEVELS = ("medium", "fine")
MEASURES = ("instant_fraction", "viscous_tau_s", "t90_s")


def level_run(scene_name: str, level: str) -> dict:
    from contractile.app.accuracy import record_curve
    from contractile.fullfield.transient import solve_transient
    from contractile.scene import load_scene

    start, cpu = time.perf_counter(), time.process_time()
    out = solve_transient(load_scene(scene_name, ["protocol.steady=false"]), level, keep_factorization=True)
    final = out.metrics["final_relaxed_peak_deflection_m"]
    _, curve = record_curve({"t_s": out.t_s, "peak_deflection_m": out.peak_m}, final)
    return {"wall_s": time.perf_counter() - start, "cpu_s": time.process_time() - cpu,
            **{key: out.metrics[key] for key in MEASURES}, "curve": curve}


def paper_values(scene_name: str) -> dict:
    from contractile.app.accuracy import reference_time
    from contractile.reference import reference_dir

    data = json.loads((reference_dir() / f"{scene_name}-transient.json").read_text())["data"]
    study = data["time_study"]
    measures = reference_time(data)  # τ from the stored curve: paper's own steps
    raw = {key: study[key].get("reference_level_default_steps", data[key]) for key in ("instant_fraction", "t90_s")}
    return {**raw, "viscous_tau_s": measures["viscous_tau_s"], "curve": measures["response"], "wall_s": data["wall_s"]}


def study(scene_name: str) -> dict:
    from contractile.app.reference_build import richardson
    from contractile.fullfield.mesh import STUDY_RATIOS
    from contractile.quantities import response_at, response_distance

    runs = {level: level_run(scene_name, level) for level in LEVELS}
    runs["paper"] = paper_values(scene_name)
    ratios = (float(STUDY_RATIOS[("medium", "fine")]), float(STUDY_RATIOS[("fine", "paper")]))
    out = {"levels": [*LEVELS, "paper"], "ratios": list(ratios), "wall_s": {k: r["wall_s"] for k, r in runs.items()},
           "cpu_s": {k: runs[k]["cpu_s"] for k in LEVELS}}
    for key in MEASURES:
        values = [runs[level][key] for level in out["levels"]]
        entry = {"values": values}
        if all(v for v in values):
            entry |= richardson(values, ratios)
        else:
            entry |= {"observed_order": None, "extrapolated": None, "estimated_error": None}
        out[key] = entry
    ref_t, ref_f = runs["paper"]["curve"]
    out["response_distance_from_paper"] = {level: response_distance(ref_f, response_at(ref_t, *runs[level]["curve"]))
                                           for level in LEVELS}
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="+", default=["circle-matrix10", "circle-fiber12"])
    parser.add_argument("--record", metavar="NAME", help="write the figures to docs/data/NAME.json")
    opts = parser.parse_args(argv)
    import os

    os.environ.update(threads_env(1))
    data = {}
    for scene in opts.scenes:
        data[scene] = study(scene)
        s = data[scene]
        print(f"{scene}: levels {s['levels']}, CPU {s['cpu_s']}")
        for key in MEASURES:
            e = s[key]
            print(f"  {key:<18} " + "  ".join(f"{v:.7f}" if v is not None else "None" for v in e["values"])
                  + f"  order {e['observed_order']}  estimated error {e['estimated_error']}", flush=True)
        print(f"  response distance from paper: {s['response_distance_from_paper']}", flush=True)
    if opts.record:
        from record import write_record

        write_record(opts.record, data)


if __name__ == "__main__":
    main()
