"""What the optimisation level buys on the reduced rungs' CasADi-generated C: compile time against call time.

    python benchmarks/compile_flags.py [--rungs membrane:40 shell:40 shell:80] [--levels=-O1,-O3] [--no-record]

For each rung and element count, the C of its largest Functions (the Jacobian, and the membrane's
backward-Euler step Jacobian) is generated as contractile.kernels.compiled generates it, compiled
once per level (wall time of the compiler alone), and called through casadi.external, 200 calls
inside one casadi map so that Python's cost of a call is spread over them (median of 7 runs, in
microseconds per call of the compiled code). The
generated code is straight-line arithmetic, which -O1 already schedules; the figures say whether
-O3's extra passes pay for their compile time. Then what a user of the Python path sees, per level
in a fresh process: `contractile run`'s steady solve and step response (reduced.steady.solve_steady,
reduced.dae.step_response) on the default scene, compiled first and then timed (median of 5, CPU
seconds). The figures go to docs/data/compile_flags.json.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from record import write_record
from contractile.kernels import c_compiler
from contractile.pointloop import casadi_source
from contractile.reduced.ladder import rung_for

FUNCTIONS = ("jacobian", "step_jacobian")


def generated_functions(rung: str, nodes: int) -> dict[str, ca.Function]:
    """The rung's symbolic Functions of FUNCTIONS, as reduced/membrane.py compiled_functions builds them."""
    captured = {}
    import contractile.reduced.membrane as membrane

    original = membrane.compiled
    membrane.compiled = lambda f: captured.setdefault(f.name(), f)
    try:
        model = rung_for(rung, nodes, twist=True)
        model.functions  # noqa: B018 (builds, and so captures, every Function)
    finally:
        membrane.compiled = original
    return {name: f for name, f in captured.items() if name.split("_", 1)[1] in FUNCTIONS}


def per_call_us(library: Path, function: ca.Function, calls: int = 200) -> float:
    """Microseconds per call of the compiled code itself: `calls` calls inside one casadi map
    (serial), so that Python's cost of one call is spread over them; median of 7."""
    mapped = ca.external(function.name(), str(library)).map(calls, "serial")
    rng = np.random.default_rng(0)
    args = [np.tile(rng.uniform(0.5, 1.0, (function.size1_in(i), 1)), (1, calls)) for i in range(function.n_in())]
    mapped(*args)
    runs = []
    for _ in range(7):
        start = time.perf_counter()
        mapped(*args)
        runs.append((time.perf_counter() - start) / calls)
    return 1e6 * float(np.median(runs))


def measure(function: ca.Function, level: str, tmp: Path) -> dict:
    source = tmp / f"{function.name()}.c"
    source.write_text(casadi_source(function))
    library = tmp / f"{function.name()}{level}.so"
    start = time.perf_counter()
    subprocess.run([c_compiler(), level, "-fPIC", "-shared", str(source), "-o", str(library), "-lm"], check=True)
    return {"compile_s": time.perf_counter() - start, "call_us": per_call_us(library, function),
            "source_kB": source.stat().st_size / 1e3}


END_TO_END = """
import json, statistics, sys, time
import contractile.kernels as kernels
kernels.GENERATED_FLAGS = (sys.argv[1],)
kernels.cache_dir = lambda: __import__("pathlib").Path(sys.argv[2])
from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.reduced.dae import step_response
from contractile.reduced.steady import solve_steady
steady, transient = load_scene(DEFAULT_SCENE), load_scene(DEFAULT_SCENE, ["protocol.steady=false"])
out = {}
for rung, n in [tuple(s.split(":")) for s in sys.argv[3:]]:
    n = int(n)
    for name, call in (("steady", lambda: solve_steady(steady, n, rung=rung)),
                       ("transient", lambda: step_response(transient, n, rung=rung))):
        call()
        cpu = []
        for _ in range(5):
            start = time.process_time()
            call()
            cpu.append(time.process_time() - start)
        out[f"{rung}{n}_{name}_cpu_s"] = statistics.median(cpu)
print(json.dumps(out))
"""


def end_to_end(level: str, rungs: list[str], tmp: Path) -> dict:
    """The Python path's steady solve and step response with the rungs' Functions compiled at `level`,
    in a fresh process with its own kernel cache (END_TO_END)."""
    cache = tmp / f"cache{level}"
    cache.mkdir()
    proc = subprocess.run([sys.executable, "-c", END_TO_END, level, str(cache), *rungs], capture_output=True,
                          text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rungs", nargs="+", default=["membrane:40", "shell:40", "shell:80"])
    parser.add_argument("--levels", default="-O1,-O3", help="comma-separated, e.g. -O1,-O2,-O3")
    parser.add_argument("--no-record", action="store_true")
    opts = parser.parse_args(argv)
    opts.levels = opts.levels.split(",")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for spec in opts.rungs:
            rung, nodes = spec.split(":")
            for name, function in generated_functions(rung, int(nodes)).items():
                row = {level: measure(function, level, Path(tmp)) for level in opts.levels}
                first, last = opts.levels[0], opts.levels[-1]
                row["compile_ratio"] = row[last]["compile_s"] / row[first]["compile_s"]
                row["call_ratio"] = row[last]["call_us"] / row[first]["call_us"]
                key = f"{name}_N{nodes}"
                rows[key] = row
                print(f"{key:28s} {row[first]['source_kB']:7.0f} kB  "
                      + "  ".join(f"{lv}: compile {row[lv]['compile_s']:6.2f} s, call {row[lv]['call_us']:7.1f} us"
                                  for lv in opts.levels)
                      + f"  | {last}/{first}: compile {row['compile_ratio']:.2f}x, call {row['call_ratio']:.3f}x",
                      flush=True)
        runs = {level: end_to_end(level, opts.rungs[:2], Path(tmp)) for level in opts.levels}
    for key in runs[opts.levels[0]]:
        print(f"{key:28s} " + "  ".join(f"{lv}: {1e3 * runs[lv][key]:8.1f} ms CPU" for lv in opts.levels))
    if not opts.no_record:
        print(f"wrote {write_record('compile_flags', {'levels': opts.levels, 'rows': rows, 'python_path': runs})}")


if __name__ == "__main__":
    main()
