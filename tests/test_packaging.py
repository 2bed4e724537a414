"""The installed distribution: one import name, `contractile`, and nothing outside it.

The wheel is built from a copy of the sources (the build writes into its
source tree) by pip, as the README's install command builds it. The
side-by-side test installs it with fmu-config, one of the packages that
install a top-level `fmu/__init__.py`, into one fresh virtual environment.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


def sources() -> list[str]:
    """What the build reads: pyproject.toml, the README, and every folder a package is installed from."""
    with open(ROOT / "pyproject.toml", "rb") as f:
        folders = tomllib.load(f)["tool"]["setuptools"]["package-dir"].values()
    return ["pyproject.toml", "README.md", "contractile", *sorted(set(folders))]


def _pip(python: str | Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(python), "-m", "pip", "--disable-pip-version-check", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("wheel")
    (work / "src").mkdir()
    for name in sources():
        source = ROOT / name
        copy = shutil.copytree if source.is_dir() else shutil.copy2
        copy(source, work / "src" / name, **({"ignore": shutil.ignore_patterns("__pycache__")} if source.is_dir() else {}))
    proc = _pip(sys.executable, "wheel", "--no-deps", "-w", str(work / "dist"), str(work / "src"), cwd=work)
    if proc.returncode != 0 and "No matching distribution found for setuptools" in proc.stdout + proc.stderr:
        pytest.skip("the package registry is not reachable: the wheel's build back-end cannot be installed")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (built,) = (work / "dist").glob("contractile-*.whl")
    return built


@pytest.mark.slow
def test_the_wheel_installs_everything_under_contractile_and_nothing_else(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/")[0] for name in names}
    assert tops == {"contractile", next(t for t in tops if t.endswith(".dist-info"))}, sorted(tops)
    for needed in ("contractile/fullfield/run.py", "contractile/fullfield/native/element_stiffness.c",
                   "contractile/reduced/runtime/solver.c", "contractile/reduced/runtime/solver.h",
                   "contractile/control/nmpc.py", "contractile/app/cli.py",
                   "contractile/reference_data/fullfield/manifest.json",
                   "contractile/reference_data/fullfield-3d/circle-isotropic-passive-paper.json",
                   "contractile/fmu/runtime/fmi2.c", "contractile/fmu/runtime/component.h",
                   "contractile/fmu/runtime/ode.c", "contractile/fmu/runtime/ode.h", "contractile/system/supply.py",
                   "contractile/system/ssp.py",
                   "contractile/catalog/circle-fiber12.toml"):
        assert needed in names, f"{needed} is missing from the wheel"
    assert not any("benchmarks" in name or name.startswith("tests/") for name in names)


@pytest.mark.slow
def test_contractile_and_fmu_config_import_side_by_side(wheel, tmp_path):
    """fmu-config owns the top-level `fmu` package; ours is contractile.fmu. The venv sees
    the packages of the interpreter running the tests (numpy, casadi, ...) through a .pth
    file, after its own, so pip fetches only what is missing. (system_site_packages would
    give it the *base* interpreter's, which lacks them when the tests run in a venv.)"""
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    ours = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(own, "tests-interpreter.pth").write_text("\n".join(sorted(ours)) + "\n")
    # --ignore-installed: where this interpreter already holds contractile (CI installs it
    # outside any venv), the venv would otherwise take that copy as "already satisfied".
    proc = _pip(python, "install", "--no-deps", "--ignore-installed", str(wheel), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    proc = _pip(python, "install", "fmu-config", cwd=tmp_path)
    if proc.returncode != 0 and "No matching distribution found for fmu-config" in proc.stdout + proc.stderr:
        pytest.skip("the package registry is not reachable: fmu-config cannot be installed")
    assert proc.returncode == 0, proc.stderr[-2000:]
    probe = ("import contractile, contractile.fmu.build, contractile.reduced.run, contractile.fullfield.run\n"
             "import fmu, fmu.config\n"
             "from importlib.metadata import distribution\n"
             "print(contractile.__file__); print(contractile.fmu.build.__file__); print(fmu.config.__file__)\n"
             "print(distribution('contractile').read_text('top_level.txt').split())\n")
    proc = subprocess.run([str(python), "-c", probe], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    ours, our_fmu, theirs, tops = proc.stdout.splitlines()
    assert Path(ours).is_relative_to(env) and Path(our_fmu).is_relative_to(env / "lib")
    assert Path(our_fmu).parent.name == "fmu" and Path(our_fmu).parents[1].name == "contractile"
    assert Path(theirs).parents[1].name == "fmu" and Path(theirs).parents[2].name == "site-packages"
    assert tops == "['contractile']"


def test_the_tests_import_no_source_folder_as_a_top_level_package():
    """tests/conftest.py keeps the repository's root off sys.path: `reduced`, `fmu` ... of
    the source tree are not importable as top-level packages."""
    import importlib.util

    for name in ("fullfield", "reduced", "fmu", "benchmarks", "examples"):
        spec = importlib.util.find_spec(name)
        assert spec is None or not Path(spec.origin or "").resolve().is_relative_to(ROOT), name
    assert importlib.util.find_spec("contractile.fullfield.run") is not None

