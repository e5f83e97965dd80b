"""One motion model (:mod:`mcdwa.motion`): the simulator executes the rollouts' first
period bit for bit, on every backend, for both rollout models."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcdwa.dwa.window import control_sequence, rollout
from mcdwa.experiments.stepper import advance
from mcdwa.motion import UNICYCLE

NO_OBSTACLES, NO_RADII = np.zeros((0, 2)), np.zeros(0)


@settings(max_examples=40, deadline=None,  # the backend stays switched for every input
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**32 - 1), ramp=st.booleans())
def test_the_simulator_step_is_the_rollouts_point_one(each_backend, open_grid, seed, ramp):
    """Today's rollouts integrated the heading in float32 and the simulator in float64: the
    first period differed by ~1e-8 m, which SEGMENT_SLACK covered. Now both are one model."""
    rng = np.random.default_rng(seed)
    state = np.array([*rng.uniform(4.0, 6.0, 2), rng.uniform(-np.pi, np.pi),
                      rng.uniform(0.0, 1.0), rng.uniform(-1.0, 1.0)])
    controls = np.column_stack([rng.uniform(0.0, 1.0, 50), rng.uniform(-1.5, 1.5, 50)])
    limits = (0.4, 0.78) if ramp else None
    rollouts = rollout(state, controls, dt=0.1, steps=20, accel_limits=limits)
    for k in range(0, 50, 7):
        command = rollouts[k, 1, 3:5]
        new_state, collided, _ = advance(open_grid, state, command, 0.1, 0.1, NO_OBSTACLES,
                                         NO_OBSTACLES, NO_RADII)
        assert not collided
        assert np.array_equal(new_state, rollouts[k, 1])


def test_propagate_takes_a_sequence_per_candidate(each_backend):
    """A turn on the spot, then straight on: the heading of period i is the yaw after i-1."""
    controls = np.array([[[0.0, math.pi / 2 / 0.5], [1.0, 0.0], [1.0, 0.0]]])  # (1, 3, 2)
    out = UNICYCLE.propagate(np.zeros(5), controls, 0.5, 3)
    assert out.shape == (1, 4, 5)
    np.testing.assert_allclose(out[0, :, 2], [0.0, math.pi / 2, math.pi / 2, math.pi / 2])
    # float32 headings after the first period: cos(π/2) in float32 is ~-4e-8
    np.testing.assert_allclose(out[0, :, :2], [[0, 0], [0, 0], [0, 0.5], [0, 1.0]], atol=1e-7)
    np.testing.assert_array_equal(out[0, 1:, 3:5], controls[0])


def test_control_sequences_of_the_two_rollout_models():
    state = np.array([0.0, 0.0, 0.0, 0.2, 0.0])
    targets = np.array([[1.0, 1.0], [0.0, -0.1]])
    held = control_sequence(state, targets, dt=0.1, steps=3)
    assert held.shape == (2, 3, 2) and np.array_equal(held[:, 2], targets)
    ramped = control_sequence(state, targets, dt=0.1, steps=3, accel_limits=(0.5, 2.0))
    # v: 0.2 + 0.05 per period toward 1.0, and 0.2 - 0.05 toward 0; ω: ±0.2 per period, capped
    np.testing.assert_allclose(ramped[0, :, 0], [0.25, 0.3, 0.35])
    np.testing.assert_allclose(ramped[1, :, 0], [0.15, 0.1, 0.05])
    np.testing.assert_allclose(ramped[0, :, 1], [0.2, 0.4, 0.6])
    np.testing.assert_allclose(ramped[1, :, 1], [-0.1, -0.1, -0.1])


@pytest.mark.parametrize("shape,steps", [((4, 2), 3), ((4, 3, 3), 3), ((4, 2, 2), 3),
                                         ((4, 0, 2), 0)])
def test_propagate_refuses_controls_of_the_wrong_shape(shape, steps):
    with pytest.raises(ValueError, match=r"controls must have shape \(K, steps="):
        UNICYCLE.propagate(np.zeros(5), np.zeros(shape), 0.1, steps)
