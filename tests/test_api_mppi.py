"""REST with the MPPI family (issue 20): /planners lists the presets, /step takes and returns
the warm start (checked), sessions keep it server-side, in the shared store too."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

import mcdwa
from app.api import create_app
from app.api.store import DirectoryStore
from mcdwa.maps.bundled import bundled_maps
from tests.conftest import TEST_TIME_LIMITS

MAP_ID = "dense_00"
SMALL = {"batch_size": 100}  # few samples: quick, the same code


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(**TEST_TIME_LIMITS)) as test_client:
        yield test_client


@pytest.fixture(scope="module")
def grid() -> mcdwa.GridMap:
    return mcdwa.load_map(bundled_maps()[MAP_ID])


def state_of(grid) -> list[float]:
    return [*grid.start, 0.0, 0.0]


def test_planners_lists_the_mppi_presets_with_their_settings(client):
    body = client.get("/planners").json()
    names = [p["name"] for p in body["planners"]]
    assert names == list(mcdwa.planner_names()) and {"mppi", "mppi-table-i"} <= set(names)
    mppi = next(p for p in body["planners"] if p["name"] == "mppi")
    assert mppi["family"] == "mppi" and mppi["mppi"]["batch_size"] == 2000
    assert mppi["mppi"]["gamma"] == 0.015 and "mppi_path_align" in mppi["weights"]
    assert body["parameters"]["temperature"]["group"] == "mppi"
    assert next(p for p in body["planners"] if p["name"] == "dwa")["family"] == "dwa"


def test_stateless_step_returns_the_warm_start_and_takes_it_back(client, grid):
    request = {"map_id": MAP_ID, "state": state_of(grid), "planner": "mppi-table-i",
               "params": SMALL, "include_candidates": True}
    first = client.post("/step", json=request)
    assert first.status_code == 200, first.text
    out = first.json()
    assert out["objective"] == "cost" and len(out["sequence"]) == 56
    sequence = np.array(out["sequence"])
    np.testing.assert_allclose([out["command"]["v"], out["command"]["yaw_rate"]], sequence[0])
    np.testing.assert_array_equal(np.array(out["warm_start"])[:-1], sequence[1:])  # shifted
    assert sum(out["candidates"]["softmax"]) == pytest.approx(1.0)
    assert len(out["optimal_trajectory"]) == 57
    # the same request again is the same answer; with the warm start it starts elsewhere
    assert client.post("/step", json=request).json()["sequence"] == out["sequence"]
    carried = client.post("/step", json={**request, "warm_start": out["warm_start"]}).json()
    assert carried["sequence"] != out["sequence"]


def test_a_session_keeps_the_warm_start_between_steps(client, grid):
    stateless = {"map_id": MAP_ID, "state": state_of(grid), "planner": "mppi-table-i",
                 "params": SMALL}
    created = client.post("/sessions", json={"map_id": MAP_ID, "planner": "mppi-table-i",
                                             "params": SMALL})
    assert created.status_code in (200, 201), created.text
    session = created.json()["id"]
    # the session's path is the one a stateless step plans from the start
    first = client.post(f"/sessions/{session}/step", json={"state": state_of(grid)}).json()
    one = client.post("/step", json={**stateless, "path": first["planned_path"]}
                      if first.get("planned_path") else stateless).json()
    assert first["sequence"] == one["sequence"]
    second = client.post(f"/sessions/{session}/step", json={"state": state_of(grid)}).json()
    assert second["sequence"] != first["sequence"]  # it started from the kept warm start


def test_the_shared_store_keeps_the_warm_start_too(tmp_path, grid):
    """Two steps through a folder store (the session is serialised between them) give the
    same cycles as the in-process store."""
    def two_steps(app):
        with TestClient(app) as test_client:
            session = test_client.post("/sessions", json={
                "map_id": MAP_ID, "planner": "mppi-table-i", "params": SMALL}).json()["id"]
            return [test_client.post(f"/sessions/{session}/step",
                                     json={"state": state_of(grid)}).json()["sequence"]
                    for _ in range(2)]

    shared = two_steps(create_app(**TEST_TIME_LIMITS, store=DirectoryStore(tmp_path / "maps")))
    local = two_steps(create_app(**TEST_TIME_LIMITS))
    assert shared == local and shared[0] != shared[1]


@pytest.mark.parametrize(("warm_start", "where"), [
    ([[0.0, 0.0]] * 10, ["body", "warm_start"]),  # 10 rows, not 56
    ([[0.0, 0.0, 0.0]] * 56, ["body", "warm_start", 0]),  # three columns
])
def test_a_warm_start_of_the_wrong_shape_is_a_422_naming_the_field(client, grid, warm_start,
                                                                   where):
    response = client.post("/step", json={"map_id": MAP_ID, "state": state_of(grid),
                                          "planner": "mppi", "params": SMALL,
                                          "warm_start": warm_start})
    assert response.status_code == 422
    detail = response.json()["errors"][0]
    assert detail["loc"][:len(where)] == where
    if where == ["body", "warm_start"]:
        assert "(56, 2)" in detail["msg"] and "(10, 2)" in detail["msg"]


def test_non_finite_warm_start_and_warm_start_for_dwa_are_refused(client, grid):
    base = {"map_id": MAP_ID, "state": state_of(grid), "params": SMALL}
    text = (f'{{"map_id": "{MAP_ID}", "state": {state_of(grid)}, "planner": "mppi", '
            '"params": {"batch_size": 100}, "warm_start": [[NaN, 0.0]]}')
    response = client.post("/step", content=text, headers={"content-type": "application/json"})
    assert response.status_code == 422
    dwa = client.post("/step", json={**base, "params": {}, "planner": "dwa",
                                     "warm_start": [[0.0, 0.0]] * 20})
    assert dwa.status_code == 422 and dwa.json()["errors"][0]["loc"] == ["body", "warm_start"]


def test_mppi_parameters_are_checked_by_name(client, grid):
    response = client.post("/step", json={"map_id": MAP_ID, "state": state_of(grid),
                                          "planner": "mppi", "params": {"temperature": 0}})
    assert response.status_code == 422
    detail = response.json()["errors"][0]
    assert detail["loc"] == ["body", "params", "temperature"]
    assert "(0.0, 1000000.0]" in detail["msg"]
    # Nav2's own size fits the work limits (2000 x 57 rollout points); 6000 samples do not
    assert client.post("/step", json={"map_id": MAP_ID, "state": state_of(grid),
                                      "planner": "mppi"}).status_code == 200
    big = client.post("/step", json={"map_id": MAP_ID, "state": state_of(grid),
                                     "planner": "mppi", "params": {"batch_size": 6000}})
    assert big.status_code == 422
    assert big.json()["errors"][0]["loc"] == ["body", "params", "batch_size"]


def test_stateless_mppi_step_gives_the_weight_sensitivity_of_its_cheapest_sample(client, grid):
    # An MPPI sample's cost is Σ (w·raw)^p + the control cost, linear in x = w^p: at a
    # reported weight w' the named sample's cost equals the cheapest one's (checked from
    # the returned per-sample raw values and costs; PathFollow at power 2).
    powers = {use.term: use.options["cost_power"]
              for use in mcdwa.make_planner("mppi-table-i").terms}
    powers["mppi_path_follow"] = 2
    request = {"map_id": MAP_ID, "state": state_of(grid), "planner": "mppi-table-i",
               "params": {**SMALL, "mppi_path_follow.cost_power": 2},
               "include_candidates": True, "include_sensitivity": True}
    response = client.post("/step", json=request)
    assert response.status_code == 200, response.text
    out = response.json()
    candidates = out["candidates"]
    total = np.array(candidates["total"])
    best = out["best"]
    assert best == int(np.argmin(total))
    sensitivity = out["sensitivity"]
    assert set(sensitivity) == set(out["weights"]) == set(powers)
    checked = 0
    for key, entry in sensitivity.items():
        assert entry["weight"] == pytest.approx(out["weights"][key])
        raw = np.array(candidates["terms"][key]["raw"])
        for side in ("increase", "decrease"):
            if entry[side] is None:
                continue
            moved, other = entry[side]["weight"], entry[side]["candidate"]
            power = powers[key]
            cost = total + (moved ** power - entry["weight"] ** power) * raw ** power
            assert cost[other] == pytest.approx(cost[best], rel=1e-9, abs=1e-9)
            checked += 1
    assert checked >= 1
