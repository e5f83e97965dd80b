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


def test_a_ramp_written_in_place_gives_the_copied_rollouts(each_backend):
    """``rollout`` writes the ramp where the rollouts hold their velocities and propagates
    in place; the bytes equal those of a separate sequence propagated into a new array."""
    rng = np.random.default_rng(11)
    state = np.array([1.0, 2.0, 0.3, 0.4, -0.2])
    controls = np.column_stack([rng.uniform(0.0, 1.0, 60), rng.uniform(-1.5, 1.5, 60)])
    sequence = control_sequence(state, controls, dt=0.1, steps=7, accel_limits=(0.5, 2.0))
    copied = UNICYCLE.propagate(state, sequence, 0.1, 7)
    in_place = rollout(state, controls, dt=0.1, steps=7, accel_limits=(0.5, 2.0))
    assert in_place.tobytes() == copied.tobytes() and in_place.shape == (60, 8, 5)
    # controls that are not out's own columns are copied into it
    out = np.full((5, 8, 60), np.nan).transpose(2, 1, 0)
    assert UNICYCLE.propagate(state, sequence, 0.1, 7, out=out) is out
    assert out.tobytes() == copied.tobytes()
    # written in place by hand: v0 + clip(target - v0, ±a (i+1) dt) in period i
    own = np.empty((5, 8, 60)).transpose(2, 1, 0)
    control_sequence(state, controls, dt=0.1, steps=7, accel_limits=(0.5, 2.0),
                     out=own[:, 1:, 3:5])
    np.testing.assert_allclose(own[:, 1:, 3], 0.4 + np.clip(
        controls[:, :1] - 0.4, -0.05 * np.arange(1, 8), 0.05 * np.arange(1, 8)))
    assert UNICYCLE.propagate(state, own[:, 1:, 3:5], 0.1, 7, out=own).tobytes() == \
        copied.tobytes()


def test_an_out_of_the_wrong_shape_is_refused():
    state, controls = np.zeros(5), np.zeros((4, 2))
    with pytest.raises(ValueError, match=r"out must be a float array of shape \(4, 3, 2\)"):
        control_sequence(state, controls, dt=0.1, steps=3, accel_limits=(1.0, 1.0),
                         out=np.zeros((4, 2, 2)))
    with pytest.raises(ValueError, match=r"out must be a float array of shape \(4, 4, 5\)"):
        UNICYCLE.propagate(state, np.zeros((4, 3, 2)), 0.1, 3, out=np.zeros((4, 3, 5)))
