"""The trade's jobs each run in a fresh process (app/tradeoff/jobs.py: measure), and leave nothing
behind: no semaphore for the resource tracker to report as leaked at exit."""

from __future__ import annotations

import multiprocessing.synchronize
import os
import subprocess
import sys
from pathlib import Path

import pytest

from contractile.app.tradeoff import jobs


def _raises():
    raise ValueError("the job's own error")


def _dies():
    os._exit(3)


def test_a_job_runs_in_its_own_process_and_its_error_or_death_is_told(monkeypatch):
    made = []
    real = multiprocessing.synchronize.SemLock.__init__
    monkeypatch.setattr(multiprocessing.synchronize.SemLock, "__init__",
                        lambda self, *a, **k: (made.append(a), real(self, *a, **k))[1])
    out = jobs.measure(jobs.baseline)
    assert out["memory_MB"] > 0
    assert made == []  # no semaphore: none to leak (a ProcessPoolExecutor's queues make five)
    with pytest.raises(ValueError, match="the job's own error"):
        jobs.measure(_raises)
    with pytest.raises(RuntimeError, match="ended without an answer .exit code 3"):
        jobs.measure(_dies)


@pytest.mark.slow
def test_the_quick_trade_of_one_scene_ends_without_a_warning(tmp_path):
    """`contractile tradeoff --quick` on the smallest scene of the trade, as a user runs it: exit 0 and
    nothing on stderr but the scene's progress line (the issue saw the resource tracker's warning
    about leaked semaphores at the end)."""
    command = [str(Path(sys.executable).parent / "contractile"), "tradeoff", "--quick", "--scenes",
               "circle-isotropic-matrix10-voltage", "--out", "trade"]
    proc = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().splitlines() == ["circle-isotropic-matrix10-voltage ..."], proc.stderr
    assert (tmp_path / "trade" / "summary.json").is_file()
