"""REST service v2 (issue 12): planning time bound, /plan's polyline, sessions, the map store."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app, limits
from tests.conftest import TEST_TIME_LIMITS
from tests.test_api import corridor_map
from tests.test_path_smoothing import zigzag_maze


def maze_body(size: int) -> dict:
    far = (size - 2) * 0.05
    return {"map": {"occupancy": zigzag_maze(size).tolist(), "resolution": 0.05,
                    "start": [0.1, 0.1, 0.0], "goal": [far, far]},
            "robot_radius": 0.01, "safety_margin": 0.0, "path_clearance": 0.0}


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(**TEST_TIME_LIMITS)) as test_client:
        yield test_client


def test_plan_past_its_time_limit_is_a_503_naming_the_limit():
    with TestClient(create_app(plan_time_limit_s=0.01)) as slow:
        response = slow.post("/plan", json=maze_body(400))
    assert response.status_code == 503, response.text
    assert response.headers["retry-after"] == "5"
    assert "plan_time_limit_s" in response.json()["errors"][0]["msg"]


def test_plan_returns_a_polyline_that_step_accepts(client):
    # a 460 x 460 zig-zag maze: the raw cell path is longer than the path limit
    body = maze_body(460)
    raw = client.post("/plan", json={**body, "smooth": False})
    assert raw.status_code == 422, raw.text
    assert raw.json()["errors"][0]["loc"] == ["body", "smooth"]
    assert str(limits.MAX_PATH_POINTS) in raw.json()["errors"][0]["msg"]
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


# -------------------------------------------------------------------- sessions
def test_session_steps_match_the_stateless_step_with_the_kept_path_and_history(client):
    import mcdwa
    from mcdwa.maps.bundled import bundled_maps

    grid = mcdwa.load_map(bundled_maps()["moving_00"])
    created = client.post("/sessions", json={"map_id": "moving_00", "params": {"v_max": 1.5}})
    assert created.status_code == 201, created.text
    session = created.json()
    planner = mcdwa.make_planner("mc-dwa", v_max=1.5)
    core_path = planner.plan_path(grid, grid.start, grid.goal)
    state = [*grid.start, 0.0, 0.0]
    history = []
    obstacles = [[10.0, 10.0, 0.1, 0.0, 0.3]]
    for cycle in range(3):
        got = client.post(f"/sessions/{session['id']}/step",
                          json={"state": state, **({"obstacles": obstacles} if cycle == 0 else {})})
        assert got.status_code == 200, got.text
        decision = got.json()
        assert decision["replanned"] is False
        tracked = np.array(obstacles) + [[0.1 * planner.params.dt * cycle, 0, 0, 0, 0]]
        expected = planner.step(state, grid, core_path, grid.goal, obstacles=tracked,
                                history=np.array(history).reshape(-1, 2))
        assert decision["command"] == {"v": float(expected.command[0]),
                                       "yaw_rate": float(expected.command[1])}
        history.append([float(expected.command[0]), float(expected.command[1])])
        state = [state[0] + 0.01, state[1], state[2], *expected.command]
    info = client.get(f"/sessions/{session['id']}").json()
    assert info["metrics"]["steps"] == 3 and info["metrics"]["replans"] == 0
    assert info["history"] == history
    assert info["metrics"]["distance"] == pytest.approx(0.02, abs=1e-12)
    assert client.delete(f"/sessions/{session['id']}").status_code == 204
    assert client.get(f"/sessions/{session['id']}").status_code == 404


def test_a_session_replans_only_off_the_corridor_and_on_a_new_goal(client):
    body = {"map": {"occupancy": np.zeros((20, 60), dtype=int).tolist(), "resolution": 0.1},
            "start": [0.5, 0.5], "goal": [5.5, 0.5], "corridor": 0.5,
            "params": {"robot_radius": 0.1, "safety_margin": 0.0, "path_clearance": 0.0}}
    session = client.post("/sessions", json=body).json()
    assert session["path"] == [[0.5, 0.5], [5.5, 0.5]]  # straight: two vertices
    url = f"/sessions/{session['id']}"
    inside = client.post(url + "/step", json={"state": [2.0, 0.9, 0.0, 0.0, 0.0]}).json()
    assert inside["replanned"] is False and inside["planned_path"] is None  # 0.4 m off
    outside = client.post(url + "/step", json={"state": [2.0, 1.1, 0.0, 0.0, 0.0]}).json()
    assert outside["replanned"] is True  # 0.6 m off: re-planned from the state
    assert outside["planned_path"][0] == [2.0, 1.1]
    moved = client.post(url + "/goal", json={"goal": [1.0, 1.5]}).json()
    assert moved["path"][0] == [2.0, 1.1] and moved["path"][-1] == [1.0, 1.5]
    assert moved["metrics"]["replans"] == 2


def test_sessions_expire_when_idle_and_are_capped():
    import time

    body = {"map": {"occupancy": np.zeros((20, 60), dtype=int).tolist(), "resolution": 0.1},
            "start": [0.5, 0.5], "goal": [5.5, 0.5],
            "params": {"robot_radius": 0.1, "safety_margin": 0.0, "path_clearance": 0.0}}
    with TestClient(create_app(session_idle_s=1.0, session_capacity=2)) as small:
        first = small.post("/sessions", json=body).json()["id"]
        small.post("/sessions", json=body)
        full = small.post("/sessions", json=body)
        assert full.status_code == 503 and "limit is 2" in full.json()["errors"][0]["msg"]
        time.sleep(1.1)
        assert small.get(f"/sessions/{first}").status_code == 404  # expired
        assert small.post("/sessions", json=body).status_code == 201


@pytest.mark.parametrize("threads", [1, 2])
def test_session_steps_run_at_most_step_threads_at_once(monkeypatch, threads):
    """Four clients step at once; the cycles overlap only up to ``step_threads``."""
    import asyncio
    import threading
    import time

    import httpx

    from app.api.routers import sessions as sessions_router

    running, most, lock = [0], [0], threading.Lock()
    real_step = sessions_router.session_step

    def counting_step(*args, **kwargs):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        time.sleep(0.05)  # long enough for the other requests to arrive
        try:
            return real_step(*args, **kwargs)
        finally:
            with lock:
                running[0] -= 1

    monkeypatch.setattr(sessions_router, "session_step", counting_step)
    app = create_app(**TEST_TIME_LIMITS, step_threads=threads)
    body = {"map": {"occupancy": np.zeros((20, 60), dtype=int).tolist(), "resolution": 0.1},
            "start": [0.5, 0.5], "goal": [5.5, 0.5],
            "params": {"robot_radius": 0.1, "safety_margin": 0.0, "path_clearance": 0.0}}

    async def scenario():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as api:
            ids = [(await api.post("/sessions", json=body)).json()["id"] for _ in range(4)]
            return await asyncio.gather(*(
                api.post(f"/sessions/{i}/step", json={"state": [0.5, 0.5, 0.0, 0.0, 0.0]})
                for i in ids))

    try:
        answers = asyncio.run(scenario())
    finally:
        app.state.work.shutdown()
        app.state.parse.shutdown()
    assert [a.status_code for a in answers] == [200] * 4
    assert most[0] == threads
    with pytest.raises(ValueError, match="step_threads must be >= 1, got 0"):
        create_app(step_threads=0)


def test_a_session_refuses_a_bad_state_naming_it(client):
    session = client.post("/sessions", json={"map_id": "moving_00"}).json()
    got = client.post(f"/sessions/{session['id']}/step", json={"state": [-5, 0, 0, 0, 0]})
    assert got.status_code == 422
    assert got.json()["errors"][0]["loc"] == ["body", "state"]
    assert client.post("/sessions/nope/step", json={"state": [1, 1, 0, 0, 0]}).status_code == 404


# ------------------------------------------------------------ strict schema, errors
def test_the_schema_says_exactly_one_map_and_exactly_one_grid(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for name in ("PlanRequest", "StepRequest", "SimulateRequest", "SessionCreate"):
        assert schemas[name]["oneOf"] == [{"required": ["map_id"]}, {"required": ["map"]}]
    assert schemas["InlineMap"]["oneOf"] == [{"required": ["occupancy"]},
                                             {"required": ["png_base64"]}]
    assert "HTTPValidationError" not in schemas and "Problem" in schemas


@pytest.mark.parametrize("value", [0, 1, "yes", "on", "true", None])
def test_booleans_are_strict(client, value):
    body = {"map_id": "moving_00", "state": [3.37, 6.01, 0.532, 0, 0],
            "include_candidates": value}
    got = client.post("/step", json=body)
    assert got.status_code == 422, got.text
    assert got.json()["errors"][0]["loc"] == ["body", "include_candidates"]


def test_null_map_id_is_refused_as_the_schema_says(client):
    got = client.post("/plan", json={"map_id": None, "map": {"occupancy": [[0, 0], [0, 0]],
                                                             "resolution": 0.1}})
    assert got.status_code == 422 and got.json()["errors"][0]["loc"] == ["body", "map_id"]


@pytest.mark.parametrize("method,path,allowed", [
    ("PUT", "/maps", "GET, POST"), ("POST", "/health", "GET"), ("GET", "/plan", "POST"),
    ("PUT", "/sessions/abc", "DELETE, GET")])
def test_405_names_every_allowed_method(client, method, path, allowed):
    got = client.request(method, path)
    assert got.status_code == 405
    assert got.headers["allow"] == allowed
    assert got.headers["content-type"] == "application/problem+json"
    assert got.json()["status"] == 405 and allowed in got.json()["detail"]


@pytest.mark.parametrize("content_type", ["text/plain", "application/x-www-form-urlencoded",
                                          None])
def test_a_body_that_is_not_json_is_a_415(client, content_type):
    headers = {"content-type": content_type} if content_type else {}
    got = client.post("/plan", content=b'{"map_id": "moving_00"}', headers=headers)
    assert got.status_code == 415, got.text
    assert got.json()["errors"][0]["loc"] == ["header", "content-type"]


def test_a_map_with_its_goal_in_an_obstacle_is_refused_at_upload(client):
    occupancy = np.zeros((10, 10), dtype=int)
    occupancy[5, 5] = 100
    got = client.post("/maps", json={"occupancy": occupancy.tolist(), "resolution": 0.1,
                                     "goal": [0.55, 0.55]})
    assert got.status_code == 422
    assert got.json()["errors"][0]["loc"] == ["body", "map", "goal"]
    assert "obstacle" in got.json()["detail"]


def test_an_unexpected_exception_is_a_500_problem_without_trace():
    from app.api.routers import health

    app = create_app()

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError(f"secret in {health.__file__}")

    with TestClient(app, raise_server_exceptions=False) as failing:
        got = failing.get("/boom")
    assert got.status_code == 500
    assert got.headers["content-type"] == "application/problem+json"
    body = got.json()
    assert body["status"] == 500 and body["type"] == "urn:mcdwa:problem:internal_error"
    assert "secret" not in got.text and ".py" not in got.text and "Traceback" not in got.text


def test_every_schema_property_has_a_description(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    missing = [f"{name}.{prop}" for name, schema in schemas.items()
               for prop, spec in schema.get("properties", {}).items() if "description" not in spec]
    assert missing == []


# ------------------------------------------------------------------ exposure
def test_a_host_not_allowed_is_refused_with_a_problem():
    with TestClient(create_app(allowed_hosts=["localhost", "*.example.org"])) as guarded:
        assert guarded.get("/health", headers={"host": "localhost:8000"}).status_code == 200
        assert guarded.get("/health", headers={"host": "a.example.org"}).status_code == 200
        got = guarded.get("/health", headers={"host": "evil.example"})
    assert got.status_code == 400
    assert got.headers["content-type"] == "application/problem+json"
    assert got.json()["errors"][0]["loc"] == ["header", "host"]


def test_default_allowed_hosts_follow_the_bind_address():
    from app.api.middleware import default_allowed_hosts, parse_allowed_hosts

    assert default_allowed_hosts("127.0.0.1") == ["localhost", "127.0.0.1", "[::1]"]
    assert default_allowed_hosts("10.0.0.5") == ["localhost", "127.0.0.1", "[::1]", "10.0.0.5"]
    assert default_allowed_hosts("0.0.0.0") == ["*"]
    assert parse_allowed_hosts("a.org, b.org", "0.0.0.0") == ["a.org", "b.org"]
    with pytest.raises(ValueError, match="empty"):
        parse_allowed_hosts(" , ", "127.0.0.1")


def test_swagger_ui_is_served_from_the_package_not_a_cdn(client):
    page = client.get("/docs")
    assert page.status_code == 200
    assert "cdn" not in page.text and "https://" not in page.text
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
        assert f"/static-offline-docs/{asset}" in page.text
        got = client.get(f"/static-offline-docs/{asset}")
        assert got.status_code == 200 and len(got.content) > 10_000
    assert "https://" not in client.get("/redoc").text


def test_a_slow_body_gets_408_after_the_body_read_timeout():
    import socket
    import threading
    import time

    import uvicorn

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(create_app(body_read_timeout_s=0.5),
                                           host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        while not server.started:
            time.sleep(0.01)
        with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
            sock.sendall(b"POST /plan HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                         b"Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"map")
            answer = sock.recv(4096).decode()  # the body never completes: the server ends it
        assert answer.startswith("HTTP/1.1 408"), answer
        assert "body_read_timeout_s" in answer
    finally:
        server.should_exit = True
        thread.join(timeout=10)


# ------------------------------------------------------------------ map uploads
NAV2_YAML = """image: /etc/passwd
resolution: 0.1
origin: [1.0, 2.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
goal: [1.25, 2.05]
"""


def nav2_image() -> bytes:
    """A 3 x 4 PGM: top row black (occupied), then grey 205 (unknown), then white (free)."""
    import io

    from PIL import Image

    pixels = np.array([[0, 0, 0, 0], [205, 205, 205, 205], [254, 254, 254, 254]], np.uint8)
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, format="PPM")
    return out.getvalue()


def test_a_nav2_yaml_and_image_upload_is_read_by_map_server_rules(client, tmp_path):
    files = {"yaml": ("warehouse.yaml", NAV2_YAML.encode(), "application/x-yaml"),
             "image": ("warehouse.pgm", nav2_image(), "image/x-portable-graymap")}
    got = client.post("/maps", files=files)
    assert got.status_code == 201, got.text
    info = got.json()
    assert info["name"] == "warehouse" and info["shape"] == [3, 4]
    assert info["origin"] == [1.0, 2.0, 0.0] and info["resolution"] == 0.1
    grid = client.get(f"/maps/{info['id']}", params={"include_grid": "true"}).json()
    # row 0 is the lowest y: the image's bottom row (white: free) comes first
    assert grid["occupancy"] == [[0, 0, 0, 0], [-1, -1, -1, -1], [100, 100, 100, 100]]
    # the same as the core's file reader on the same two files (image named beside it)
    (tmp_path / "warehouse.pgm").write_bytes(nav2_image())
    (tmp_path / "warehouse.yaml").write_text(NAV2_YAML.replace("/etc/passwd", "warehouse.pgm"))
    from app.api.state import content_id
    from mcdwa.maps.formats import load_map

    assert info["id"] == content_id(load_map(tmp_path / "warehouse.yaml"))


@pytest.mark.parametrize("yaml_text,image,loc", [
    (NAV2_YAML.replace("resolution: 0.1", "resolution: -1"), None, ["body", "yaml"]),
    (NAV2_YAML, b"not an image", ["body", "image"]),
    ("[1, 2", None, ["body", "yaml"]),
    (NAV2_YAML.replace("goal: [1.25, 2.05]", "goal: [1.25, 2.25]"), None, ["body", "yaml", "goal"]),
])
def test_a_bad_nav2_upload_is_a_422_naming_the_part(client, yaml_text, image, loc):
    files = {"yaml": ("m.yaml", yaml_text.encode(), "text/plain"),
             "image": ("m.pgm", image if image is not None else nav2_image(), "image/png")}
    got = client.post("/maps", files=files)
    assert got.status_code == 422, got.text
    assert got.json()["errors"][0]["loc"] == loc


def test_a_nav2_upload_without_its_image_names_the_missing_part(client):
    got = client.post("/maps", files={"yaml": ("m.yaml", NAV2_YAML.encode(), "text/plain")})
    assert got.status_code == 422 and got.json()["errors"][0]["loc"] == ["body", "image"]


class GatedParse:
    """Stands in for the app's ParsePool: records each body it is given, holds it until
    ``open`` is set, then parses it in the real parse process."""

    def __init__(self, pool) -> None:
        self.pool, self.models, self.open = pool, [], None

    @property
    def status(self) -> str:
        return self.pool.status

    async def run(self, fn, model, raw, build_map):
        self.models.append(model.__name__)
        if self.open is not None:
            await self.open.wait()
        return await self.pool.run(fn, model, raw, build_map)


def large_map() -> dict:
    """A 600 x 600 map at 0.05 m (30 m square, a wall row every 50 cells with a gap): its
    JSON is past PARSE_IN_PROCESS_BYTES."""
    occupancy = np.zeros((600, 600), dtype=int)
    occupancy[50::50, 40:] = 100
    return {"occupancy": occupancy.tolist(), "resolution": 0.05, "start": [1.0, 1.0, 0.0],
            "goal": [1.0, 2.0]}


LARGE_BODIES = {
    "/maps": lambda m: m,
    "/plan": lambda m: {"map": m},
    "/step": lambda m: {"map": m, "state": [1.0, 1.0, 0.0, 0.0, 0.0],
                        "path": [[1.0, 1.0], [1.0, 2.0]]},
    "/simulate": lambda m: {"map": m, "max_steps": 2, "path": [[1.0, 1.0], [1.0, 2.0]]},
    "/sessions": lambda m: {"map": m},
}


@pytest.fixture
def gated_app():
    app = create_app(**TEST_TIME_LIMITS)
    app.state.parse = GatedParse(app.state.parse)
    yield app
    app.state.parse.pool.shutdown()
    app.state.work.shutdown()


@pytest.mark.parametrize("route", sorted(LARGE_BODIES))
def test_a_large_inline_map_is_parsed_in_the_parse_process_on_every_route(gated_app, route):
    import json

    from app.api.body import PARSE_IN_PROCESS_BYTES
    from app.api.state import content_id
    from mcdwa.maps.grid import GridMap

    spec = large_map()
    body = LARGE_BODIES[route](spec)
    assert len(json.dumps(body)) > PARSE_IN_PROCESS_BYTES
    with TestClient(gated_app) as test_client:
        got = test_client.post(route, json=body)
        small = test_client.post(route, json=LARGE_BODIES[route]({
            **corridor_map(30, 30), "start": [1.0, 1.0, 0.0], "goal": [1.0, 2.0]}))
        bad = test_client.post(route, json=LARGE_BODIES[route]({**spec, "resolution": -1}))
    assert got.status_code in (200, 201), got.text
    grid = GridMap(occupancy=np.asarray(spec["occupancy"]), resolution=0.05,
                   start=(1.0, 1.0, 0.0), goal=(1.0, 2.0))
    answered = got.json().get("id") if route == "/maps" else got.json()["map_id"]
    assert answered == content_id(grid)
    assert small.status_code in (200, 201), small.text
    model = {"/maps": "InlineMap", "/plan": "PlanRequest", "/step": "StepRequest",
             "/simulate": "SimulateRequest", "/sessions": "SessionCreate"}[route]
    assert gated_app.state.parse.models == [model, model]  # the large and the bad, not small
    loc = ["body", "resolution"] if route == "/maps" else ["body", "map", "resolution"]
    assert bad.status_code == 422 and bad.json()["errors"][0]["loc"] == loc


def test_health_answers_while_a_large_inline_map_step_is_being_parsed(gated_app):
    """The /step body waits in the parse process's queue (held by the gate), and /health
    is answered meanwhile: the event loop is not the one parsing it."""
    import asyncio

    import httpx

    async def scenario():
        gated_app.state.parse.open = asyncio.Event()
        transport = httpx.ASGITransport(app=gated_app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as api:
            step = asyncio.create_task(api.post("/step", json=LARGE_BODIES["/step"](
                large_map()), timeout=300))
            for _ in range(3000):
                if gated_app.state.parse.models or step.done():
                    break
                await asyncio.sleep(0.01)
            assert gated_app.state.parse.models == ["StepRequest"], "not sent to be parsed"
            health = await api.get("/health")
            assert health.status_code == 200 and not step.done()
            gated_app.state.parse.open.set()
            return (await step)

    answer = asyncio.run(scenario())
    assert answer.status_code == 200, answer.text
    assert answer.json()["status"] in ("ok", "no_admissible")


@pytest.mark.parametrize("body,loc", [
    ({"map_id": "moving_00", "path_clearance": False}, ["body", "path_clearance"]),
    ({"map_id": "moving_00", "goal": [True, 1.0]}, ["body", "goal", 0]),
    ({"map_id": "moving_00", "robot_radius": "0.3"}, ["body", "robot_radius"]),
])
def test_numbers_are_strict_booleans_and_strings_are_not_numbers(client, body, loc):
    got = client.post("/plan", json=body)
    assert got.status_code == 422, got.text
    assert got.json()["errors"][0]["loc"] == loc
    assert client.post("/plan", json={"map_id": "moving_00", "robot_radius": 1}).status_code \
        in (200, 422)  # an integer is a number (422 only if no path for that radius)


def test_integers_refuse_booleans(client):
    got = client.post("/simulate", json={"map_id": "moving_00", "seed": False, "max_steps": 1})
    assert got.status_code == 422 and got.json()["errors"][0]["loc"] == ["body", "seed"]
    bad = client.post("/maps", json={"occupancy": [[0, True], [0, 0]], "resolution": 0.1})
    assert bad.status_code == 422
    assert bad.json()["errors"][0]["loc"] == ["body", "occupancy", 0, 1]


@pytest.mark.parametrize("value,accepted", [(3, True), (3.0, True), (3.5, False), (True, False),
                                            ("3", False), (2.5e-42, False), (-0.0, True)])
def test_integers_are_json_schema_integers(client, value, accepted):
    """`{"type": "integer"}` admits 3.0 (a number with a zero fraction), not a bool or a
    string; one error naming the range otherwise."""
    got = client.post("/simulate", json={"map_id": "moving_00", "seed": value, "max_steps": 1,
                                         "include_trajectory": False})
    if accepted:
        assert got.status_code == 200 and got.json()["seed"] == int(value), got.text
    else:
        assert got.status_code == 422
        assert got.json()["errors"] == [{"loc": ["body", "seed"], "type": "integer",
                                         "msg": "Input should be an integer in [0, 4294967295]"}]
    cells = client.post("/maps", json={"occupancy": [[0, 100.0], [value, 0]], "resolution": 0.1})
    assert (cells.status_code in (200, 201)) == (accepted and 0 <= value <= 100), cells.text


def test_ragged_occupancy_and_a_bad_base64_png_are_named(client):
    ragged = client.post("/maps", json={"occupancy": [[0, 0, 0], [0, 0]], "resolution": 0.1})
    assert ragged.status_code == 422 and ragged.json()["errors"][0]["type"] == "ragged_occupancy"
    for text in ("iVBORw0KGg", "iVBORw0KGgoA=", "iVBORw0KGgoAAA", "iVBORw0KGgoAAAA=\n"):
        got = client.post("/maps", json={"png_base64": text, "resolution": 0.1})
        assert got.status_code == 422, text
        assert got.json()["errors"][0]["loc"] == ["body", "png_base64"]
        assert got.json()["errors"][0]["type"] == "string_pattern_mismatch", text


def test_a_simulate_start_is_three_or_five_numbers_in_the_schema(client):
    start = client.get("/openapi.json").json()["components"]["schemas"]["SimulateRequest"][
        "properties"]["start"]["anyOf"][0]["oneOf"]
    assert [(s["minItems"], s["maxItems"]) for s in start] == [(3, 3), (5, 5)]
    assert [item["maximum"] for item in start[1]["prefixItems"]] == [
        limits.MAX_COORDINATE, limits.MAX_COORDINATE, limits.MAX_ANGLE, limits.MAX_SPEED,
        limits.MAX_SPEED]
