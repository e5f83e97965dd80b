"""The API on a real uvicorn server (free loopback port, in a thread), via app.client.Client."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import uvicorn

import mcdwa
from app.api import create_app
from app.client import ApiError, Client
from mcdwa.geometry import path_length
from mcdwa.maps.bundled import bundled_maps
from tests.conftest import TEST_TIME_LIMITS, free_port


@pytest.fixture(scope="module")
def server_url():
    port = free_port()
    config = uvicorn.Config(create_app(**TEST_TIME_LIMITS), host="127.0.0.1", port=port,
                            log_level="warning", lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    began = time.perf_counter()
    thread.start()
    while not server.started:
        assert thread.is_alive(), "uvicorn exited during startup"
        assert time.perf_counter() - began < 10.0, "uvicorn did not start within 10 s"
        time.sleep(0.01)
    yield f"http://127.0.0.1:{port}", time.perf_counter() - began
    server.should_exit = True
    thread.join(timeout=10)
    assert not thread.is_alive()


def test_uvicorn_starts_fast_and_answers_health(server_url):
    url, startup_s = server_url
    assert startup_s < 2.0
    with Client(url) as api:
        health = api.health()
    assert health["status"] == "ok" and health["maps"] == len(bundled_maps())


def test_client_covers_every_endpoint(server_url):
    url, _ = server_url
    grid = mcdwa.load_map(bundled_maps()["moving_00"])
    with Client(url) as api:
        # every registered preset: the shipped ones, then the BARN anchor (move-base-dwa)
        assert [p["name"] for p in api.planners()["planners"]] == list(mcdwa.planner_names())
        assert list(mcdwa.PLANNER_NAMES) == list(mcdwa.planner_names())[:len(
            mcdwa.PLANNER_NAMES)]
        assert api.limits()["max_candidates"] > 0
        assert "moving_00" in [m["id"] for m in api.maps()]
        assert api.map("moving_00")["shape"] == [400, 400]
        occupancy = np.zeros((10, 30), dtype=int)
        map_id = api.register_map(occupancy=occupancy.tolist(), resolution=0.1,
                                  start=(0.5, 0.5, 0.0), goal=(2.5, 0.5))
        assert api.map(map_id, include_grid=True)["occupancy"] == occupancy.tolist()
        plan = api.plan(map_id=map_id, robot_radius=0.1, safety_margin=0.0)
        assert plan["length"] == pytest.approx(2.0, abs=1e-9)
        assert plan["length"] == pytest.approx(path_length(np.array(plan["path"])), abs=1e-12)
        decision = api.step(map_id="moving_00", state=[*grid.start, 0.0, 0.0],
                            planner="dwa", params={"v_max": 1.0})
        path = np.array(decision["planned_path"])
        expected = mcdwa.make_planner("dwa", v_max=1.0).step(
            [*grid.start, 0.0, 0.0], grid, path, grid.goal)
        assert decision["command"] == {"v": float(expected.command[0]),
                                       "yaw_rate": float(expected.command[1])}
        episode = api.simulate(map_id="moving_00", planner="dwa", max_steps=20, seed=2,
                               params={"v_samples": 5, "yaw_rate_samples": 5},
                               include_trajectory=False)
        assert episode["metrics"]["TS"] == 20 and episode["states"] is None
        with pytest.raises(ApiError) as error:
            api.step(map_id="moving_00", state=[*grid.start, 0.0, 0.0], params={"v_max": 9})
        assert error.value.status == 422 and "params.v_max" in str(error.value)
        with pytest.raises(ApiError) as error:
            api.scene()
        assert error.value.status == 404


def test_client_drives_a_controller_session(server_url):
    url, _ = server_url
    grid = mcdwa.load_map(bundled_maps()["moving_00"])
    planner = mcdwa.make_planner("dwa")
    with Client(url) as api:
        session = api.create_session(map_id="moving_00", planner="dwa")
        state = [*grid.start, 0.0, 0.0]
        decision = api.session_step(session["id"], state)
        expected = planner.step(state, grid, planner.plan_path(grid, grid.start, grid.goal),
                                grid.goal)
        assert decision["command"] == {"v": float(expected.command[0]),
                                       "yaw_rate": float(expected.command[1])}
        assert api.session(session["id"])["metrics"]["steps"] == 1
        moved = api.session_goal(session["id"], grid.start[:2] + np.array([1.0, 0.0]))
        assert moved["metrics"]["replans"] == 1
        api.end_session(session["id"])
        with pytest.raises(ApiError) as error:
            api.session(session["id"])
        assert error.value.status == 404


def test_large_body_is_refused_with_413_over_the_network(server_url):
    url, _ = server_url
    import httpx

    from app.api import limits

    blob = b"[" + b"0," * (limits.MAX_BODY_BYTES // 2) + b"0]"
    response = httpx.post(f"{url}/maps", content=blob, timeout=30,
                          headers={"content-type": "application/json"})
    assert response.status_code == 413
    assert response.json()["errors"][0]["type"] == "body_too_large"


def test_serve_refuses_inconsistent_worker_settings():
    from app.api import serve

    with pytest.raises(ValueError, match="workers = 0 must be >= 1"):
        serve(workers=0)
    with pytest.raises(ValueError, match="pass app=None"):
        serve(workers=2, app=create_app())
