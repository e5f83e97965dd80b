"""Moving obstacles: ping-pong positions and velocities in closed form, validation."""

import numpy as np
import pytest

from mcdwa.maps.obstacles import MovingObstacle, obstacle_states

# patrol (0, 0) <-> (2, 0) at 0.5 m/s: L = 2 m, a round trip of 4 m takes 8 s
PATROL = MovingObstacle(start=(0.0, 0.0), end=(2.0, 0.0), speed=0.5, radius=0.3)


@pytest.mark.parametrize("t, position, velocity", [
    (0.0, (0.0, 0.0), (0.5, 0.0)),
    (1.0, (0.5, 0.0), (0.5, 0.0)),    # 0.5 m out
    (3.0, (1.5, 0.0), (0.5, 0.0)),
    (5.0, (1.5, 0.0), (-0.5, 0.0)),   # 2.5 m travelled: 0.5 m back from the end
    (7.0, (0.5, 0.0), (-0.5, 0.0)),
    (8.0, (0.0, 0.0), (0.5, 0.0)),    # a full round trip
    (9.0, (0.5, 0.0), (0.5, 0.0)),
])
def test_ping_pong_at_hand_times(t, position, velocity):
    pos, vel, radii = obstacle_states([PATROL], t)
    assert pos.shape == vel.shape == (1, 2)
    assert pos[0] == pytest.approx(position)
    assert vel[0] == pytest.approx(velocity)
    assert radii.tolist() == [0.3]


def test_diagonal_patrol_and_time_array():
    # (1, 1) -> (4, 5): L = 5, direction (0.6, 0.8), speed 1 -> velocity (0.6, 0.8)
    ob = MovingObstacle(start=(1, 1), end=(4, 5), speed=1.0, radius=0.5)
    pos, vel, _ = obstacle_states([ob, PATROL], np.array([2.5, 7.0]))
    assert pos.shape == vel.shape == (2, 2, 2)  # (J, T, 2)
    # t = 2.5: 2.5 m out -> (1 + 1.5, 1 + 2); t = 7: 7 m = 5 out + 2 back -> 3 m from start
    assert pos[0] == pytest.approx(np.array([[2.5, 3.0], [2.8, 3.4]]))
    assert vel[0] == pytest.approx(np.array([[0.6, 0.8], [-0.6, -0.8]]))
    assert pos[1, 1] == pytest.approx([0.5, 0.0])  # PATROL at t = 7


def test_phase_offsets_the_round_trip():
    # phase 0.25 of a 4 m round trip = 1 m travelled at t = 0
    quarter = MovingObstacle(start=(0, 0), end=(2, 0), speed=0.5, phase=0.25)
    pos, vel, _ = obstacle_states([quarter], 0.0)
    assert pos[0] == pytest.approx([1.0, 0.0]) and vel[0] == pytest.approx([0.5, 0.0])
    # phase 0.5: at the far end, turning back
    half = MovingObstacle(start=(0, 0), end=(2, 0), speed=0.5, phase=0.5)
    pos, vel, _ = obstacle_states([half], 0.0)
    assert pos[0] == pytest.approx([2.0, 0.0]) and vel[0] == pytest.approx([-0.5, 0.0])
    # phase 0.75 and t = 1: 3 m + 0.5 m = 3.5 m -> 0.5 m from the start, inbound
    pos, vel, _ = obstacle_states([MovingObstacle((0, 0), (2, 0), 0.5, phase=0.75)], 1.0)
    assert pos[0] == pytest.approx([0.5, 0.0]) and vel[0] == pytest.approx([-0.5, 0.0])


def test_zero_speed_and_zero_length_stand_still():
    still = MovingObstacle(start=(3, 4), end=(6, 8), speed=0.0)
    point = MovingObstacle(start=(1, 1), end=(1, 1), speed=2.0, phase=0.3)
    pos, vel, _ = obstacle_states([still, point], 12.3)
    assert pos == pytest.approx(np.array([[3.0, 4.0], [1.0, 1.0]]))
    assert vel == pytest.approx(np.zeros((2, 2)))


def test_no_obstacles():
    pos, vel, radii = obstacle_states([], 1.0)
    assert pos.shape == vel.shape == (0, 2) and radii.shape == (0,)
    pos, _, _ = obstacle_states((), np.array([0.0, 1.0, 2.0]))
    assert pos.shape == (0, 3, 2)


def test_fields_are_normalised_to_float_tuples():
    ob = MovingObstacle(start=[1, 2], end=np.array([3, 4]))
    assert ob.start == (1.0, 2.0) and ob.end == (3.0, 4.0)
    assert ob.to_dict() == {"start": [1.0, 2.0], "end": [3.0, 4.0], "speed": 0.5,
                            "radius": 0.3, "phase": 0.0}


@pytest.mark.parametrize("kwargs, field", [
    (dict(start=(0, 0, 0)), "start"),
    (dict(end=(np.nan, 0)), "end"),
    (dict(speed=-0.1), "speed"),
    (dict(speed=10.5), "speed"),
    (dict(speed=np.inf), "speed"),
    (dict(radius=0.0), "radius"),
    (dict(radius=11.0), "radius"),
    (dict(phase=1.0), "phase"),
    (dict(phase=-0.1), "phase"),
])
def test_bad_values_raise(kwargs, field):
    base = dict(start=(0, 0), end=(1, 0))
    with pytest.raises(ValueError, match=field):
        MovingObstacle(**{**base, **kwargs})
