"""The ``faced`` command runs numpy with one BLAS thread (faced/cli.py sets
OPENBLAS_NUM_THREADS before numpy loads): a product large enough for OpenBLAS to start its
worker threads starts none, so nothing spins beside the per-frame work.  The control run
without faced's entry point shows the same product does start them on this machine."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import os, sys
if sys.argv[1] == "faced":
    import faced.cli  # noqa: F401  (what the `faced` command imports first)
import numpy as np
a = np.ones((400, 400))
for _ in range(3):
    a @ a
print(len(os.listdir("/proc/self/task")), os.environ.get("OPENBLAS_NUM_THREADS"))
"""


def threads_after_a_product(mode: str, **env: str) -> tuple[int, str]:
    clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", PROBE, mode], env={**clean, **env}, capture_output=True,
                         text=True, timeout=60, check=True).stdout.split()
    return int(out[0]), out[1]


def test_the_faced_entry_point_runs_numpy_with_one_blas_thread():
    assert threads_after_a_product("faced") == (1, "1")


def test_a_users_own_setting_wins():
    assert threads_after_a_product("faced", OPENBLAS_NUM_THREADS="2")[1] == "2"


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="OpenBLAS starts no worker thread on one core")
def test_control_without_faced_the_product_starts_blas_threads():
    n, setting = threads_after_a_product("plain")
    assert setting == "None" and n > 1
