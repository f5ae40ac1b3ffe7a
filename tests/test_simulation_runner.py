"""The compiled CVODES runner is generic over subjects: a new mass and height reuse the structure's C library."""
from __future__ import annotations

import numpy as np
import pytest

from gaitladder.dynamics.lagrange import derive
from gaitladder.model import build_model
from gaitladder.reference.gait_table import PAPER_DURATION_S
from gaitladder.simulation import codegen, simulate
from gaitladder.simulation.integrators import cvodes


def test_new_subject_compiles_nothing_and_matches_solve_ivp(model_of, initial_of, winter_schedule, monkeypatch):
    paper = model_of(5)
    initial = initial_of(paper, "foot_flat")
    warm = simulate(paper, moments=winter_schedule(paper), initial=initial, duration_s=PAPER_DURATION_S)

    def no_compile(*args, **kwargs):
        raise AssertionError("a known structure was code-generated or compiled again")

    monkeypatch.setattr(cvodes, "native", no_compile)
    monkeypatch.setattr(codegen, "compile_library", no_compile)
    other = build_model(5, mass_kg=63.7, height_m=1.66)
    assert derive(other, "foot_flat").structure_key == derive(paper, "foot_flat").structure_key
    moments = winter_schedule(other)
    fast = simulate(other, moments=moments, initial=initial, duration_s=PAPER_DURATION_S)
    slow = simulate(other, moments=moments, initial=initial, duration_s=PAPER_DURATION_S, method="DOP853")
    assert fast.success and len(fast.events) == len(slow.events) == 1
    assert abs(fast.events[0].time_s - slow.events[0].time_s) < 1e-8
    np.testing.assert_allclose(fast.angles_rad, slow.angles_rad, rtol=0, atol=1e-7)
    np.testing.assert_allclose(fast.grf_n, slow.grf_n, rtol=0, atol=1e-4 * fast.body_weight_n)
    # The subject's numbers really enter: the lighter subject's GRF is not the paper subject's.
    assert np.max(np.abs(fast.grf_n[:50, 1] - warm.grf_n[:50, 1])) > 0.1 * fast.body_weight_n


def test_one_runner_per_structure(model_of):
    a = derive(model_of(4), "heel_rise")
    b = derive(build_model(4, mass_kg=91.0, height_m=1.93), "heel_rise")
    assert a is not b and not np.array_equal(a.params, b.params)
    assert cvodes._runner(a, 21, 1e-10, 1e-12) is cvodes._runner(b, 21, 1e-10, 1e-12)
    assert cvodes._runner(a, 21, 1e-10, 1e-12) is not cvodes._runner(derive(model_of(4), "foot_flat"), 21, 1e-10, 1e-12)


@pytest.mark.skipif(not codegen.compiler_available(), reason="no C compiler on PATH ($CC, default cc)")
def test_the_runner_is_compiled_c(model_of):
    runner = cvodes._runner(derive(model_of(5), "heel_rise"), 21, 1e-10, 1e-12)
    assert runner.dae.class_name() == "External" and runner.sample_fn.class_name() == "External"
