"""Build and run benchmarks/fmu_driver.c (a minimal FMI 2.0 host in C) against an FMU's binary."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

SOURCE = Path(__file__).with_name("fmu_driver.c")


def compile_driver(fmu_path, workdir, debug: bool = False) -> tuple[Path, Path, str]:
    """Unzip the FMU into workdir, compile the driver against its headers: (driver, binary, guid)."""
    from fmpy import read_model_description

    from contractile.fmu.build import binary_path

    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    workdir = Path(workdir)
    tree = workdir / "fmu"
    zipfile.ZipFile(fmu_path).extractall(tree)
    driver = workdir / "driver"
    flags = ["-O1", "-g"] if debug else ["-O2"]
    subprocess.run([compiler, *flags, f"-I{tree / 'sources'}", str(SOURCE), "-o", str(driver), "-ldl", "-lm"],
                   check=True)
    md = read_model_description(str(fmu_path))
    return driver, tree / binary_path(2, identifier=md.coSimulation.modelIdentifier), md.guid


def time_loop(driver, binary, guid, h: float, t_end: float, repeats: int, shape: str, input_index: int, base: float,
              amplitude: float, counts: tuple[int, int] | None = None) -> dict:
    """The loop as importers run it (fmu_driver.c `loop`): per step set the input, doStep, read all outputs.
    Returns the mean, median, 99th percentile and worst of the steps' costs (each step's median over the
    repeats), when the worst came and the worst after the first step, the wall time per step of a whole
    run (its median over the repeats), the median cost of reading the outputs alone, in seconds,
    the last outputs (y0, y1, ...; the 1D rungs' also by name) and the size of the serialized FMU state
    at the end [bytes]. `counts`: the model's (inputs, outputs), for the sheet rung's FMU; input_index
    −1 then scales every input after the pressure from its start value by base + amplitude shape(t)."""
    extra = [] if counts is None else [str(counts[0]), str(counts[1])]
    proc = subprocess.run([str(driver), str(binary), guid, "loop", repr(h), repr(t_end), str(repeats), shape,
                           str(input_index), repr(base), repr(amplitude), *extra], capture_output=True, text=True,
                          check=True)
    return {k: float(v) for k, v in (item.split("=") for item in proc.stdout.split())}
