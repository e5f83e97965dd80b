"""The session step's fast path (issue 22, performance): the same answers as the FastAPI
route, byte for byte, and a shared store's step in one thread hop."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

import app.api.routers.sessions as session_routes
from app.api import create_app
from tests.conftest import TEST_TIME_LIMITS
from tests.test_api_v3 import off_path_state


def without_fast_step(monkeypatch, **options):
    """An app whose session steps go through the FastAPI route (as before the fast path)."""
    monkeypatch.setattr(session_routes, "install_fast_step", lambda app: None)
    return create_app(**TEST_TIME_LIMITS, **options)


def raw_answers(client: TestClient) -> list[tuple]:
    """(status, headers, body) of a fixed list of session step requests, good and bad."""
    info = client.get("/maps/moving_00").json()
    created = client.post("/sessions", json={"map_id": "moving_00", "planner": "mc-dwa"})
    assert created.status_code == 201, created.text
    session = created.json()["id"]
    step = f"/sessions/{session}/step"
    start = [*info["start"], 0.0, 0.0]
    bodies = [
        (step, {"state": start}), (step, {"state": start}),
        (step, {"state": [start[0] + 0.05, start[1], start[2], 0.2, 0.0],
                "obstacles": [[1.0, 1.0, 0.1, 0.0, 0.3]]}),
        (step, {"state": start, "include_candidates": True, "include_rollouts": True}),
        (step, {"state": off_path_state(created.json()["path"])}),  # a re-plan
        (step, {"state": start}),
        (step, b"{not json"), (step, b"[" * 1000 + b"]" * 1000), (step, b""),
        (step, {"state": [0.0, 0.0, 0.0, 0.0, 0.0]}),  # in collision
        (step, {"state": start, "unknown": 1}), (step, {"state": [1.0, 2.0]}),
        ("/sessions/nosuch/step", {"state": start}),
        ("/sessions/" + "x" * 100 + "/step", {"state": start}),
        ("/sessions/" + "x" * 101 + "/step", {"state": start}),  # the route's 422
        ("/sessions/" + "x" * 101 + "/step", b"{not json"),
    ]
    out = []
    for path, body in bodies:
        content = body if isinstance(body, bytes) else json.dumps(body).encode()
        got = client.post(path, content=content, headers={"content-type": "application/json"})
        out.append((path.replace(session, "ID"), got.status_code,
                    sorted(got.headers.items()), got.content.replace(session.encode(), b"ID")))
    for method in ("GET", "PUT"):  # passed on to the route: its 405
        got = client.request(method, step)
        out.append((method, got.status_code, sorted(got.headers.items()),
                    got.content.replace(session.encode(), b"ID")))
    got = client.post(step, content=b'{"state": [1, 2, 3, 4, 5]}',
                      headers={"content-type": "text/plain"})
    out.append(("text/plain", got.status_code, sorted(got.headers.items()), got.content))
    return out


@pytest.mark.parametrize("shared", [False, True])
def test_the_fast_session_step_answers_as_the_fastapi_route(monkeypatch, tmp_path, shared):
    from app.api.store import DirectoryStore

    options = {"store": DirectoryStore(tmp_path / "fast")} if shared else {}
    with TestClient(create_app(**TEST_TIME_LIMITS, **options),
                    raise_server_exceptions=False) as client:
        fast = raw_answers(client)
    options = {"store": DirectoryStore(tmp_path / "route")} if shared else {}
    with TestClient(without_fast_step(monkeypatch, **options),
                    raise_server_exceptions=False) as client:
        routed = raw_answers(client)
    statuses = [answer[1] for answer in fast]
    assert statuses[:6] == [200] * 6 and 404 in statuses and 422 in statuses
    assert fast == routed


def test_the_fast_path_answers_the_session_step_and_passes_the_rest_on(monkeypatch):
    handled = []
    real = session_routes.step

    async def counted(request, session_id, parsed):
        handled.append(request.scope.get("endpoint"))  # set by the router, not the fast path
        return await real(request, session_id, parsed)

    app = create_app(**TEST_TIME_LIMITS)
    monkeypatch.setattr(session_routes, "step", counted)
    with TestClient(app) as client:
        start = [*client.get("/maps/moving_00").json()["start"], 0.0, 0.0]
        session = client.post("/sessions", json={"map_id": "moving_00"}).json()["id"]
        assert client.post(f"/sessions/{session}/step", json={"state": start}).status_code == 200
        assert client.get(f"/sessions/{session}").json()["metrics"]["steps"] == 1
    assert handled == [None]  # answered before FastAPI's router saw it


def test_a_shared_session_step_is_one_thread_hop(monkeypatch, tmp_path):
    """Read, cycle and commit run in one worker-thread call; a re-plan adds the path's
    hop and the cycle's second one (the cycle thread never waits on the search)."""
    import anyio.to_thread

    from app.api.store import DirectoryStore

    hops = []
    real = anyio.to_thread.run_sync

    async def counted(fn, *args, **kwargs):
        hops.append(getattr(fn, "func", fn).__name__)
        return await real(fn, *args, **kwargs)

    app = create_app(**TEST_TIME_LIMITS, store=DirectoryStore(tmp_path / "maps"))
    with TestClient(app) as client:
        start = [*client.get("/maps/moving_00").json()["start"], 0.0, 0.0]
        created = client.post("/sessions", json={"map_id": "moving_00"}).json()
        monkeypatch.setattr(session_routes.anyio.to_thread, "run_sync", counted)
        step = f"/sessions/{created['id']}/step"
        assert client.post(step, json={"state": start}).json()["replanned"] is False
        assert hops == ["_shared_cycle"]
        hops.clear()
        far = off_path_state(created["path"])
        assert client.post(step, json={"state": far}).json()["replanned"] is True
        assert hops == ["_shared_cycle", "session_path", "_shared_cycle"]
        assert client.get(step.removesuffix("/step")).json()["metrics"]["steps"] == 2
