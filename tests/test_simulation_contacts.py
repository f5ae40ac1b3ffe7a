"""Simulating a free-base description with a contact pin: the same motion and GRF as the pinned-root model."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitladder.model import Contact, Phase
from gaitladder.reference.gait_table import PAPER_DURATION_S
from gaitladder.simulation import InitialState, simulate


@pytest.mark.parametrize("method", ["cvodes", "DOP853"])
def test_free_base_pinned_by_a_contact_moves_as_the_pinned_root(method, model_of, initial_of, winter_schedule,
                                                                 paper_simulation):
    """Model 2 with its root freed (root_x, root_y coordinates) and its contact landmark pinned instead.

    The contact's multipliers replace the root pivot's reaction, so angles and GRF must agree with the
    pinned model to integration accuracy (an independent derivation path: constrained KKT accelerations).
    """
    pinned = model_of(2)
    free = dataclasses.replace(pinned, name="model2_free_base", root="free",
                               phases=(Phase("single_support", contacts=(Contact("stance_shank", "contact"),)),))
    ini = initial_of(pinned, "single_support")
    start = InitialState(angles_rad={"root_x": 0.0, "root_y": 0.0, **ini.angles_rad},
                         velocities_rps={"root_x": 0.0, "root_y": 0.0, **ini.velocities_rps})
    ref = paper_simulation(2, None, "winter")
    res = simulate(free, moments=winter_schedule(pinned), initial=start, duration_s=PAPER_DURATION_S, method=method)
    assert res.success
    np.testing.assert_allclose(res.angles_rad, ref.angles_rad, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.grf_n, ref.grf_n, rtol=0, atol=1e-5 * ref.body_weight_n)
    assert [w.code for w in res.warnings] == [w.code for w in ref.warnings]
