"""The machine a benchmark ran on, printed with every figure."""

from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    """CPU model name (from /proc/cpuinfo on Linux)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe(*versions: str) -> str:
    """One line: CPU, usable cores, OS, Python, load average and the given versions."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    parts = [
        cpu_model(),
        f"{cores} cores available ({os.cpu_count()} logical)",
        f"{platform.system()} {platform.release()}",
        f"Python {platform.python_version()}",
    ]
    if hasattr(os, "getloadavg"):
        parts.append("load avg " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    return ", ".join(parts + list(versions))
