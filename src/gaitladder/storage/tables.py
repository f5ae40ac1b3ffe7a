"""Validating CSV tables of numbers: their rows, header, values (in range) and increasing time column, for every reader.

The gait table (:mod:`gaitladder.reference.gait_table`), moments.csv and
trajectory.csv (:mod:`gaitladder.storage.formats`) are read through these
checks. Each reader passes ``name``, the words that start its messages (e.g.
``reference winter1991`` or ``moments file m.csv``), and ``error``, the
:class:`gaitladder.errors.InputError` subclass it raises; every message is one
line naming the problem and the fix.
"""
from __future__ import annotations

import csv
import math
from typing import Callable, Iterable

import numpy as np


def csv_rows(lines: Iterable[str]) -> list[tuple[int, list[str]]]:
    """(line number from 1, stripped fields) of the lines that are neither blank nor ``#`` comments."""
    out = []
    for lineno, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        out.append((lineno, [f.strip() for f in next(csv.reader([line]))]))
    return out


def check_unique_columns(header, *, name: str, error: type) -> None:
    """Raise ``error`` when a column name stands twice in ``header``."""
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise error(f"{name} has duplicate column(s) {', '.join(dupes)}; give each column once")


def check_field_count(lineno: int, fields, header, *, name: str, error: type) -> None:
    """Raise ``error`` when the row at line ``lineno`` has not one field per column of ``header``."""
    if len(fields) != len(header):
        raise error(f"{name} line {lineno} has {len(fields)} fields but the header has {len(header)}; "
                    "give one value per column")


def number_columns(rows, header, *, name: str, error: type, skip=(),
                   range_of: Callable[[str], object] = lambda column: None) -> dict[str, np.ndarray]:
    """The columns of ``header`` but ``skip`` as floats, shape (N,) each, from the data ``rows`` of :func:`csv_rows`.

    An empty field is NaN (not known). A value that is no number raises ``error``; a finite value outside
    ``range_of(column)`` (a :class:`gaitladder.storage.limits.Range`, None: unchecked) is refused by that
    range's ``check``, naming the line and column.
    """
    data = {c: [] for c in header if c not in skip}
    for lineno, fields in rows:
        check_field_count(lineno, fields, header, name=name, error=error)
        for c, text in zip(header, fields):
            if c in skip:
                continue
            try:
                v = float(text) if text else math.nan
            except ValueError:
                raise error(f"{name} line {lineno}: {c} = {text!r} is not a number; "
                            "give numbers (empty for unknown)") from None
            bound = range_of(c)
            if bound is not None and math.isfinite(v):  # NaN (unknown) is for the reader to judge
                bound.check(v, where=f"{name} line {lineno}: {c}: ")
            data[c].append(v)
    return {c: np.asarray(v, dtype=float) for c, v in data.items()}


def strictly_increasing(values: np.ndarray) -> bool:
    """Whether ``values`` (N,) are all finite and each larger than the one before (a time or percent column)."""
    return bool(np.all(np.isfinite(values)) and not np.any(np.diff(values) <= 0))
