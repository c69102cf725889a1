"""What every result JSON carries: the command that made it, the package versions and the machine."""

from __future__ import annotations

import json
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("torch", "lerobot", "mujoco", "numpy")


def package_versions() -> dict[str, str]:
    """Python and the installed versions of ``PACKAGES`` (those not installed are left out)."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return versions


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's processor string where there is none: float
    kernels, and so trained weights, may differ between CPU models."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    """This machine in words: ``x86_64, 2 cores (AMD EPYC)``."""
    return f"{platform.machine()}, {os.cpu_count()} cores ({cpu_model()})"


def provenance(module: str, argv: list[str] | None = None) -> dict:
    """{"command", "versions", "machine"} for a result made by ``python -m module`` with ``argv``
    (None: this process's own arguments)."""
    args = sys.argv[1:] if argv is None else argv
    return {
        "command": f"python -m {module} " + " ".join(args),
        "versions": package_versions(),
        "machine": machine(),
    }


def write_result(path: Path, payload: dict) -> None:
    """Write a result JSON (its folder made if needed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1))
