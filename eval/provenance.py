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


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model name with its family and model numbers (``/proc/cpuinfo``: ``AMD EPYC, family 25 model
    1``), or the platform's processor string where there is none. Float kernels, and so trained weights, differ
    between CPU models, and cloud machines often report only a masked name ("AMD EPYC") for several of them."""
    try:
        fields: dict[str, str] = {}
        for line in cpuinfo.read_text().splitlines():
            if not line.strip():
                break  # the first processor's block is enough
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
        if "model name" in fields:
            numbers = (
                f", family {fields['cpu family']} model {fields['model']}"
                if "cpu family" in fields and "model" in fields
                else ""
            )
            return fields["model name"] + numbers
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def torch_cpu_capability() -> str | None:
    """The vector instruction set torch's CPU kernels dispatch to here ("AVX2", "AVX512", ...), None without
    torch: two machines with the same CPU name but another capability train other weights from one seed."""
    try:
        import torch
    except ImportError:
        return None
    return torch.backends.cpu.get_cpu_capability()


def machine() -> str:
    """This machine in words: ``x86_64, 2 cores (AMD EPYC, family 25 model 1; torch AVX2)``."""
    capability = torch_cpu_capability()
    kernels = f"; torch {capability}" if capability else ""
    return f"{platform.machine()}, {os.cpu_count()} cores ({cpu_model()}{kernels})"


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
