"""The software a run ran on: Python, the platform and the versions of the packages whose numbers
shape its results, recorded next to them (``versions.json`` of a training run, ``versions`` in
``demo-config.json``). The same seed and config give the same figures only under the same versions:
a different numpy, torch or SUMO may change the last digits of a sampled rollout, and from there a
whole training run."""

from __future__ import annotations

import platform
import sys
from importlib import metadata

PACKAGES = ("ngsim-gail", "numpy", "pandas", "scipy", "torch", "gymnasium", "mujoco", "eclipse-sumo", "libsumo",
            "pettingzoo", "stable-baselines3", "ray", "pyarrow")
"""The distributions whose versions are recorded (None for one that is not installed)."""


def software_versions() -> dict:
    """``{"python": ..., "platform": ..., "packages": {name: version or None}}``."""
    packages = {}
    for name in PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {"python": sys.version.split()[0], "platform": platform.platform(), "packages": packages}


def version_changes(before: dict, now: dict) -> list[str]:
    """Human-readable differences of two :func:`software_versions` records (``numpy 2.4.5 -> 2.4.6``)."""
    changes = [f"python {before.get('python')} -> {now['python']}"] if before.get("python") != now["python"] else []
    old = before.get("packages", {})
    changes += [f"{name} {old.get(name)} -> {version}" for name, version in now["packages"].items()
                if old.get(name) != version]
    return changes
