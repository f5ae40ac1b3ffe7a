"""Package versions and the source commit recorded in every summary (summary.json, fit.json, reproduce.json)."""
from __future__ import annotations

import functools
import importlib
import importlib.metadata
from pathlib import Path
import platform

_VERSIONED = ("numpy", "scipy", "sympy", "casadi", "matplotlib")


def versions() -> dict:
    """Versions of gaitladder, numpy, scipy, sympy, casadi and python (str each); a fresh copy per call."""
    return dict(_versions())


@functools.lru_cache(maxsize=1)
def _versions() -> dict:
    """Looked up once per process: package metadata does not change while it runs."""
    from gaitladder import __version__

    out = {"gaitladder": __version__}
    for pkg in _VERSIONED:
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            out[pkg] = str(getattr(importlib.import_module(pkg), "__version__", "unknown"))
    out["python"] = platform.python_version()
    commit = _source_commit()
    if commit:
        out["gaitladder_commit"] = commit
    return out


@functools.lru_cache(maxsize=1)
def _source_commit() -> str | None:
    """The git commit of the gaitladder source when it runs from a checkout (``-dirty`` if modified), else None."""
    import subprocess
    here = Path(__file__).resolve().parent
    try:
        run = subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=12"],
                             capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return run.stdout.strip() or None if run.returncode == 0 else None


