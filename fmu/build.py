"""`contractile fmu build`: the reduced model as an FMU file.

    generate (reduced.codegen: CasADi C + tables, the integrator runtime) → add
    the FMI layers, fmu_data.h and the FMI headers →
    modelDescription.xml (and buildDescription.xml for FMI 3) → compile the
    binary for this platform with the system C compiler → zip, atomically.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from contractile.kernels import c_compiler
from contractile.fmu import ode
from contractile.fmu.description import (MODEL_IDENTIFIER, build_description, description_xml, model_description,
                                         sources, write_parameter_header)
from contractile.fmu.interface import write_interface_header
from contractile.reduced.codegen import RUNTIME as MODEL_RUNTIME
from contractile.reduced.codegen import generate, write_sources
from contractile.reduced.ladder import DEFAULT_RUNG

RUNTIME = Path(__file__).parent / "runtime"  # the FMI layers; the integrator is reduced/runtime
# Where build() can compile the binary: `cc` (GCC or Clang flags, CFLAGS) making a 64-bit shared library.
SYSTEMS = {"Linux": ("linux", ".so"), "Darwin": ("darwin", ".dylib")}  # platform.system(): FMI name, suffix
MACHINES = {"x86_64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}  # platform.machine(): FMI 3 architecture
HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
           3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99")


# Each rung's elements by default. The shell's 12 are the coarsest that meet 1 % on the steady
# peak and 2 % on t90 against the full field on the default scene (N = 10 misses t90 by 2.9 %;
# tests/test_fmu_default.py measures both, docs/fmu.md quotes them); no N brings the membrane
# within 1 % there (+15.6 %: it has no bending).
DEFAULT_NODES = {"cap": 1, "membrane": 40, "shell": 12}


class FMUBuildError(RuntimeError):
    """The FMU could not be built (no compiler, a compile error, a bad option)."""


def binary_path(version: int, system: str | None = None, machine: str | None = None,
                identifier: str = MODEL_IDENTIFIER) -> str:
    """The binary's path in the FMU, for this platform or for `system` and `machine` as platform.system()
    and platform.machine() name them: binaries/linux64/….so (FMI 2), binaries/aarch64-darwin/….dylib (FMI 3)."""
    system = platform.system() if system is None else system
    machine = platform.machine() if machine is None else machine
    if system not in SYSTEMS or machine not in MACHINES:
        raise FMUBuildError(f"cannot build the FMU's binary on {system} {machine}: build() compiles it with `cc` and "
                            "GCC/Clang flags, for Linux and macOS on x86_64 or aarch64 only; build the FMU there (it "
                            "carries its C sources, for other toolchains)")
    name, suffix = SYSTEMS[system]
    folder = f"{name}64" if version == 2 else f"{MACHINES[machine]}-{name}"
    return f"binaries/{folder}/{identifier}{suffix}"


def fmi_headers() -> Path:
    """The standard's headers, as fmpy ships them (they are the FMI API, not ours)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build(scene, out, version: int = 2, nodes: int | None = None, rung: str = DEFAULT_RUNG, families: int = 1) -> Path:
    """Write the FMU of `rung` (contractile.reduced.ladder; default the shell, the most accurate)
    with `nodes` elements (default DEFAULT_NODES) for `scene` to `out`; return its path."""
    nodes = DEFAULT_NODES.get(rung, 40) if nodes is None else nodes
    if version not in (2, 3):
        raise FMUBuildError(f"--fmi must be 2 or 3, got {version!r}")
    binary_name = binary_path(version)
    compiler = c_compiler()
    if compiler is None:
        raise FMUBuildError("no C compiler found: set CC (the FMU's binary is built with the system C compiler)")
    model = generate(scene, nodes, rung, families)
    out = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "fmu")
        src = root / "sources"
        src.mkdir(parents=True)
        write_sources(model, src)
        write_interface_header(model, src)
        write_parameter_header(model, src)
        for name in ("solver.h", "solver.c"):
            shutil.copy(MODEL_RUNTIME / name, src / name)
        for name in ("component.h", "component.c", f"fmi{version}.c"):
            shutil.copy(RUNTIME / name, src / name)
        (root / "modelDescription.xml").write_text(model_description(model, version))
        if version == 3:
            (src / "buildDescription.xml").write_text(build_description(version))
        _compile_and_zip(root, version, binary_name, sources(version), compiler, out)
    return out


def build_supply(model, out, version: int = 2) -> Path:
    """Write the FMU of a plain ODE `model` (fmu/supply.py: generate) to `out`: the same runtime
    (component.c, the FMI layers) with the ODE integrator (runtime/ode.c) in place of the membrane's."""
    if version not in (2, 3):
        raise FMUBuildError(f"--fmi must be 2 or 3, got {version!r}")
    binary_name = binary_path(version, identifier=model.identifier)
    compiler = c_compiler()
    if compiler is None:
        raise FMUBuildError("no C compiler found: set CC (the FMU's binary is built with the system C compiler)")
    files = (*ode.RUNTIME_SOURCES, f"fmi{version}.c")
    out = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "fmu")
        src = root / "sources"
        src.mkdir(parents=True)
        ode.write_sources(model, src)
        for name in ("ode.h", "ode.c", "component.h", "component.c", f"fmi{version}.c"):
            shutil.copy(RUNTIME / name, src / name)
        (root / "modelDescription.xml").write_text(
            description_xml(ode.variables(model), model.guid, model.description, model.n_q, version, model.identifier,
                            files))
        if version == 3:
            (src / "buildDescription.xml").write_text(build_description(version, files, model.identifier))
        _compile_and_zip(root, version, binary_name, files, compiler, out)
    return out


def _compile_and_zip(root: Path, version: int, binary_name: str, files, compiler: str, out: Path) -> None:
    """Add the FMI headers, compile `files` of root/sources into the binary, zip root to `out` atomically."""
    src = root / "sources"
    for name in HEADERS[version]:
        shutil.copy(fmi_headers() / name, src / name)
    binary = root / binary_name
    binary.parent.mkdir(parents=True)
    cmd = [compiler, *CFLAGS, f"-I{src}", *[str(src / f) for f in files], "-o", str(binary), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FMUBuildError(f"compiling the FMU failed:\n{proc.stderr[-3000:]}")
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(root.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(root).as_posix())
    os.replace(partial, out)  # never a half-written FMU
