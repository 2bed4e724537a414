"""The FMU as an earlier commit builds it, for a benchmark's before and after in one run.

The commit's tree (`git archive`) is laid out as its pyproject.toml installs it (the folders
of [tool.setuptools.package-dir] under the import names they map to) in a folder of its own,
and its `contractile.fmu.build.build` runs in a Python started without site processing (`-S`),
so that this checkout's editable install, which a .pth file puts first, cannot shadow it; the
dependencies come from this environment's site-packages.
"""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BUILD = """
import sys
from pathlib import Path
from contractile.scene import load_scene
from contractile.fmu.build import build
scene, out, version, nodes, rung = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
build(load_scene(scene), Path(out), version, nodes, rung)
"""


def install(commit: str, folder) -> Path:
    """The package of `commit` laid out as installed in folder/site; returns that folder."""
    folder = Path(folder)
    tree = subprocess.run(["git", "-C", str(ROOT), "archive", commit], capture_output=True, check=True).stdout
    source = folder / "source"
    with tarfile.open(fileobj=io.BytesIO(tree)) as archive:
        archive.extractall(source, filter="data")
    site = folder / "site"
    shutil.copytree(source / "contractile", site / "contractile")
    mapping = tomllib.loads((source / "pyproject.toml").read_text())["tool"]["setuptools"].get("package-dir", {})
    for name, path in mapping.items():
        target = site.joinpath(*name.split("."))
        if target.exists():  # a folder that contractile/ already holds, moved by the mapping
            shutil.rmtree(target)
        shutil.copytree(source / path, target)
    return site


def build_before(site, scene: str, out, version: int, nodes: int, rung: str) -> Path:
    """The FMU that the package installed at `site` (install) builds, written to `out`."""
    paths = [str(site), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(dict.fromkeys(paths))}
    # started in `site`: a command's first path is its working folder, which must not be a checkout's root
    subprocess.run([sys.executable, "-S", "-c", BUILD, scene, str(Path(out).resolve()), str(version), str(nodes), rung],
                   check=True, env=env, cwd=site)
    return Path(out)
