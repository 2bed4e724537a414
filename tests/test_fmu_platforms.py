"""The FMU on every platform: `--platforms linux64,win64,darwin64` cross-compiled by zig.

- the sources travel in every FMU, and fmpy's own build of them (build_platform_binary, CMake and
  the system compiler) gives the shipped binary's numbers;
- every foreign binary is of its platform's format and architecture and exports every function of
  the standard under its plain name (read with lief, a PE / Mach-O / ELF reader);
- the Windows binary runs here: benchmarks/fmu_driver.c, cross-compiled for Windows by the same
  zig, loads the win64 DLL under wine and runs the default experiment (inputs held at their start
  values) as the Linux driver runs it on the linux64 binary. (A sine input computed by each
  platform's own libm differs in the last bit, the error control then takes other sub-steps, and
  the runs agree to the tolerance only: the default experiment is the comparison of the binaries.)
macOS binaries cannot be run here: their format and exports are what is checked.
"""

from __future__ import annotations

import re
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from sources import load_script
from under_wine import run_under_wine, wine

from contractile.fmu.build import fmi_headers, zig
from contractile.scene import DEFAULT_SCENE, load_scene

PLATFORMS = ("linux64", "win64", "darwin64")
OUTPUTS = ["peak_deflection", "volume", "min_thickness_stretch", "min_principal_stress", "pullin_margin"]


def fmi_functions(version: int) -> set[str]:
    """Every function the standard's header declares for export (FMI2_Export / FMI3_Export)."""
    header = (fmi_headers() / f"fmi{version}Functions.h").read_text()
    return set(re.findall(rf"FMI{version}_Export\s+fmi{version}\w+TYPE\s+(fmi{version}\w+)\s*;", header))


@pytest.fixture(scope="module")
def everywhere(built_fmu):
    """The default scene's membrane FMU (quick to generate) with a binary for every platform, per FMI version."""
    return {v: built_fmu(DEFAULT_SCENE, v, platforms=PLATFORMS) for v in (2, 3)}


def test_fmi_functions_are_read_from_the_standards_headers():
    assert {"fmi2DoStep", "fmi2GetRealStatus", "fmi2Instantiate"} <= fmi_functions(2) and len(fmi_functions(2)) > 40
    assert {"fmi3DoStep", "fmi3InstantiateCoSimulation"} <= fmi_functions(3) and len(fmi_functions(3)) > 70


FORMATS = {".so": ("ELF", "x86_64"), ".dll": ("PE", "AMD64"), ".dylib": ("MachO", None)}


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_every_binary_is_of_its_platform_and_exports_every_fmi_function(everywhere, version, tmp_path):
    import lief

    archive = zipfile.ZipFile(everywhere[version])
    identifier = read_model_description(str(everywhere[version])).coSimulation.modelIdentifier
    binaries = sorted(n for n in archive.namelist() if n.startswith("binaries/"))
    folders = (["linux64", "win64", "darwin64"] if version == 2 else
               ["aarch64-darwin", "x86_64-darwin", "x86_64-linux", "x86_64-windows"])
    assert [n.split("/")[1] for n in binaries] == sorted(folders), binaries  # one binary each, nothing else
    assert all(Path(n).stem == identifier for n in binaries)
    for name in binaries:
        path = tmp_path / Path(name).name
        path.write_bytes(archive.read(name))
        binary = lief.parse(str(path))
        kind, machine = FORMATS[path.suffix]
        assert type(binary).__module__.split(".")[-1] == kind, (name, type(binary))
        if kind == "ELF":
            assert binary.header.machine_type == lief.ELF.ARCH.X86_64
        elif kind == "PE":
            assert binary.header.machine == lief.PE.Header.MACHINE_TYPES.AMD64
        else:
            expected = lief.MachO.Header.CPU_TYPE.ARM64 if name.split("/")[1].startswith("aarch64") else \
                lief.MachO.Header.CPU_TYPE.X86_64
            assert binary.header.cpu_type == expected, name
        exported = {f.name.lstrip("_") if kind == "MachO" else f.name for f in binary.exported_functions}
        missing = fmi_functions(version) - exported
        assert not missing, (name, sorted(missing))
    sources = {n for n in archive.namelist() if n.startswith("sources/")}
    listed = {f"sources/{f}" for f in ("model.c", "solver.c", "component.c", f"fmi{version}.c")}
    assert listed <= sources


@pytest.mark.slow
@pytest.mark.consistency
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_builds_the_sources_to_the_shipped_binarys_numbers(everywhere, version, tmp_path):
    """fmpy.build.build_platform_binary compiles the FMU's SourceFiles (FMI 2) / buildDescription.xml
    (FMI 3) with CMake and this machine's compiler, over the shipped binary; both run the default
    experiment through fmpy."""
    from fmpy.build import build_platform_binary

    shipped = fmpy.simulate_fmu(str(everywhere[version]), output=OUTPUTS, output_interval=0.01)
    unzipped = tmp_path / "fmu"
    zipfile.ZipFile(everywhere[version]).extractall(unzipped)
    binary = next(p for p in (unzipped / "binaries").rglob("*.so"))
    before = binary.read_bytes()
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, tmp_path / "build")
    assert binary.read_bytes() != before  # fmpy's build replaced it
    rebuilt = fmpy.simulate_fmu(str(unzipped), output=OUTPUTS, output_interval=0.01)
    for name in OUTPUTS:
        assert np.allclose(rebuilt[name], shipped[name], rtol=1e-12, atol=0), name


@pytest.mark.slow
@pytest.mark.skipif(wine() is None, reason="wine is not installed (.ci/run installs Debian's wine64 where apt-get "
                                            "can): the win64 binary cannot be run here")
def test_the_windows_binary_runs_under_wine_with_the_linux_binarys_numbers(everywhere, tmp_path):
    drivers = load_script("benchmarks/fmu_driver.py")
    path = everywhere[2]
    driver, linux_binary, guid = drivers.compile_driver(path, tmp_path / "linux")
    windows = tmp_path / "windows"
    windows.mkdir()
    identifier = read_model_description(str(path)).coSimulation.modelIdentifier
    dll = windows / f"{identifier}.dll"
    dll.write_bytes(zipfile.ZipFile(path).read(f"binaries/win64/{identifier}.dll"))
    exe = windows / "driver.exe"
    subprocess.run([*zig(), "-target", "x86_64-windows-gnu", "-O2", f"-I{tmp_path / 'linux' / 'fmu' / 'sources'}",
                    str(drivers.SOURCE), "-o", str(exe)], check=True, capture_output=True, cwd=windows)
    protocol = ["loop", "1e-3", "3.0", "1", "held", "2", "0", "0"]  # the default experiment at 1 ms, every output read
    ran = run_under_wine([str(exe), dll.name, guid, *protocol], tmp_path, windows, timeout=600)
    assert ran.returncode == 0, ran.stdout + ran.stderr[-3000:]
    here = subprocess.run([str(driver), str(linux_binary), guid, *protocol], capture_output=True, text=True, check=True)

    def numbers(out):
        values = dict(item.split("=") for item in out.split())
        return {k: float(values[k]) for k in ("peak_deflection_m", "volume_m3", "min_principal_stress_Pa",
                                               "pullin_margin")}

    windows_numbers, linux_numbers = numbers(ran.stdout), numbers(here.stdout)
    mu = load_scene(DEFAULT_SCENE).material.mu_Pa  # the smallest stress (36 Pa) is a small difference of large ones
    for key, value in linux_numbers.items():
        scale = max(abs(value), mu if key == "min_principal_stress_Pa" else 0.0)
        assert abs(windows_numbers[key] - value) <= 1e-12 * scale, (key, windows_numbers[key], value)


HOST_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "fmi2FunctionTypes.h"
/* one FMU's functions under its prefix P (its model identifier and an underscore) */
#define DECLARE(P)                                                                                            \
    extern fmi2InstantiateTYPE P##fmi2Instantiate;                                                            \
    extern fmi2SetupExperimentTYPE P##fmi2SetupExperiment;                                                    \
    extern fmi2EnterInitializationModeTYPE P##fmi2EnterInitializationMode;                                   \
    extern fmi2ExitInitializationModeTYPE P##fmi2ExitInitializationMode;                                     \
    extern fmi2DoStepTYPE P##fmi2DoStep;                                                                      \
    extern fmi2GetRealTYPE P##fmi2GetReal;                                                                    \
    extern fmi2TerminateTYPE P##fmi2Terminate;                                                                \
    extern fmi2FreeInstanceTYPE P##fmi2FreeInstance;
#define RUN(P, GUID)                                                                                          \
    do {                                                                                                      \
        fmi2CallbackFunctions callbacks = {NULL, calloc, free, NULL, NULL};                                   \
        fmi2Component c = P##fmi2Instantiate(#P, fmi2CoSimulation, GUID, "", &callbacks, fmi2False, fmi2False); \
        const fmi2ValueReference peak = 11;                                                                   \
        double y = 0.0;                                                                                       \
        int bad = c == NULL || P##fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) ||              \
                  P##fmi2EnterInitializationMode(c) || P##fmi2ExitInitializationMode(c);                     \
        for (int k = 0; k < 100 && !bad; ++k) bad = P##fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True);              \
        bad = bad || P##fmi2GetReal(c, &peak, 1, &y) || P##fmi2Terminate(c);                                 \
        P##fmi2FreeInstance(c);                                                                               \
        if (bad) return 1;                                                                                    \
        printf("%s=%.17g\n", #P, y);                                                                          \
    } while (0)
"""


@pytest.mark.slow
def test_the_sources_of_two_fmus_link_into_one_program(built_fmu, tmp_path):
    """Two FMUs of the project, their sources compiled with FMI2_FUNCTION_PREFIX set to their model
    identifiers (as a source-code importer does) and linked into one C program with no clash; each
    gives the numbers its own binary gives in fmpy."""
    from contractile.fmu.host import open_fmu
    from contractile.kernels import c_compiler

    paths = [built_fmu(DEFAULT_SCENE, 2), built_fmu(DEFAULT_SCENE, 2, rung="cap")]
    objects, declarations, runs, expected = [], [], [], {}
    for k, path in enumerate(paths):
        md = read_model_description(str(path))
        identifier = md.coSimulation.modelIdentifier
        src = tmp_path / f"fmu{k}"
        zipfile.ZipFile(path).extractall(src)
        for source in ("model.c", "solver.c", "component.c", "fmi2.c"):
            obj = tmp_path / f"{k}_{source}.o"
            subprocess.run([c_compiler(), "-O2", "-std=c99", "-c", f"-DFMI2_FUNCTION_PREFIX={identifier}_",
                            f"-I{src / 'sources'}", str(src / "sources" / source), "-o", str(obj)], check=True)
            objects.append(str(obj))
        declarations.append(f"DECLARE({identifier}_)")
        runs.append(f'RUN({identifier}_, "{md.guid}");')
        with open_fmu(path, instance="x") as opened:
            fmu = opened.slave
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            for step in range(100):
                fmu.doStep(step * 1e-3, 1e-3)
            expected[f"{identifier}_"] = fmu.getReal([11])[0]
            fmu.terminate()
    assert len(expected) == 2  # two identifiers
    main = tmp_path / "main.c"
    main.write_text(HOST_C + "\n".join(declarations) + "\nint main(void) {\n" + "\n".join(runs) + "\nreturn 0;\n}\n")
    program = tmp_path / "both"
    subprocess.run([c_compiler(), "-O2", "-std=c99", f"-I{tmp_path / 'fmu0' / 'sources'}", str(main), *objects, "-o",
                    str(program), "-lm"], check=True, capture_output=True)
    out = subprocess.run([str(program)], capture_output=True, text=True, check=True).stdout
    got = {key: float(value) for key, value in (line.split("=") for line in out.split())}
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=1e-12, abs=0), key
