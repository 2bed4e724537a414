"""Where an FMU's step spends its instructions: the host's loop under callgrind, before and after.

    python benchmarks/fmu_profile.py [--configs shell:12 membrane:40] [--before ed09ff5] [--record fmu_profile]

The loop of benchmarks/fmu.py (fmu_driver.c `loop`: the fiber sine at 1 ms for 3 s, one repeat, the
input set, doStep and every output read each step) runs under `valgrind --tool=callgrind`, on the
FMU this checkout builds and on the one the code at --before builds (benchmarks/fmu_before.py).
Instruction counts do not depend on the machine's load, so they are the evidence of where the time
goes; benchmarks/fmu.py's wall times are the figures of the goals. Per build: the instructions per
step of the whole loop, and the inclusive instructions per step, and calls per step, of each
function of the step (callgrind_annotate --inclusive=yes), matched by the end of its name (the FMU
prefixes its symbols with its model identifier).

Writes docs/data/RECORD.json (default fmu_profile).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from fmu_before import build_before, install
from fmu_driver import compile_driver
from record import write_record
from contractile.scene import DEFAULT_SCENE, load_scene
from contractile.fmu.build import build

STEPS, H = 3000, 1e-3
# the step's parts, by the end of their names: the generated functions, then the runtime's
FUNCTIONS = ("fmi2DoStep", "fmi2GetReal", "cx_step", "gen_residual", "gen_jacobian", "gen_jacobian_c", "gen_rate",
             "gen_outputs", "band_solve", "band_factor", "lu_of", "verify", "ldl_of", "smallest_eigenvalue",
             "save_point", "move_to")


def profile(path: Path, work: Path) -> dict:
    """Instructions per step, in all and per function (inclusive), and calls per step, of the loop on `path`."""
    driver, binary, guid = compile_driver(path, work)
    out = work / "callgrind.out"
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", str(driver), str(binary), guid,
                    "loop", repr(H), repr(STEPS * H), "1", "sine", "2", "6e6", "6e6"], check=True, capture_output=True)
    inclusive = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
                               capture_output=True, text=True, check=True).stdout
    calls = subprocess.run(["callgrind_annotate", "--tree=caller", "--threshold=100", str(out)],
                           capture_output=True, text=True, check=True).stdout
    total = int(re.search(r"([\d,]+) \(100\.0%\)\s+PROGRAM TOTALS", inclusive).group(1).replace(",", ""))
    per_function = {}
    for name in FUNCTIONS:
        pattern = rf"^\s*([\d,]+) \(\s*[\d.]+%\)\s+\S*:(?:\w+_)?{name}(?:\.\w+)*\s"
        costs = [int(m.group(1).replace(",", "")) for m in re.finditer(pattern, inclusive, re.M)]
        count = sum(int(m.group(1).replace(",", "")) for m in
                    re.finditer(r"^\s*[\d,]+ \(\s*[\d.]+%\)\s+<\s+\S+ \(([\d,]+)x\)", _callers(calls, name), re.M))
        if costs:
            per_function[name] = {"instructions_per_step": max(costs) / STEPS, "calls_per_step": count / STEPS}
    return {"instructions_per_step": total / STEPS, "functions": per_function}


def _callers(tree: str, name: str) -> str:
    """The caller lines (`< ... (Nx)`) above the line of `name` itself in callgrind_annotate --tree=caller."""
    blocks = tree.split("\n\n")
    pattern = re.compile(rf"\*\s+\S*:(?:\w+_)?{name}(?:\.\w+)*\s")
    return "\n".join(block for block in blocks if pattern.search(block))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=["shell:12", "membrane:40"], help="rung:elements")
    parser.add_argument("--before", default="ed09ff5", help="the commit whose FMU is the before ('none': no before)")
    parser.add_argument("--record", default="fmu_profile", help="the data file's name in docs/data/")
    opts = parser.parse_args(argv)
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed")
    scene = load_scene(DEFAULT_SCENE)
    data = {"scene": DEFAULT_SCENE, "steps": STEPS, "step_s": H, "before_commit": opts.before, "after": {}, "before": {}}
    with tempfile.TemporaryDirectory() as tmp:
        site = install(opts.before, Path(tmp, "before")) if opts.before != "none" else None
        for config in opts.configs:
            rung, _, n = config.partition(":")
            builds = {"after": build(scene, Path(tmp, f"{rung}{n}.fmu"), 2, int(n), rung)}
            if site is not None:
                builds["before"] = build_before(site, DEFAULT_SCENE, Path(tmp, f"{rung}{n}-before.fmu"), 2, int(n), rung)
            for which, path in builds.items():
                data[which][config] = profile(path, Path(tmp, f"{which}-{rung}{n}"))
                figures = data[which][config]
                print(f"{config} {which}: {figures['instructions_per_step']:,.0f} instructions a step", flush=True)
                for name, f in figures["functions"].items():
                    print(f"    {name:22s} {f['instructions_per_step']:>10,.0f} a step, {f['calls_per_step']:.3f} calls",
                          flush=True)
    path = write_record(opts.record, data)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
