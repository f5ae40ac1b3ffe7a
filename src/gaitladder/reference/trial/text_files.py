"""The text inputs of a trial (TRC, OpenSim .mot/.sto, the marker map) read as lines, with one clear error for a binary file or a C3D under the wrong name."""
from __future__ import annotations

import os

from gaitladder.errors import InputError

C3D_MAGIC_BYTE = 0x50
"""Byte 2 of every C3D file (its header's key, 80): how a C3D given where text is expected is recognised."""


def looks_like_c3d(path) -> bool:
    """Whether ``path`` starts as a C3D file does (its second byte is 0x50 and it is not text)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
    except OSError:
        return False
    return len(head) >= 2 and head[1] == C3D_MAGIC_BYTE and b"\0" in head


def read_text(path, *, what: str, fix: str) -> str:
    """The text of ``path`` (UTF-8, a BOM dropped); InputError naming ``what`` it should be for a binary file.

    Parameters
    ----------
    path : str or path-like
    what : str
        What the file should be, e.g. ``"an OpenSim .mot or .sto file"``.
    fix : str
        The fix offered after "; " when it is not text, e.g. ``"give the IK output"``.
    """
    if not os.path.isfile(path):
        raise InputError(f"cannot read {path}: no such file; check the path")
    try:
        with open(path, encoding="utf-8-sig") as fh:
            text = fh.read()
    except UnicodeDecodeError:
        text = None
    if text is not None and "\0" not in text:
        return text
    if looks_like_c3d(path):
        raise InputError(f"{path} is a C3D file, not {what}; give it as the trial FILE with a .c3d name "
                         "(gaitladder trial FILE.c3d)")
    raise InputError(f"{path} is not a text file (binary or not UTF-8), so not {what}; {fix}")
