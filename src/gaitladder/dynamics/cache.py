"""The on-disk cache of derived equations: one JSON file of serialised CasADi functions per structure key."""
from __future__ import annotations

import json
import os
from pathlib import Path
import tempfile

CACHE_ENV = "GAITLADDER_CACHE_DIR"
"""Directory of cached derivations and compiled code (default ``$XDG_CACHE_HOME/gaitladder``); ``off`` disables."""


def cache_dir():
    """The cache directory (``GAITLADDER_CACHE_DIR``, else ``$XDG_CACHE_HOME/gaitladder``); None when set to ``off``."""
    base = os.environ.get(CACHE_ENV)
    if base == "off":
        return None
    return Path(base) if base else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gaitladder"


def entry_path(digest: str):
    """The cache file of a hex ``digest`` (a structure key), or None when caching is off."""
    root = cache_dir()
    return None if root is None else root / f"derive-{digest[:32]}.json"


def write_entry(path, data: dict) -> None:
    """Write ``data`` as JSON atomically (best effort: an unwritable cache only costs the next derivation)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh)
        os.replace(tmp, path)
    except OSError:
        pass


def read_entry(path) -> dict:
    return json.loads(Path(path).read_text())


__all__ = ["CACHE_ENV", "cache_dir", "entry_path", "write_entry", "read_entry"]
