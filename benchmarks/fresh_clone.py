"""The README's two set-up commands on a fresh clone, in a fresh venv, from a cold kernel cache.

    python benchmarks/fresh_clone.py [--skip-suite]

What a new user meets: `git clone` of this repository's HEAD, a new venv, an empty
CONTRACTILE_CACHE. Timed, each from the shell as the README gives it:
1. `python -m pip install .` then `contractile report`, run from an empty folder outside the
   clone (an installed package has no source tree beside it), cold and then warm; then
   `contractile run` and `contractile fmu build` on two scenes only the sheet rung models;
2. `python -m pip install ".[test]"` then `python -m pytest -q -m "not slow"` and the whole
   suite `python -m pytest -q`, each from a cold cache.
Writes docs/data/fresh-clone.json after each step (benchmarks/record.py: the machine and its load),
so that a proof stopped part-way keeps the steps it finished.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from record import DATA_DIR, write_record

ROOT = Path(__file__).resolve().parents[1]
DATA = DATA_DIR / "fresh-clone.json"
SHEET_SCENES = ("circle-zones-a", "rect-a")  # not axisymmetric: `contractile run` and `fmu build` take the sheet rung


def timed(cmd: str, cwd: Path, env: dict) -> dict:
    """Run `cmd` in a shell; its wall time, exit status and the last lines it printed."""
    start = time.perf_counter()
    proc = subprocess.run(cmd, shell=True, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    tail = (proc.stdout + proc.stderr).strip().splitlines()[-3:]
    if proc.returncode != 0:  # the clone is removed at the end: keep what a failure printed
        kept = Path(tempfile.gettempdir()) / f"fresh-clone-{abs(hash(cmd)) % 10**8}.log"
        kept.write_text(proc.stdout + proc.stderr)
        print(f"          its whole output: {kept}", flush=True)
    print(f"{wall:8.1f} s  exit {proc.returncode}  {cmd}\n          {' | '.join(tail)[:300]}", flush=True)
    return {"command": cmd, "wall_s": wall, "exit_status": proc.returncode, "last_lines": tail}


def pytest_counts(lines: list[str]) -> dict:
    """passed / failed / skipped counts from pytest's summary line."""
    text = " ".join(lines)
    return {k: int(n) for n, k in re.findall(r"(\d+) (passed|failed|skipped|deselected|errors?)", text)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-suite", action="store_true", help="only the install and the main job")
    opts = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="contractile-fresh-"))
    clone, empty = work / "clone", work / "empty"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    empty.mkdir()
    data = {"commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=clone, capture_output=True,
                                     text=True).stdout.strip()}

    def fresh_env(name: str) -> dict:
        venv = work / f"venv-{name}"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        cache = work / f"cache-{name}"
        shutil.rmtree(cache, ignore_errors=True)
        return {**os.environ, "PATH": f"{venv / 'bin'}:{os.environ['PATH']}", "CONTRACTILE_CACHE": str(cache),
                "VIRTUAL_ENV": str(venv)}

    def record(key: str, cmd: str, cwd: Path, env: dict) -> None:
        """Run one step and rewrite the record with it, so that an interrupted proof keeps what it measured."""
        data[key] = timed(cmd, cwd, env)
        data[key]["minutes"] = data[key]["wall_s"] / 60
        if "pytest" in cmd:
            data[key]["counts"] = pytest_counts(data[key]["last_lines"])
        write_record("fresh-clone", data)

    env = fresh_env("main")
    record("install", "python -m pip install -q .", clone, env)
    record("report_cold", f"contractile report --out {work / 'report'}", empty, env)
    record("report_warm", f"contractile report --out {work / 'report2'}", empty, env)
    for scene in SHEET_SCENES:  # the sheet rung and its FMU, as a user meets them
        record(f"run_{scene}", f"contractile run {scene} --model reduced --out {work / scene}", empty, env)
        record(f"fmu_{scene}", f"contractile fmu build --scene {scene} --out {work / scene}.fmu", empty, env)
    if not opts.skip_suite:
        env = fresh_env("test")
        record("install_test", 'python -m pip install -q ".[test]"', clone, env)
        record("not_slow_cold", 'python -m pytest -q -m "not slow" -p no:cacheprovider', clone, env)
        shutil.rmtree(env["CONTRACTILE_CACHE"], ignore_errors=True)
        record("suite_cold", "python -m pytest -q -p no:cacheprovider", clone, env)
    print(f"wrote {DATA}")
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
