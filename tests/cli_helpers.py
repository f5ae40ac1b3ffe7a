"""Helpers shared by the command-line tests: run ``gaitladder`` in-process and check a one-line input error."""
from __future__ import annotations

from pathlib import Path

from gaitladder.cli.main import main

SRC = Path(__file__).resolve().parents[1] / "src"
WINTER_1991 = SRC / "gaitladder" / "data" / "winter1991_natural_cadence.csv"


def run(capsys, *argv):
    """Exit code, stdout and stderr of ``gaitladder ARGV`` run in this process."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line(code, out, err, *words):
    """Assert exit 2, nothing on stdout and one ``gaitladder: error: <problem>; <fix>`` line naming ``words``."""
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitladder: error: ") and "; " in lines[0], err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]
