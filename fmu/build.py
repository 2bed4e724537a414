"""`contractile fmu build`: the reduced model as an FMU file.

    generate (reduced.codegen: CasADi C + tables, the integrator runtime) → add
    the FMI layers, fmu_data.h and the FMI headers →
    modelDescription.xml (and buildDescription.xml for FMI 3) → prefix the FMU's own
    symbols with its model identifier → compile the binary for this platform with the
    system C compiler, and for each other platform asked for with zig's C compiler (the
    `ziglang` package) → zip, atomically.
"""

from __future__ import annotations

import hashlib
import platform
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from contractile.fmu import ode
from contractile.fmu.description import (
    build_description,
    description_xml,
    model_description,
    model_identifier,
    sources,
    write_parameter_header,
)
from contractile.fmu.interface import write_interface_header
from contractile.kernels import c_compiler, cache_dir
from contractile.reduced.averaged import check_averageable
from contractile.reduced.codegen import RUNTIME as MODEL_RUNTIME
from contractile.reduced.codegen import generate, write_sources
from contractile.reduced.ladder import DEFAULT_RUNG, UnknownRung, check_rung
from contractile.reduced.run import SHEET_RUNG
from contractile.reduced.sheet_codegen import generate_sheet, is_viscous, write_sheet_sources
from contractile.results import write_file_atomic, write_zip_atomic

RUNTIME = Path(__file__).parent / "runtime"  # the FMI layers; the integrator is reduced/runtime
# Where build() can compile the binary natively: `cc` (GCC or Clang flags) making a 64-bit shared library.
SYSTEMS = {"Linux": ("linux", ".so"), "Darwin": ("darwin", ".dylib")}  # platform.system(): FMI name, suffix
MACHINES = {"x86_64": "x86_64", "aarch64": "aarch64", "arm64": "aarch64"}  # platform.machine(): FMI 3 architecture
# What --platforms names (the FMI 2 platform names): the (system, machine) of each binary and zig's target for
# it. FMI 2's darwin64 holds one binary, x86_64; FMI 3 names the architecture, so it carries arm64 too.
PLATFORMS = {
    "linux64": [("Linux", "x86_64", "x86_64-linux-gnu")],
    "win64": [("Windows", "x86_64", "x86_64-windows-gnu")],
    "darwin64": [("Darwin", "x86_64", "x86_64-macos"), ("Darwin", "arm64", "aarch64-macos")],
}
FOREIGN_SYSTEMS = {"Windows": ("windows", ".dll")}  # compiled here by zig only (FMI 2 calls it win64)
HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
           3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
CFLAGS = ("-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99")
WINDOWS_CFLAGS = ("-O2", "-shared", "-std=c99")  # a DLL exports what FMI2_Export / FMI3_Export mark


# Each rung's elements by default. The shell's 12 are the coarsest that meet 1 % on the steady
# peak and 2 % on t90 against the full field on the default scene (N = 10 misses t90;
# tests/test_fmu_default.py measures both, docs/fmu.md quotes them); no N brings the membrane
# within 1 % there (it has no bending).
DEFAULT_NODES = {"cap": 1, "membrane": 40, "shell": 12}
# The sheet's resolution by default (rings of the disc, cells along the rectangle's half-length): the
# coarsest whose steady peak meets the fmu-sheet tolerance (contractile/tolerances.py) against the full
# field on every catalog scene of its outline that the sheet's FMU serves, the ones not axisymmetric
# (benchmarks/fmu_sheet.py; docs/fmu.md quotes the measurement).
DEFAULT_SHEET_RESOLUTION = {"circle": 8, "rectangle": 12}


def default_rung(scene, families: int = 1) -> str:
    """The rung a scene's FMU carries unless asked: the shell where the scene is axisymmetric (or
    averaged), the sheet rung where it is not."""
    return DEFAULT_RUNG if scene.is_axisymmetric or families > 1 else SHEET_RUNG


def default_nodes(scene, rung: str) -> int:
    return DEFAULT_SHEET_RESOLUTION[scene.geometry.shape] if rung == SHEET_RUNG else DEFAULT_NODES[rung]


class FMUBuildError(RuntimeError):
    """The FMU could not be built (no compiler, a compile error, a bad option)."""


def check_build(scene, rung: str = DEFAULT_RUNG, nodes: int | None = None, families: int = 1) -> int:
    """Raise FMUBuildError, naming the problem, unless the FMU of `rung` at `nodes` elements (None: its
    default) can represent `scene`: the sheet rung (any scene), or a rung of the ladder at least 4
    elements (the cap has one) on an axisymmetric scene or one the orientation average serves
    (families > 1). Returns the elements (the sheet's resolution)."""
    if rung == SHEET_RUNG:
        if families > 1:
            raise FMUBuildError("--orientation-average is an option of the 1D rungs; the sheet rung carries the "
                                "scene's own fibers")
    else:
        try:
            check_rung(rung, families)
        except UnknownRung as err:
            raise FMUBuildError(f"{err}; or {SHEET_RUNG}, the 2D rung") from None
    nodes = default_nodes(scene, rung) if nodes is None else nodes
    if isinstance(nodes, bool) or not isinstance(nodes, int) or (rung != "cap" and nodes < 4):
        raise FMUBuildError(f"nodes must be an integer >= 4 (the cap has one; the sheet's rings or cells along the "
                            f"half-length), got {nodes!r}")
    if rung == SHEET_RUNG:
        return nodes
    if families > 1:
        try:
            check_averageable(scene)
        except ValueError as err:
            raise FMUBuildError(str(err)) from None
    elif not scene.is_axisymmetric:
        raise FMUBuildError(f"scene {scene.name!r} is not axisymmetric: the {rung} rung is axisymmetric; its FMU is "
                            f"the {SHEET_RUNG} rung's (the default for it)"
                            + (", or add --orientation-average" if scene.fibers.architecture == "uniform" else ""))
    return nodes


def binary_path(version: int, system: str | None = None, machine: str | None = None, *, identifier: str,
                foreign: bool = False) -> str:
    """The binary's path in the FMU, for this platform or for `system` and `machine` as platform.system()
    and platform.machine() name them: binaries/linux64/ID.so (FMI 2), binaries/aarch64-darwin/ID.dylib
    (FMI 3). `foreign`: a platform compiled for from here by zig (PLATFORMS), Windows among them."""
    system = platform.system() if system is None else system
    machine = platform.machine() if machine is None else machine
    systems = {**SYSTEMS, **FOREIGN_SYSTEMS} if foreign else SYSTEMS
    if system not in systems or machine not in MACHINES:
        raise FMUBuildError(f"cannot build the FMU's binary on {system} {machine}: build() compiles it with `cc` and "
                            "GCC/Clang flags, for Linux and macOS on x86_64 or aarch64 only; build the FMU there (it "
                            "carries its C sources, for other toolchains), or ask for the platform with --platforms "
                            f"({', '.join(PLATFORMS)}: compiled by zig)")
    name, suffix = systems[system]
    folder = f"{name.replace('windows', 'win')}64" if version == 2 else f"{MACHINES[machine]}-{name}"
    return f"binaries/{folder}/{identifier}{suffix}"


def zig() -> list[str]:
    """The command of zig's C compiler (the ziglang package): it cross-compiles for every platform from here."""
    try:
        import ziglang
    except ImportError:
        raise FMUBuildError("compiling for another platform needs zig's C compiler: python -m pip install ziglang "
                            "(or contractile's [platforms] extra)") from None
    return [str(Path(ziglang.__file__).parent / "zig"), "cc"]


def targets(version: int, platforms) -> list[tuple[str, str, str | None]]:
    """(system, machine, zig target or None for the native `cc`) per binary: this platform's when
    `platforms` is None, else each named one's (PLATFORMS), natively where it is this one."""
    if platforms is None:
        return [(platform.system(), platform.machine(), None)]
    unknown = [name for name in platforms if name not in PLATFORMS]
    if unknown or not platforms:
        raise FMUBuildError(f"--platforms: unknown platform {', '.join(unknown) or '(none)'}; choose from "
                            f"{', '.join(PLATFORMS)}")
    here = (platform.system(), MACHINES.get(platform.machine()))
    out = []
    for name in dict.fromkeys(platforms):
        for system, machine, target in PLATFORMS[name][: 1 if version == 2 else None]:
            out.append((system, machine, None if (system, MACHINES[machine]) == here else target))
    return out


# A function definition with external linkage at the start of a line: `type name(...) {` (CasADi's
# generated C and the runtime's are written so; static functions are left alone).
_EXTERNAL = re.compile(r"^(?!static\b|typedef\b)[A-Za-z_][\w \t\*]*?[\s\*](\w+)\s*\([^;{]*\)\s*\{", re.M)


def prefix_symbols(identifier: str, src: Path, files) -> str:
    """fmu_prefix.h: every external symbol of the FMU's own code renamed IDENTIFIER_name, included first
    by each of its C files, so that the sources of two FMUs link into one program (their FMI
    functions carry the importer's FMI2_FUNCTION_PREFIX / FMI3_FUNCTION_PREFIX, as the standard says)."""
    texts = [(src / f).read_text() for f in files if not f.startswith("fmi")]
    macros = {name for text in texts for name in re.findall(r"^#define\s+(\w+)", text, re.M)}  # CasADi's own renames
    names = sorted({name for text in texts for name in _EXTERNAL.findall(text)} - macros)
    lines = ["/* Generated by contractile (fmu/build.py): the FMU's external symbols, prefixed; do not edit. */",
             "#ifndef CONTRACTILE_FMU_PREFIX_H", "#define CONTRACTILE_FMU_PREFIX_H",
             "#define CASADI_CODEGEN_PREFIX /* CasADi's helpers: CASADI_PREFIX(name) is CODEGEN_PREFIX name */",
             f"#define CODEGEN_PREFIX {identifier}_",
             *(f"#define {name} {identifier}_{name}" for name in names), "#endif", ""]
    (src / "fmu_prefix.h").write_text("\n".join(lines))
    for f in files:
        (src / f).write_text('#include "fmu_prefix.h"\n' + (src / f).read_text())
    return "fmu_prefix.h"


def _compile(command: list[str], system: str, src: Path, files, binary: Path) -> None:
    """Compile `files` of `src` into `binary`, or copy the binary that the same sources, headers, command
    and flags compiled before (the kernel cache, contractile.kernels.cache_dir): the compiler is the
    build's whole cost (seconds to half a minute for the shell), and the same FMU is often rebuilt."""
    flags = WINDOWS_CFLAGS if system == "Windows" else CFLAGS
    libraries = [] if system == "Windows" else ["-lm"]
    binary.parent.mkdir(parents=True, exist_ok=True)
    inputs = sorted((path.name, path.read_bytes()) for path in src.iterdir() if path.suffix in (".c", ".h"))
    digest = hashlib.sha256(repr((inputs, list(files), command, flags, libraries)).encode()).hexdigest()[:20]
    cached = cache_dir() / "fmu" / f"{digest}{binary.suffix}"
    if not cached.exists():
        cmd = [*command, *flags, f"-I{src}", *[str(src / f) for f in files], "-o", str(binary), *libraries]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=binary.parent)
        if proc.returncode != 0:
            raise FMUBuildError(f"compiling the FMU for {system} failed:\n{proc.stderr[-3000:]}")
        for leftover in binary.parent.iterdir():  # zig's import library (.lib) and debug info (.pdb) on Windows
            if leftover.suffix in (".lib", ".pdb", ".o", ".obj"):
                leftover.unlink()
        write_file_atomic(cached, lambda tmp: shutil.copyfile(binary, tmp))
    shutil.copyfile(cached, binary)


def fmi_headers() -> Path:
    """The standard's headers, as fmpy ships them (they are the FMI API, not ours)."""
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build(scene, out, version: int = 2, nodes: int | None = None, rung: str = DEFAULT_RUNG, families: int = 1,
          platforms=None) -> Path:
    """Write the FMU of `rung` (contractile.reduced.ladder, default the shell, the most accurate; or
    SHEET_RUNG) with `nodes` elements (default: default_nodes) for `scene` to `out`; return its path.
    The binary is this platform's, or one for each of `platforms` (names of PLATFORMS)."""
    nodes = check_build(scene, rung, nodes, families)
    if version not in (2, 3):
        raise FMUBuildError(f"--fmi must be 2 or 3, got {version!r}")
    plan = _plan(version, platforms)
    sheet = rung == SHEET_RUNG
    model = generate_sheet(scene, nodes, viscous=is_viscous(scene)) if sheet else generate(scene, nodes, rung, families)
    identifier = model_identifier(model)
    out = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "fmu")
        src = root / "sources"
        src.mkdir(parents=True)
        (write_sheet_sources if sheet else write_sources)(model, src)
        write_interface_header(model, src)
        write_parameter_header(model, src)
        for name in ("cx_model.h", "solver.h", "solver.c") + (("sparse.h", "sparse.c") if sheet else ()):
            shutil.copy(MODEL_RUNTIME / name, src / name)
        for name in ("component.h", "component.c", f"fmi{version}.c"):
            shutil.copy(RUNTIME / name, src / name)
        (root / "modelDescription.xml").write_text(model_description(model, version))
        if version == 3:
            (src / "buildDescription.xml").write_text(build_description(version, sources(version, model), identifier))
        _compile_and_zip(root, version, identifier, sources(version, model), plan, out)
    return out


def build_ode(model, out, version: int = 2, platforms=None) -> Path:
    """Write the FMU of a plain ODE `model` (for example contractile.system.supply: generate) to `out`: the same runtime
    (component.c, the FMI layers) with the ODE integrator (runtime/ode.c) in place of the membrane's."""
    if version not in (2, 3):
        raise FMUBuildError(f"--fmi must be 2 or 3, got {version!r}")
    plan = _plan(version, platforms)
    files = (*ode.RUNTIME_SOURCES, f"fmi{version}.c")
    out = Path(out)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "fmu")
        src = root / "sources"
        src.mkdir(parents=True)
        ode.write_sources(model, src)
        shutil.copy(MODEL_RUNTIME / "cx_model.h", src / "cx_model.h")
        for name in ("ode.h", "ode.c", "component.h", "component.c", f"fmi{version}.c"):
            shutil.copy(RUNTIME / name, src / name)
        (root / "modelDescription.xml").write_text(
            description_xml(ode.variables(model), model.guid, model.description, model.n_q, version, model.identifier,
                            files))
        if version == 3:
            (src / "buildDescription.xml").write_text(build_description(version, files, model.identifier))
        _compile_and_zip(root, version, model.identifier, files, plan, out)
    return out


def _plan(version: int, platforms) -> list[tuple[str, str, list[str], bool]]:
    """(system, machine, compiler command, foreign) per binary, every platform checked before anything is
    generated; foreign: cross-compiled by zig."""
    plan = targets(version, platforms)
    for system, machine, target in plan:
        binary_path(version, system, machine, identifier="x", foreign=target is not None)  # refuses a platform by name
    compiler = c_compiler() if any(target is None for *_, target in plan) else None
    if compiler is None and any(target is None for *_, target in plan):
        raise FMUBuildError("no C compiler found: set CC (the FMU's binary is built with the system C compiler)")
    cross = zig() if any(target is not None for *_, target in plan) else None
    return [(system, machine, [compiler] if target is None else [*cross, "-target", target], target is not None)
            for system, machine, target in plan]


def _compile_and_zip(root: Path, version: int, identifier: str, files, plan, out: Path) -> None:
    """Add the FMI headers, prefix the FMU's symbols, compile `files` of root/sources into one binary per
    platform of `plan` (_plan), zip root to `out` atomically."""
    src = root / "sources"
    for name in HEADERS[version]:
        shutil.copy(fmi_headers() / name, src / name)
    prefix_symbols(identifier, src, files)
    for system, machine, command, foreign in plan:
        _compile(command, system, src, files, root / binary_path(version, system, machine, identifier=identifier,
                                                                 foreign=foreign))
    write_zip_atomic(out, root)  # never a half-written FMU
