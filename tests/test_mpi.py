"""MPI: the physics tests pass on two ranks, and a run gives the same numbers on one and two."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from test_cli import TINY

pytestmark = pytest.mark.serial_only
HERE = Path(__file__).parent
PHYSICS = ["test_frame.py", "test_particles.py"]


def mpirun(*args: str, n: int = 2, cwd: Path = HERE) -> subprocess.CompletedProcess:
    return subprocess.run(["mpirun", "-n", str(n), sys.executable, *args], capture_output=True,
                          text=True, cwd=cwd, env=os.environ.copy())


def test_physics_suite_on_two_ranks():
    existing = [t for t in PHYSICS if (HERE / t).exists()]
    r = mpirun("-m", "pytest", "-q", "-p", "no:cacheprovider", *existing)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]


def _series(path: Path) -> np.ndarray:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return np.array(rows[1:], dtype=float)


def test_cli_same_answers_on_one_and_two_ranks(tmp_path):
    case = tmp_path / "case.toml"
    case.write_text(TINY.replace("nx = 6", "nx = 9").replace("shear_rate = 2.0", "shear_rate = 1.3"))
    serial = subprocess.run([sys.executable, "-m", "bpf", "run", str(case), "--out", str(tmp_path / "s"), "--quiet"],
                            capture_output=True, text=True)
    assert serial.returncode == 0, serial.stderr
    parallel = mpirun("-m", "bpf", "run", str(case), "--out", str(tmp_path / "p"), "--quiet")
    assert parallel.returncode == 0, parallel.stderr
    a, b = _series(tmp_path / "s" / "bulk.csv"), _series(tmp_path / "p" / "bulk.csv")
    assert a.shape == b.shape
    assert np.allclose(a, b, rtol=1e-9, atol=1e-11)
