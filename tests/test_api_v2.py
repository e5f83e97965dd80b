"""REST service v2 (issue 12): planning time bound, /plan's polyline, sessions, the map store."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app, limits
from tests.test_path_smoothing import zigzag_maze


def maze_body(size: int) -> dict:
    far = (size - 2) * 0.05
    return {"map": {"occupancy": zigzag_maze(size).tolist(), "resolution": 0.05,
                    "start": [0.1, 0.1, 0.0], "goal": [far, far]},
            "robot_radius": 0.01, "safety_margin": 0.0, "path_clearance": 0.0}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as test_client:
        yield test_client


def test_plan_past_its_time_limit_is_a_503_naming_the_limit():
    with TestClient(create_app(plan_time_limit_s=0.01)) as slow:
        response = slow.post("/plan", json=maze_body(400))
    assert response.status_code == 503, response.text
    assert response.headers["retry-after"] == "5"
    assert "plan_time_limit_s" in response.json()["detail"][0]["msg"]


def test_plan_returns_a_polyline_that_step_accepts(client):
    # a 460 x 460 zig-zag maze: the raw cell path is longer than the path limit
    body = maze_body(460)
    raw = client.post("/plan", json={**body, "smooth": False})
    assert raw.status_code == 422, raw.text
    assert raw.json()["detail"][0]["loc"] == ["body", "smooth"]
    assert str(limits.MAX_PATH_POINTS) in raw.json()["detail"][0]["msg"]
    plan = client.post("/plan", json=body)
    assert plan.status_code == 200, plan.text
    got = plan.json()
    assert got["point_count"] == len(got["path"]) <= limits.MAX_PATH_POINTS
    assert got["followed_point_count"] > limits.MAX_PATH_POINTS  # the samples would not fit
    step = client.post("/step", json={"map_id": got["map_id"], "path": got["path"],
                                      "state": [0.1, 0.1, 0.0, 0.0, 0.0], "goal": got["goal"],
                                      "params": {"robot_radius": 0.01, "safety_margin": 0.0}})
    assert step.status_code == 200, step.text
    # the robot follows the resampled polyline: its local path starts at the start
    local = np.array(step.json()["local_path"])
    assert local[0].tolist() == [0.1, 0.1]
    assert np.allclose(np.hypot(*np.diff(local, axis=0).T), got["spacing"])
