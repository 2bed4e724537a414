"""A Windows program run under wine inside a test's folder: the prefix, and the wine-XXXXXX folder that
wine's server makes in TMPDIR and leaves there, go in the test's tmp_path, and the server is waited for."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path


def wine() -> str | None:
    return shutil.which("wine64") or shutil.which("wine")


def run_under_wine(args: list[str], tmp_path: Path, cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    """`wine ARGS` in `cwd` with its prefix and TMPDIR in tmp_path; its output captured as text."""
    temp = tmp_path / "wine-tmp"
    temp.mkdir(exist_ok=True)
    env = {**os.environ, "WINEPREFIX": str(tmp_path / "prefix"), "TMPDIR": str(temp), "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml="}
    ran = subprocess.run([wine(), *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)
    if shutil.which("wineserver"):
        subprocess.run(["wineserver", "-w"], env=env, timeout=60)  # the prefix's server ended
    return ran
