"""Forked workers: a value or an exception comes back, a killed worker is gone, and ``reproduce`` with two processes writes exactly the bytes of a serial run."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path
import time

import numpy as np
import pytest

from gaitladder.fitting import transcription
from gaitladder.study import workers
from gaitladder.study.reproduce import _fit_group, reproduce

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="forked workers need os.fork")


def test_a_worker_returns_its_value_and_raises_its_exception():
    assert workers.Worker(lambda a, *, b: (a, b, os.getpid()), 2, b=3).result()[:2] == (2, 3)
    assert workers.Worker(os.getpid).result() != os.getpid()
    with pytest.raises(ValueError, match="bad subject"):
        workers.Worker(lambda: (_ for _ in ()).throw(ValueError("bad subject"))).result()
    assert workers._LIVE == {}


def test_killed_workers_are_gone_and_reaped():
    w = workers.Worker(time.sleep, 60)
    assert w.pid in workers._LIVE
    workers.kill_live_workers()
    assert workers._LIVE == {}
    with pytest.raises(ChildProcessError):
        os.waitpid(w.pid, os.WNOHANG)  # reaped: no zombie left either


def test_run_both_gives_the_same_pair_serial_and_parallel():
    both = [workers.run_both(lambda: "first", lambda: "second", parallel=p) for p in (False, True)]
    assert both[0] == both[1] == ("first", "second")


def test_serial_with_workers_env(monkeypatch):
    monkeypatch.setenv(workers.WORKERS_ENV, "1")
    assert not workers.parallel_available()


def _same_fit(a, b):
    assert (a.cost, a.iterations, a.switch_time_s, a.angle_rms_deg) == (b.cost, b.iterations, b.switch_time_s,
                                                                        b.angle_rms_deg)
    for name in ("t_s", "angles_rad", "moments_nm", "grf_n"):
        np.testing.assert_array_equal(getattr(a.simulation, name), getattr(b.simulation, name))
    np.testing.assert_array_equal(a.moments.nodes_nm, b.moments.nodes_nm)
    np.testing.assert_array_equal(a.optimiser_angles_rad, b.optimiser_angles_rad)


def test_a_fit_in_a_worker_is_bit_identical_to_one_here():
    kw = dict(mass_kg=71.0, height_m=1.74, table=None, timing="paper", method="collocation", seed=0, starts=2,
              max_iter=None, say=None)

    def fresh():  # each process builds its own NLPs, as reproduce's worker does
        transcription._CACHE.clear()
        return _fit_group((1, 3), **kw)
    there = workers.Worker(fresh).result()
    here = fresh()
    for n in (1, 3):
        _same_fit(here.fits[n], there.fits[n])
    _same_fit(here.m1_free, there.m1_free)
    assert here.m1_held is None and there.m1_held is None  # Winter's reference: no held fit
    assert _untimed(here.said) == _untimed(there.said)


def _untimed(lines):
    """Progress lines without their wall times (``..., 0.4 s``; ``done in 3.1 s: <dir>``)."""
    return [re.sub(r", [0-9.]+ s$", "", s) for s in lines if not s.startswith("done in")]


def _untimed_json(value):
    if isinstance(value, dict):
        return {k: _untimed_json(v) for k, v in value.items() if "wall_time" not in k and k != "gaitladder_commit"}
    return [_untimed_json(v) for v in value] if isinstance(value, list) else value


def _tree(d: Path) -> dict:
    """Every file's bytes; the JSON files' without their wall times (which differ run to run)."""
    out = {}
    for p in sorted(d.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(d))] = (_untimed_json(json.loads(p.read_text())) if p.suffix == ".json"
                                          else p.read_bytes())
    return out


def test_reproduce_with_two_processes_writes_the_serial_bytes(tmp_path):
    said = {1: [], 2: []}
    for w in (1, 2):
        reproduce(tmp_path / f"w{w}", models=(2, 3), starts=1, workers=w, progress=said[w].append)
    serial, parallel = _tree(tmp_path / "w1"), _tree(tmp_path / "w2")
    assert serial.keys() == parallel.keys() and "figure3_angles.png" in serial
    assert [k for k in serial if serial[k] != parallel[k]] == []
    assert _untimed(said[1]) == _untimed(said[2])  # the worker's progress lines are said in the serial order


def test_a_worker_forked_from_another_thread_returns_its_value():
    import threading
    got = []
    t = threading.Thread(target=lambda: got.append(workers.Worker(lambda: 7 * 6).result()))
    t.start()
    t.join(30)
    assert got == [42]
