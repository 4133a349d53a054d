"""Shared helpers for benchmarks: timing summaries and the machine description."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import time

import numpy as np


def summary(samples_s, unit: float = 1e6, name: str = "") -> dict:
    a = np.asarray(samples_s, dtype=float) * unit
    return {"name": name, "n": int(a.size), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "mean": float(a.mean()), "max": float(a.max())}


def calibration_samples(n: int) -> list[float]:
    """The calibration op, ``n`` times: one numpy add of 59 floats timed like the measured
    call (a perf_counter pair each), seconds."""
    a, b = np.zeros(59), np.ones(59)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        a + b
        ts.append(time.perf_counter() - t0)
    return ts


def calibration(n: int) -> dict:
    """The calibration op beside a timing (:func:`calibration_samples`); it says how fast
    this machine was in the same run (about 0.3-0.4 us on a typical idle desktop core)."""
    return summary(calibration_samples(n), name="  calibration: one numpy add of 59 floats")


def syscall_calibration(n: int) -> dict:
    """One system call (``os.getppid``), timed like the measured calls: what the kernel
    costs per call on this machine in the same run (sends are system calls)."""
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        os.getppid()
        ts.append(time.perf_counter() - t0)
    return summary(ts, name="  calibration: one system call (getppid)")


def fmt(s: dict, unit: str = "us") -> str:
    return f"{s['name']:<44s} median {s['median']:9.2f} {unit}  p99 {s['p99']:9.2f} {unit}  (n={s['n']})"


def header(command: str) -> None:
    """The lines every latency bench starts with: machine, command, and the pure-Python
    calibration op (its time says how fast the VM runs right now)."""
    print(f"machine: {machine()}")
    print("command: .venv/bin/python -m " + command)
    t = time.perf_counter()
    sum(range(100000))
    print(f"calibration op sum(range(100000)): {(time.perf_counter() - t) * 1e3:.2f} ms")


def machine() -> str:
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        cpu = platform.processor()
    up = subprocess.run(["uname", "-srm"], capture_output=True, text=True).stdout.strip()
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    return f"{up}, {os.cpu_count()} cores ({cpu}), Python {platform.python_version()}, {now}, load average {load}"


def proc_cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks


def proc_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")
