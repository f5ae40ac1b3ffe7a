"""Model 6 on strides of the shared Schreiber & Moissenet (2019) cohort: each foot on its own plate.

Two strides of subject 2014004 through the cohort task runner (:func:`gaitladder.study.subject.run_stride_task`):
the comfortable walk's right stride (its other foot on plate 2 through the loading) and the fast walk's left stride,
whose other heel strike falls on the trial's 50 % row beyond the plates (that row empty; it was refused before).
Each converges and is a success (:func:`gaitladder.fitting.stride.stride_checks`), and its two stride findings
agree with its own plates'. The comfortable walk's left stride is refused in one line (its other foot is on no
plate over the loading). All 24 strides: ``benchmarks/stride_cohort.py`` (docs/cohorts.md). About 15 s.
Skipped when the cohort (``../shared/data/cohort_schreiber_moissenet_2019``, beside ``GAITLADDER_TRIALS``) is absent.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gaitladder.fitting.options import FitOptions
from gaitladder.fitting.stride import STRIDE_CHECK_BOUNDS, checked_stride
from gaitladder.study.subject import SubjectSpec, one_line_reason, run_stride_task
from tests.test_trial_helpers import TRIALS

COHORT = TRIALS.parent / "cohort_schreiber_moissenet_2019"
SUBJECT = (72.5, 1.77)
"""2014004's mass (kg) and height (m): its SUBJECT group, subjects.csv."""


def _spec(trial: str, side: str) -> SubjectSpec:
    path = COHORT / f"{trial}.c3d"
    if not path.is_file():
        pytest.skip(f"the shared cohort's {path.name} is not present in {COHORT}")
    pytest.importorskip("ezc3d")
    return SubjectSpec(subject_id=f"{trial}_{side}", trial=str(path), mass_kg=SUBJECT[0], height_m=SUBJECT[1],
                       options=FitOptions(), models=(6,), side=side, timing=None)


@pytest.fixture(scope="module", params=[("2014004_C4_02", "right"), ("2014004_C5_01", "left")],
                ids=["C4_right", "C5_left"])
def stride(request):
    return run_stride_task(_spec(*request.param))


def test_the_stride_converges_and_is_a_success(stride):
    fit, task = stride
    assert fit.converged and fit.status == "Solve_Succeeded", fit.message
    assert fit.success and not fit.failed_checks, fit.message
    assert [c.name for c in fit.checks] == ["converged", "unilateral_grf", "cop_in_foot", "tracking"]
    assert fit.iterations < 200
    # each foot's vertical GRF is unilateral at every point (a bound on its multipliers), both feet load in turn
    bw = fit.model.total_mass_kg * fit.model.gravity_mps2
    for f, grf in fit.foot_grf_n.items():
        assert grf[:, 1].min() / bw * 100.0 >= STRIDE_CHECK_BOUNDS["unilateral_grf"], f
        assert grf[:, 1].max() / bw * 100.0 > 50.0, f
    joints = task.tracking["joint_angle_rms_deg"]
    assert max(joints.values()) < 3.0, joints  # measured 1.62 (C4 right) and 2.48 deg (C5 left)
    feet = task.tracking["grf_y_rms_bw_pct"]
    assert feet["stance_foot"] < 7.0 and feet["swing_foot"] < 7.0, feet  # measured 2.3/3.9 and 5.8/5.9 % BW


def test_the_stride_findings_agree_with_the_strides_own_plates(stride):
    _, task = stride
    assert len(task.findings) == len(task.data_findings) == 2
    # Both hold on this subject's own plates, and on the fit: the weight transfer in double support (leading foot
    # up, trailing foot down, each by more than half the body weight) and the two humps of the vertical GRF.
    assert [f.reproduced for f in task.data_findings] == [True, True], [f.measured for f in task.data_findings]
    assert [f.reproduced for f in task.findings] == [True, True], [f.measured for f in task.findings]


def test_a_check_that_fails_makes_the_fit_no_success_and_names_itself(stride):
    fit, task = stride
    stance = fit.model.foot_contact.segment
    dipped = dict(fit.foot_grf_n)
    dipped[stance] = dipped[stance] - np.array([0.0, 0.02 * fit.model.total_mass_kg * fit.model.gravity_mps2 + 1e3])
    bad = checked_stride(replace(fit, foot_grf_n=type(fit.foot_grf_n)(dipped)), task.reference)
    assert not bad.success and bad.failed_checks == ("unilateral_grf",) and "unilateral_grf failed" in bad.message
    bad = checked_stride(replace(fit, foot_cop_x_m=type(fit.foot_cop_x_m)(
        {f: v + 0.3 for f, v in fit.foot_cop_x_m.items()})), task.reference)
    assert not bad.success and bad.failed_checks == ("cop_in_foot",) and "mm outside" in bad.message
    q = fit.q.copy()
    q[:, 2 + fit.model.segment_names.index("stance_thigh")] += np.radians(8.0)
    bad = checked_stride(replace(fit, q=q), task.reference)
    assert not bad.success and bad.failed_checks == ("tracking",) and "worst joint angle RMS" in bad.message
    bad = checked_stride(replace(fit, converged=False, status="Maximum_Iterations_Exceeded"), task.reference)
    assert not bad.success and bad.failed_checks == ("converged",)
    assert bad.message == "Maximum_Iterations_Exceeded"


def test_a_stride_whose_other_foot_is_on_no_plate_is_refused_in_one_line():
    with pytest.raises(Exception) as err:
        run_stride_task(_spec("2014004_C4_02", "left"))
    reason = one_line_reason(err.value)
    assert "no force plate" in reason and "\n" not in reason, reason
