"""Compatibility names: the storage API before it was split into atomic, formats and versions (import from those)."""
from __future__ import annotations

from gaitladder.storage.atomic import (atomic_path, atomic_write_bytes, atomic_write_dir, atomic_write_text,  # noqa: F401
                                       check_output_dir, check_output_file, usual_permissions)
from gaitladder.storage.formats import *  # noqa: F401,F403
from gaitladder.storage.formats import __all__ as _formats_all
from gaitladder.storage.formats import _csv_rows, _fmt, _jsonable, _read_text  # noqa: F401
from gaitladder.storage.versions import _source_commit, versions  # noqa: F401

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_dir", "atomic_write_text", "check_output_dir",
           "check_output_file", "usual_permissions", "versions", *_formats_all]
