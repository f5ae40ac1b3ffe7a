"""Shared access to the two real trials in ../shared/data/trials/ (no tests here; the trial tests import it and skip cleanly when the data are absent)."""
from __future__ import annotations

import functools
import os
from pathlib import Path

import pytest

#: ../shared/data/trials/ relative to the repo root; GAITLADDER_TRIALS overrides it (e.g. from a git worktree).
TRIALS = Path(os.environ.get("GAITLADDER_TRIALS") or Path(__file__).resolve().parents[2] / "shared" / "data" / "trials")
SCHREIBER = TRIALS / "schreiber_moissenet_2014001_C1_01.c3d"
S2MLAB = TRIALS / "s2mlab_normal01_out.c3d"
#: s2mLab's file states no height; the tests give one (it only scales nothing here but is required).
S2MLAB_HEIGHT_M = 1.75


def need(path: Path) -> Path:
    if not path.is_file():
        pytest.skip(f"trial {path.name} not present in {TRIALS}")
    pytest.importorskip("ezc3d")
    return path


@functools.lru_cache(maxsize=None)
def recording(name: str):
    from gaitladder.reference.trial.c3d import read_c3d_recording
    return read_c3d_recording(str(need(TRIALS / name)))


@functools.lru_cache(maxsize=None)
def built(name: str, ignore_events: bool = False):
    from gaitladder.reference.trial.build import build_trial
    height = S2MLAB_HEIGHT_M if name == S2MLAB.name else None
    return build_trial(recording(name), ignore_events=ignore_events, height_m=height)
