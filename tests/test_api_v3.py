"""REST service v3 (issue 22): parse safety, the parse process, the store and the exposure."""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app, limits
from tests.conftest import TEST_TIME_LIMITS
from tests.test_api_v2 import NAV2_YAML, large_map, nav2_image


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(**TEST_TIME_LIMITS), raise_server_exceptions=False) as test_client:
        yield test_client


def upload(client, yaml_text: str, image: bytes | None = None):
    files = {"yaml": ("m.yaml", yaml_text.encode(), "text/plain"),
             "image": ("m.pgm", nav2_image() if image is None else image, "image/png")}
    return client.post("/maps", files=files)


# ------------------------------------------------------------- 1: deep JSON
JSON_ROUTES = ["/maps", "/plan", "/step", "/simulate", "/sessions", "/sessions/abc/step",
               "/sessions/abc/goal"]


@pytest.mark.parametrize("route", JSON_ROUTES)
@pytest.mark.parametrize("depth", [250, 1000, 100_000])
def test_deeply_nested_json_is_a_422_naming_where(client, route, depth):
    body = "[" * depth + "]" * depth
    got = client.post(route, content=body, headers={"content-type": "application/json"})
    assert got.status_code == 422, got.text
    item = got.json()["errors"][0]
    assert item["type"] == "json_invalid" and item["loc"][0] == "body"
    assert isinstance(item["loc"][1], int) and 0 <= item["loc"][1] <= len(body)
    assert "nest" in item["msg"]


def test_deep_json_in_a_large_body_is_a_422_from_the_parse_process(client):
    body = "[" * 1000 + " " * (1 << 18) + "]" * 1000
    got = client.post("/step", content=body, headers={"content-type": "application/json"})
    assert got.status_code == 422, got.text
    assert got.json()["errors"][0]["type"] == "json_invalid"


# ---------------------------------------------------- 2: YAML aliases and merges
def alias_bomb(levels: int) -> str:
    """Each level is a list of nine aliases of the one before: 9**levels items."""
    lines = [NAV2_YAML.strip(), "l0: &l0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join([*lines, f"name: *l{levels - 1}"]) + "\n"


@pytest.mark.parametrize("text", [
    alias_bomb(5),
    NAV2_YAML + "base: &b {x: 1}\nother: {<<: *b}\n",
    NAV2_YAML + "moving_obstacles: &o [{start: [1.1, 2.1], end: [1.2, 2.1]}]\nmore: *o\n",
])
def test_yaml_aliases_of_collections_and_merges_are_refused_briefly(client, text):
    got = upload(client, text)
    assert got.status_code == 422, got.text[:300]
    assert got.json()["errors"][0]["loc"] == ["body", "yaml"]
    assert "alias" in got.text or "merge" in got.text
    assert len(got.content) < 2000


def test_a_scalar_alias_is_still_read():
    from mcdwa.maps.formats import _load_yaml

    assert _load_yaml("a: &x 0.5\nb: *x\n", "t") == {"a": 0.5, "b": 0.5}


def test_map_messages_never_echo_a_value_in_full():
    from mcdwa.maps.formats import load_nav2_upload
    from mcdwa.maps.grid import MapError

    text = NAV2_YAML.replace("resolution: 0.1", "resolution: [" + "1, " * 100_000 + "1]")
    with pytest.raises(MapError) as caught:
        load_nav2_upload(text, nav2_image())
    assert len(str(caught.value)) < 300


# ------------------------------------------------------------ 4: huge integers
HUGE = "1" + "0" * 400


@pytest.mark.parametrize("old,new", [
    ("resolution: 0.1", f"resolution: {HUGE}"),
    ("origin: [1.0, 2.0, 0.0]", f"origin: [{HUGE}, 2.0, 0.0]"),
    ("free_thresh: 0.196", f"free_thresh: {HUGE}"),
    ("goal: [1.25, 2.05]", f"goal: [1.25, {HUGE}]"),
    ("goal: [1.25, 2.05]", f"goal: [1.25, 2.05]\nstart: [{HUGE}, 2.05]"),
    ("goal: [1.25, 2.05]", "goal: [1.25, 2.05]\nmoving_obstacles: [{start: [1.1, 2.1], "
                           f"end: [1.2, 2.1], speed: {HUGE}}}]"),
    ("resolution: 0.1", "resolution: " + "9" * 5000),  # past Python's int-parsing limit
])
def test_huge_integers_in_an_upload_are_a_422(client, old, new):
    assert old in NAV2_YAML
    got = upload(client, NAV2_YAML.replace(old, new))
    assert got.status_code == 422, got.text[:300]
    assert got.json()["errors"][0]["loc"] == ["body", "yaml"]
    assert len(got.content) < 2000


# ------------------------------------------------------------- 10: obstacle limit
def obstacles_yaml(count: int) -> str:
    items = ", ".join(["{start: [1.1, 2.1], end: [1.2, 2.1], radius: 0.01}"] * count)
    return NAV2_YAML + f"moving_obstacles: [{items}]\n"


def test_an_uploaded_yaml_keeps_the_obstacle_limit(client):
    assert upload(client, obstacles_yaml(limits.MAX_OBSTACLES)).status_code == 201
    got = upload(client, obstacles_yaml(limits.MAX_OBSTACLES + 1))
    assert got.status_code == 422, got.text[:300]
    assert got.json()["errors"][0]["loc"] == ["body", "yaml"]
    assert str(limits.MAX_OBSTACLES) in got.json()["errors"][0]["msg"]


# --------------------------------------------- 3 and 11: the bounded parse process
def wait_for(fn, seconds: float = 60.0):
    """``fn()`` until it is truthy (the parse process restarting takes a second or two)."""
    end = time.monotonic() + seconds
    while True:
        got = fn()
        if got or time.monotonic() > end:
            return got
        time.sleep(0.2)


def test_a_yaml_upload_is_read_in_the_parse_process_within_its_time_limit():
    app = create_app(**TEST_TIME_LIMITS, parse_time_limit_s=0.05)
    junk = NAV2_YAML + "junk: [" + ",".join(["0"] * 400_000) + "]\n"  # ~0.8 MB, > 1 s to read
    with TestClient(app, raise_server_exceptions=False) as test_client:
        got = upload(test_client, junk)
        assert got.status_code == 503, got.text[:300]
        assert got.headers["retry-after"]
        assert "parse_time_limit_s" in got.json()["detail"]
        app.state.parse.time_limit_s = 60.0
        # the child was killed and is replaced: a small upload is read again
        assert wait_for(lambda: upload(test_client, NAV2_YAML).status_code == 201)
        assert app.state.parse.pid() is not None and app.state.parse.pid() != os.getpid()


def test_a_yaml_over_max_yaml_bytes_is_refused(client):
    got = upload(client, NAV2_YAML + "#" * limits.MAX_YAML_BYTES)
    assert got.status_code == 422 and got.json()["errors"][0]["type"] == "limit_exceeded"


def test_the_parse_process_restarts_after_its_child_dies():
    app = create_app(**TEST_TIME_LIMITS)
    body = json.dumps({"map": large_map()})
    headers = {"content-type": "application/json"}
    with TestClient(app, raise_server_exceptions=False) as test_client:
        assert test_client.post("/plan", content=body, headers=headers).status_code == 200
        os.kill(app.state.parse.pid(), signal.SIGKILL)
        time.sleep(0.5)
        got = test_client.post("/plan", content=body, headers=headers)
        assert got.status_code == 503, got.text[:300]
        assert got.headers["retry-after"] and got.json()["type"].endswith("parse_unavailable")
        assert wait_for(lambda: test_client.post("/plan", content=body,
                                                 headers=headers).status_code == 200)
        assert test_client.get("/health").json()["components"]["parse"] == "ok"


def test_shutdown_does_not_wait_for_a_parse_past_its_limit():
    app = create_app(**TEST_TIME_LIMITS, parse_time_limit_s=0.05)
    junk = NAV2_YAML + "junk: [" + ",".join(["0"] * 400_000) + "]\n"
    with TestClient(app, raise_server_exceptions=False) as test_client:
        assert upload(test_client, junk).status_code == 503
        pid = app.state.parse.pid()
    began = time.monotonic()
    app.state.parse.shutdown()
    assert time.monotonic() - began < 10
    if pid is not None:
        with pytest.raises(ProcessLookupError):
            for _ in range(50):
                os.kill(pid, 0)
                time.sleep(0.1)


def test_bodies_still_parse_in_place_when_small(client):
    occupancy = np.zeros((10, 10), dtype=int).tolist()
    got = client.post("/maps", json={"occupancy": occupancy, "resolution": 0.1})
    assert got.status_code in (200, 201)


# ------------------------------------------------------------------ 12: Redis down
def start_redis(port: int):
    import shutil
    import subprocess

    import redis

    binary = shutil.which("redis-server")
    if binary is None:
        pytest.skip("redis-server is not installed (apt-get install redis-server)")
    process = subprocess.Popen([binary, "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                                "--appendonly", "no"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    client = redis.Redis(port=port)
    deadline = time.monotonic() + 10
    while True:
        try:
            client.ping()
            return process
        except redis.ConnectionError:
            assert process.poll() is None and time.monotonic() < deadline, "no redis-server"
            time.sleep(0.05)


def test_redis_down_is_a_503_with_retry_after_and_health_names_the_store():
    from app.api.store import RedisStore
    from tests.conftest import free_port

    port = free_port()
    process = start_redis(port)
    try:
        app = create_app(**TEST_TIME_LIMITS, store=RedisStore(f"redis://127.0.0.1:{port}/0"))
        with TestClient(app, raise_server_exceptions=False) as test_client:
            posted = test_client.post("/maps", json={"occupancy": np.zeros(
                (40, 40), dtype=int).tolist(), "resolution": 0.05, "start": [0.5, 0.5, 0.0],
                "goal": [1.5, 1.5]})
            assert posted.status_code == 201, posted.text
            map_id = posted.json()["id"]
            assert test_client.get("/health").json()["components"]["store"] == "ok"
            process.terminate()
            process.wait(timeout=10)
            for method, path, body in [("GET", "/health", None), ("GET", f"/maps/{map_id}", None),
                                       ("POST", "/plan", {"map_id": map_id}),
                                       ("GET", "/maps?cursor=s:", None)]:
                got = test_client.request(method, path, json=body)
                assert got.status_code == 503, (path, got.text)
                assert int(got.headers["retry-after"]) > 0
                item = got.json()["errors"][0]
                assert item["type"] == "store_unavailable" and item["loc"] == ["store"]
                assert f"127.0.0.1:{port}" in item["msg"]
            # what needs no store still answers
            assert test_client.post("/plan", json={"map_id": "moving_00"}).status_code == 200
            process = start_redis(port)
            assert test_client.get("/health").status_code == 200
    finally:
        process.terminate()
        process.wait(timeout=10)


# --------------------------------------------------------------- 14: the minor ones
@pytest.mark.parametrize("path,allowed", [
    ("/", "GET"), ("/docs", "GET"), ("/openapi.json", "GET, HEAD"), ("/limits", "GET"),
    ("/static-offline-docs/swagger-ui.css", "GET, HEAD"), ("/sessions/abc/step", "POST")])
def test_405_allow_lists_the_methods_also_off_the_schema(client, path, allowed):
    got = client.put(path)
    assert got.status_code == 405
    assert got.headers["allow"] == allowed


HOSTS = ["localhost", "*.example.org"]


@pytest.mark.parametrize("host,served", [
    ("LOCALHOST:8000", True), ("A.Example.ORG", True), ("localhost.", True),
    ("[::1].evil.com", False), ("127.0.0.1:80@evil.com", False), ("localhost:80@evil.com", False),
    ("localhost evil.com", False), ("localhost:", False), ("localhost:8000/x", False),
    ("evil.com#.example.org", False), ("", False)])
def test_the_host_check_is_case_insensitive_and_strict(host, served):
    with TestClient(create_app(allowed_hosts=HOSTS)) as guarded:
        got = guarded.get("/health", headers={"host": host})
    assert (got.status_code == 200) is served, got.text
    if not served:
        assert got.status_code == 400 and got.json()["errors"][0]["loc"] == ["header", "host"]


def test_two_host_headers_are_refused():
    import httpx

    app = create_app(allowed_hosts=HOSTS)
    transport = httpx.ASGITransport(app=app)

    async def ask():
        async with httpx.AsyncClient(transport=transport, base_url="http://localhost") as api:
            request = api.build_request("GET", "/health")
            request.headers = httpx.Headers([("host", "localhost"), ("host", "evil.com")])
            return await api.send(request)

    import asyncio

    got = asyncio.run(ask())
    assert got.status_code == 400 and "2 Host headers" in got.json()["detail"]


@pytest.fixture(scope="module")
def uvicorn_url():
    """The app on real uvicorn with the protocol ``app.api.serve`` uses."""
    import threading

    import uvicorn

    from app.api import http_protocol
    from tests.conftest import free_port

    port = free_port()
    config = uvicorn.Config(create_app(**TEST_TIME_LIMITS, allowed_hosts=["localhost"]),
                            host="127.0.0.1", port=port, log_level="warning",
                            http=http_protocol())
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    yield port
    server.should_exit = True
    thread.join(timeout=10)


def raw_request(port: int, text: str) -> bytes:
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(text.encode("latin-1"))
        answer = b""
        while b"\r\n\r\n" not in answer:
            chunk = sock.recv(65536)
            if not chunk:
                break
            answer += chunk
        return answer


@pytest.mark.parametrize("target,status", [
    ("http://evil.example/health", b" 400 "), ("http://localhost:8000/health", b" 200 "),
    ("/health", b" 200 ")])
def test_an_absolute_form_target_is_checked_like_a_host_header(uvicorn_url, target, status):
    answer = raw_request(uvicorn_url, f"GET {target} HTTP/1.1\r\nHost: localhost\r\n"
                                      "Connection: close\r\n\r\n")
    assert answer.split(b"\r\n")[0].endswith(status.strip()) or status in answer[:20], answer


@pytest.mark.parametrize("cursor", ["b:no_such_map", "p:sha256-0000000000000000", "s:../x",
                                    "b:"])
def test_an_unknown_cursor_is_a_422_not_the_first_page(client, cursor):
    got = client.get("/maps", params={"cursor": cursor})
    assert got.status_code == 422, got.text[:300]
    assert got.json()["errors"][0]["loc"] == ["query", "cursor"]


@pytest.mark.parametrize("charset,status", [("latin-1", 415), ("utf-16", 415), ("UTF-8", 200),
                                            ('"utf-8"', 200)])
def test_a_json_body_in_another_charset_is_a_415(client, charset, status):
    got = client.post("/plan", content=b'{"map_id": "moving_00"}',
                      headers={"content-type": f"application/json; charset={charset}"})
    assert got.status_code == status, got.text[:300]
    if status == 415:
        assert got.json()["errors"][0]["loc"] == ["header", "content-type"]


@pytest.mark.parametrize("value,kind", [("NaN", "finite_number"), ("-Infinity", "finite_number"),
                                        ("[1]", "param_value"), ("null", "param_value")])
def test_a_bad_parameter_value_is_one_error_of_its_kind(client, value, kind):
    body = '{"map_id": "moving_00", "state": [5.37, 7.41, 0.5, 0, 0], "params": {"v_max": %s}}'
    got = client.post("/step", content=(body % value).encode(),
                      headers={"content-type": "application/json"})
    assert got.status_code == 422
    assert [(e["loc"], e["type"]) for e in got.json()["errors"]] == [
        (["body", "params", "v_max"], kind)]


def test_an_inline_map_sent_again_is_the_same_decoded_map_and_stays_out_of_the_store():
    app = create_app(**TEST_TIME_LIMITS)
    spec = {"occupancy": np.zeros((100, 100), dtype=int).tolist(), "resolution": 0.05,
            "start": [1.0, 1.0, 0.0], "goal": [4.0, 4.0]}
    with TestClient(app) as test_client:
        first = test_client.post("/plan", json={"map": spec})
        assert first.status_code == 200, first.text
        map_id = first.json()["map_id"]
        decoded = app.state.maps.get(map_id)
        assert test_client.post("/plan", json={"map": spec}).json()["map_id"] == map_id
        assert app.state.maps.get(map_id) is decoded  # its clearance tables are kept
        assert app.state.maps.store.count() == 0  # planning requests do not fill the store
        assert test_client.post("/plan", json={"map_id": map_id}).status_code == 200


def test_redoc_fetches_nothing_from_outside(client):
    import re

    page = client.get("/redoc")
    assert page.status_code == 200
    scripts = re.findall(r'<script src="([^"]+)"', page.text)
    assert scripts and all(src.startswith("/") for src in scripts)
    for src in scripts:
        code = client.get(src)
        assert code.status_code == 200 and len(code.content) > 100_000
        assert re.findall(rb"https://[\w./-]+\.(?:svg|png|gif|jpg|css|woff2?|ttf)\b",
                          code.content) == []


# ------------------------------------------------------------- 9: the folder store
def tiny_maps(count: int):
    from mcdwa.maps.grid import GridMap

    return [GridMap.from_array(np.zeros((3, 3), bool), 0.01 * (i + 1)) for i in range(count)]


def test_the_folder_store_counts_disk_use(tmp_path):
    from app.api.state import content_id
    from app.api.store import DirectoryStore, encode_map

    store = DirectoryStore(tmp_path / "maps")
    for grid in tiny_maps(50):
        store.put(content_id(grid), *encode_map(grid))
    files = [p for p in (tmp_path / "maps").iterdir() if p.name.startswith("sha256-")]
    assert len(files) == 100
    on_disk = sum(p.stat().st_blocks * 512 for p in files)
    assert on_disk > 0
    assert 0.9 * on_disk <= store.size_bytes() <= 1.1 * on_disk + 100 * 4096


def test_the_folder_store_never_lists_its_folder_after_opening(tmp_path, monkeypatch):
    import pathlib

    from app.api.state import content_id
    from app.api.store import DirectoryStore, encode_map

    grids = tiny_maps(20)
    store = DirectoryStore(tmp_path / "maps", max_bytes=10 * store_cost(grids[0]))

    real = {"scandir": os.scandir, "listdir": os.listdir, "iterdir": pathlib.Path.iterdir,
            "glob": pathlib.Path.glob}

    def guard(name):
        def listing(*args, **kwargs):
            if any(str(tmp_path) in str(arg) for arg in args):
                raise AssertionError("the store's folder was listed")
            return real[name](*args, **kwargs)
        return listing

    monkeypatch.setattr(os, "scandir", guard("scandir"))
    monkeypatch.setattr(os, "listdir", guard("listdir"))
    monkeypatch.setattr(pathlib.Path, "iterdir", guard("iterdir"))
    monkeypatch.setattr(pathlib.Path, "glob", guard("glob"))
    for grid in grids:
        store.put(content_id(grid), *encode_map(grid))
    assert store.count() == 10  # the ten most recent, the others evicted
    assert store.ids_after("", 100) == sorted(content_id(g) for g in grids[10:])
    assert store.get(content_id(grids[0])) is None
    assert store.size_bytes() <= store.max_bytes
    with TestClient(create_app(store=store)) as test_client:
        assert test_client.get("/health").json()["maps"] > 10
    monkeypatch.undo()
    left = {p.name.split(".")[0] for p in (tmp_path / "maps").iterdir()
            if p.name.startswith("sha256-")}
    assert left == {content_id(g) for g in grids[10:]}  # evicted files are deleted


def store_cost(grid) -> int:
    import tempfile

    from app.api.store import DirectoryStore, encode_map

    return DirectoryStore(tempfile.mkdtemp()).cost(*encode_map(grid))


def test_a_folder_index_is_rebuilt_from_the_files(tmp_path):
    from app.api.state import content_id
    from app.api.store import DirectoryStore, encode_map

    store = DirectoryStore(tmp_path)
    ids = sorted(content_id(g) for g in tiny_maps(3))
    for grid in tiny_maps(3):
        store.put(content_id(grid), *encode_map(grid))
    for name in ("index.sqlite3", "index.sqlite3-wal", "index.sqlite3-shm"):
        (tmp_path / name).unlink(missing_ok=True)
    again = DirectoryStore(tmp_path)
    assert again.ids_after("", 10) == ids and again.get(ids[0]) is not None


# --------------------------------------------------- 7: sessions bounded by memory
def square_map(side: int, offset: float = 0.0) -> dict:
    """A free square ``side`` cells wide at 0.05 m; ``offset`` makes another content."""
    return {"occupancy": np.zeros((side, side), dtype=int).tolist(), "resolution": 0.05,
            "origin": [offset, 0.0, 0.0], "start": [offset + 1.0, 1.0, 0.0],
            "goal": [offset + 2.0, 2.0]}


def test_one_client_cannot_take_every_session():
    app = create_app(**TEST_TIME_LIMITS, sessions_per_client=2)
    with TestClient(app, client=("10.0.0.1", 5000)) as first, \
            TestClient(app, client=("10.0.0.2", 5000)) as second:
        for _ in range(2):
            assert first.post("/sessions", json={"map_id": "moving_00"}).status_code == 201
        refused = first.post("/sessions", json={"map_id": "moving_00"})
        assert refused.status_code == 429, refused.text
        assert refused.headers["retry-after"] and "per client" in refused.json()["detail"]
        assert second.post("/sessions", json={"map_id": "moving_00"}).status_code == 201


def test_the_session_cap_counts_memory_and_sessions_share_a_map():
    from app.api.state import grid_bytes
    from mcdwa.maps.grid import GridMap

    one_map = grid_bytes(GridMap.from_array(np.zeros((200, 200), bool), 0.05))
    app = create_app(**TEST_TIME_LIMITS, session_bytes=int(2.5 * one_map))
    with TestClient(app) as test_client:
        for _ in range(5):  # one map, five sessions: the map is held once
            got = test_client.post("/sessions", json={"map": square_map(200)})
            assert got.status_code == 201, got.text
        assert app.state.sessions.memory() < 2 * one_map
        assert test_client.post("/sessions", json={"map": square_map(200, 20.0)}).status_code \
            == 201
        refused = test_client.post("/sessions", json={"map": square_map(200, 40.0)})
        assert refused.status_code == 503, refused.text
        assert refused.headers["retry-after"] and "MiB" in refused.json()["detail"]
        # the same map as an open session costs only the session itself
        assert test_client.post("/sessions", json={"map": square_map(200)}).status_code == 201


def test_reading_a_session_does_not_keep_it_alive():
    app = create_app(**TEST_TIME_LIMITS, session_idle_s=1.0)
    with TestClient(app) as test_client:
        session = test_client.post("/sessions", json={"map_id": "moving_00"}).json()["id"]
        time.sleep(0.6)
        assert test_client.get(f"/sessions/{session}").status_code == 200
        time.sleep(0.6)
        assert test_client.get(f"/sessions/{session}").status_code == 404


def test_mcdwa_api_takes_the_session_options(monkeypatch):
    import app.api
    from app.cli import main

    seen = {}
    monkeypatch.setattr(app.api, "serve", lambda **kwargs: seen.update(kwargs))
    assert main(["api", "--session-capacity", "3", "--session-idle", "30",
                 "--session-memory", "64", "--sessions-per-client", "2"]) == 0
    assert seen["app_options"] == {"session_capacity": 3, "session_idle_s": 30.0,
                                   "session_bytes": 64 * 2 ** 20, "sessions_per_client": 2}
    with pytest.raises(SystemExit):
        main(["api", "--session-capacity", "0"])
    built = create_app(**seen["app_options"])
    assert (built.state.sessions.capacity, built.state.sessions.idle_s,
            built.state.sessions.max_bytes, built.state.sessions.per_client) == (
        3, 30.0, 64 * 2 ** 20, 2)


# ------------------------------------------- 5: no step waits behind another's re-plan
def off_path_state(path: list) -> list:
    """A free state on moving_00 more than 3 m from ``path`` (a re-plan is due there)."""
    import mcdwa
    from mcdwa.geometry import project_onto_polyline
    from mcdwa.maps.bundled import bundled_maps

    grid = mcdwa.load_map(bundled_maps()["moving_00"])
    vertices = np.asarray(path)
    for x in np.arange(2.0, 38.0, 0.5):
        for y in np.arange(2.0, 38.0, 0.5):
            point = np.array([x, y])
            if (grid.clearance_at(point[None])[0] > 1.0
                    and project_onto_polyline(point, vertices)[0] > 3.0):
                return [float(x), float(y), 0.0, 0.0, 0.0]
    raise AssertionError("no free point off the path")


def test_a_session_step_never_waits_behind_another_sessions_replan(monkeypatch):
    import asyncio
    import threading

    import httpx

    import app.api.service as service

    app = create_app(**TEST_TIME_LIMITS)
    app.state.paths = None  # re-plans in this process's threads, where the gate can hold one
    entered, gate = threading.Event(), threading.Event()
    real = service.global_path

    def gated(grid, start, goal, **options):
        if options.get("field") == "state":  # a re-plan from a step's state
            entered.set()
            gate.wait(60)
        return real(grid, start, goal, **options)

    monkeypatch.setattr(service, "global_path", gated)

    async def scenario():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as api:
            first = (await api.post("/sessions", json={"map_id": "moving_00"})).json()
            second = (await api.post("/sessions", json={"map_id": "moving_00"})).json()
            far = off_path_state(first["path"])
            replanning = asyncio.create_task(api.post(f"/sessions/{first['id']}/step",
                                                      json={"state": far}, timeout=120))
            while not entered.is_set():
                await asyncio.sleep(0.01)
            start = [*second["path"][0], 0.0, 0.0, 0.0]
            answers = []
            for _ in range(5):  # the other session steps while the re-plan is held
                answers.append(await asyncio.wait_for(
                    api.post(f"/sessions/{second['id']}/step", json={"state": start}), 20))
            still_held = not replanning.done()
            gate.set()
            return answers, still_held, await replanning

    try:
        answers, still_held, replanned = asyncio.run(scenario())
    finally:
        gate.set()
    assert [a.status_code for a in answers] == [200] * 5
    assert still_held
    assert replanned.status_code == 200 and replanned.json()["replanned"] is True


def test_path_searches_run_in_the_path_process_which_restarts():
    app = create_app(**TEST_TIME_LIMITS)
    with TestClient(app, raise_server_exceptions=False) as test_client:
        assert app.state.paths.pid() is None
        assert test_client.post("/plan", json={"map_id": "moving_00"}).status_code == 200
        child = app.state.paths.pid()
        assert child is not None and child != os.getpid()
        step = test_client.post("/step", json={"map_id": "moving_00",
                                               "state": [5.37, 7.41, 0.545, 0.0, 0.0]})
        assert step.status_code == 200 and step.json()["planned_path"]
        assert app.state.paths.pid() == child  # the same child, the map kept there
        os.kill(child, signal.SIGKILL)
        time.sleep(0.5)
        got = test_client.post("/plan", json={"map_id": "moving_00"})
        assert got.status_code == 503 and got.json()["type"].endswith("planner_unavailable")
        assert wait_for(lambda: test_client.post(
            "/plan", json={"map_id": "moving_00"}).status_code == 200)


# ------------------------------------------------------------------- 8: slowloris
def test_slow_headers_are_cut_off_and_connections_are_capped(monkeypatch):
    import socket
    import threading

    import uvicorn

    from app.api import http_protocol
    from app.api.middleware import StrictHttpTools
    from tests.conftest import free_port

    monkeypatch.setattr(StrictHttpTools, "header_timeout_s", 1.0)
    monkeypatch.setattr(StrictHttpTools, "max_connections", 30)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(), host="127.0.0.1", port=port,
                                           log_level="warning", http=http_protocol()))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline
        time.sleep(0.02)
    sockets = []
    try:
        for _ in range(25):  # headers begun, never finished
            sock = socket.create_connection(("127.0.0.1", port), timeout=10)
            sock.sendall(b"GET /health HTTP/1.1\r\nHost: localhost\r\nX-Slow: ")
            sockets.append(sock)
        extra = [socket.create_connection(("127.0.0.1", port), timeout=10) for _ in range(10)]
        sockets += extra
        refused = [s.recv(200) for s in extra[-5:]]  # the 31st and later: 503 and closed
        assert all(answer.startswith(b"HTTP/1.1 503") for answer in refused), refused
        began = time.monotonic()
        for sock in sockets[:25]:
            assert sock.recv(100) == b""  # closed by the server, nothing answered
        assert time.monotonic() - began < 8
        assert raw_request(port, "GET /health HTTP/1.1\r\nHost: localhost\r\n"
                                 "Connection: close\r\n\r\n").startswith(b"HTTP/1.1 200")
    finally:
        for sock in sockets:
            sock.close()
        server.should_exit = True
        thread.join(timeout=10)


def test_mcdwa_serve_bounds_slow_headers_on_both_its_ports():
    """``mcdwa serve``: the API's port closes unfinished headers after --header-timeout
    (StrictHttpTools, as ``mcdwa api``); the viewer's port (viser's websockets server)
    after websockets' 10 s opening-handshake limit."""
    pytest.importorskip("viser")
    import socket
    import threading

    import httpx

    from app.serve import serve_all
    from tests.conftest import free_port

    api_port, viewer_port = free_port(), free_port()
    stop = threading.Event()
    thread = threading.Thread(target=serve_all, daemon=True, kwargs=dict(
        api_port=api_port, viewer_port=viewer_port, stop_event=stop, header_timeout_s=1.0,
        max_connections=100))
    thread.start()
    try:
        deadline = time.monotonic() + 60
        for port in (api_port, viewer_port):
            while True:
                try:
                    if httpx.get(f"http://127.0.0.1:{port}/", timeout=2).status_code < 500:
                        break
                except httpx.TransportError:
                    pass
                assert thread.is_alive() and time.monotonic() < deadline, "no server"
                time.sleep(0.2)
        closed_after = {}
        for name, port in (("api", api_port), ("viewer", viewer_port)):
            sock = socket.create_connection(("127.0.0.1", port), timeout=30)
            sock.sendall(b"GET / HTTP/1.1\r\nHost: localhost\r\nX-Slow: ")
            began = time.monotonic()
            try:
                assert sock.recv(100) == b""  # closed, nothing answered
            except ConnectionResetError:
                pass
            closed_after[name] = time.monotonic() - began
            sock.close()
        assert 0.9 < closed_after["api"] < 8, closed_after
        assert 9 < closed_after["viewer"] < 25, closed_after
    finally:
        stop.set()
        thread.join(timeout=20)


def test_mcdwa_api_takes_the_connection_limits(monkeypatch):
    import app.api
    from app.cli import main

    seen = {}
    monkeypatch.setattr(app.api, "serve", lambda **kwargs: seen.update(kwargs))
    assert main(["api", "--header-timeout", "3", "--max-connections", "50"]) == 0
    assert (seen["header_timeout_s"], seen["max_connections"]) == (3.0, 50)


def test_the_shipped_nginx_config_bounds_slow_clients(tmp_path):
    import shutil
    import socket
    import subprocess
    import threading
    from pathlib import Path

    import uvicorn

    from tests.conftest import free_port

    binary = shutil.which("nginx") or ("/usr/sbin/nginx" if os.path.exists("/usr/sbin/nginx")
                                       else None)
    if binary is None:
        pytest.skip("nginx is not installed (apt-get install nginx-light)")
    shipped = (Path(__file__).resolve().parents[1] / "deploy" / "nginx.conf").read_text()
    api_port, proxy_port = free_port(), free_port()
    assert "client_header_timeout 10s;" in shipped and "server 127.0.0.1:8000;" in shipped
    config = (shipped.replace("server 127.0.0.1:8000;", f"server 127.0.0.1:{api_port};")
              .replace("listen 127.0.0.1:8080;", f"listen 127.0.0.1:{proxy_port};")
              .replace("client_header_timeout 10s;", "client_header_timeout 2s;"))
    (tmp_path / "temp").mkdir()
    (tmp_path / "nginx.conf").write_text(config)
    server = uvicorn.Server(uvicorn.Config(create_app(allowed_hosts=["localhost"]),
                                           host="127.0.0.1", port=api_port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    proxy = subprocess.Popen([binary, "-p", str(tmp_path), "-c", str(tmp_path / "nginx.conf"),
                              "-g", "daemon off;"], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                answer = raw_request(proxy_port, "GET /health HTTP/1.1\r\nHost: localhost\r\n"
                                                 "Connection: close\r\n\r\n")
                if answer.startswith(b"HTTP/1.1 200"):
                    break
            except OSError:
                pass
            assert proxy.poll() is None, proxy.stderr.read().decode()
            assert time.monotonic() < deadline, "nginx or the API did not answer"
            time.sleep(0.1)
        refused = raw_request(proxy_port, "GET /health HTTP/1.1\r\nHost: evil.example\r\n"
                                          "Connection: close\r\n\r\n")
        assert refused.startswith(b"HTTP/1.1 400")  # the Host reaches the API's check
        slow = socket.create_connection(("127.0.0.1", proxy_port), timeout=15)
        slow.sendall(b"GET /health HTTP/1.1\r\nHost: localhost\r\nX-Slow: ")
        began = time.monotonic()
        try:
            answer = slow.recv(100)
        except ConnectionResetError:  # reset_timedout_connection on
            answer = b""
        slow.close()
        assert answer == b"" or answer.startswith(b"HTTP/1.1 408"), answer
        assert 1.0 < time.monotonic() - began < 10
    finally:
        proxy.terminate()
        proxy.wait(timeout=10)
        server.should_exit = True
        thread.join(timeout=10)


# --------------------------------------------- 6: sessions across worker processes
def stepped(clients: list, states: list, body: dict) -> list[dict]:
    """Create a session on ``clients[0]``, then step it through ``states``, the k-th step
    on ``clients[k % len(clients)]``; the answers (planning times left out)."""
    created = clients[0].post("/sessions", json=body)
    assert created.status_code == 201, created.text
    session = created.json()["id"]
    answers = []
    for index, state in enumerate(states):
        got = clients[index % len(clients)].post(f"/sessions/{session}/step",
                                                 json={"state": state})
        assert got.status_code == 200, got.text
        answers.append(got.json())
    info = clients[-1].get(f"/sessions/{session}").json()
    info["metrics"] = {k: v for k, v in info["metrics"].items()
                       if k not in ("mean_step_ms", "age_s", "idle_s")}
    return [*answers, info]


@pytest.mark.parametrize("backend", ["folder", "redis"])
def test_a_session_is_served_by_every_worker_the_same(backend, tmp_path):
    from app.api.store import DirectoryStore, RedisStore
    from tests.conftest import free_port

    process = None
    if backend == "redis":
        port = free_port()
        process = start_redis(port)

        def store():
            return RedisStore(f"redis://127.0.0.1:{port}/0")
    else:
        def store():
            return DirectoryStore(tmp_path / "maps")
    try:
        first = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        second = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        alone = TestClient(create_app(**TEST_TIME_LIMITS))
        assert first.app.state.sessions.shared and not alone.app.state.sessions.shared
        info = alone.get("/maps/moving_00").json()
        start = [*info["start"], 0.0, 0.0]
        plan = alone.post("/plan", json={"map_id": "moving_00"}).json()["path"]
        far = off_path_state(plan)
        states = [start, [start[0] + 0.05, start[1] + 0.03, start[2], 0.2, 0.1], far, far, start]
        body = {"map": square_map(100) | {"occupancy": alone.get(
            "/maps/moving_00", params={"include_grid": "true"}).json()["occupancy"],
            "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "start": info["start"],
            "goal": info["goal"]}, "planner": "mc-dwa", "params": {"v_max": 1.2}}
        shared = stepped([first, second], states, body)
        single = stepped([alone], states, body)
        assert [a["replanned"] for a in shared[:-1]] == [False, False, True, False, True]
        for got, expected in zip(shared, single, strict=True):
            got.pop("id", None), expected.pop("id", None)
            assert got == expected
        session = first.post("/sessions", json={"map_id": "moving_00"}).json()["id"]
        assert second.delete(f"/sessions/{session}").status_code == 204
        assert first.get(f"/sessions/{session}").status_code == 404
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=10)


def shared_store(backend: str, tmp_path) -> tuple:
    """(a function opening one more store on one shared backend, the redis-server process
    or None)."""
    from app.api.store import DirectoryStore, RedisStore
    from tests.conftest import free_port

    if backend == "redis":
        port = free_port()
        return (lambda: RedisStore(f"redis://127.0.0.1:{port}/0")), start_redis(port)
    return (lambda: DirectoryStore(tmp_path / "maps")), None


@pytest.mark.parametrize("backend", ["folder", "redis"])
def test_a_worker_steps_its_kept_session_as_one_read_from_the_store(backend, tmp_path):
    """Steps on the worker that committed the session last read its version alone (no
    field decoded); steps after another worker's read the fields; the answers are those
    of an in-process session, step for step, dwb's oscillation memory included."""
    store, process = shared_store(backend, tmp_path)
    try:
        first = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        second = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        alone = TestClient(create_app(**TEST_TIME_LIMITS))
        read: list[int] = []
        for client in (first, second):
            backend_of = client.app.state.sessions.backend
            load = backend_of.load

            def counted(*args, load=load):
                got = load(*args)
                read.append(len(got[1]) if got is not None else -1)
                return got
            backend_of.load = counted
        info = alone.get("/maps/moving_00").json()
        start = [*info["start"], 0.0, 0.0]
        states = [start, [start[0] + 0.05, start[1] + 0.02, start[2], 0.3, 0.2],
                  [start[0] + 0.1, start[1] + 0.03, start[2], 0.3, -0.2],
                  [start[0] + 0.15, start[1] + 0.05, start[2], 0.3, 0.2], start]
        body = {"map_id": "moving_00", "planner": "dwb"}
        order = [first, first, second, second, first]
        created = first.post("/sessions", json=body).json()
        answers = [order[k].post(f"/sessions/{created['id']}/step",
                                 json={"state": state}).json()
                   for k, state in enumerate(states)]
        # fields read: first kept the session at its creation, then after its step (none);
        # second kept none (all 5: rec, hist, obst, fixed, path), then its own (none);
        # first's copy is a version behind, its path the same (rec, hist, obst)
        assert read == [0, 0, 5, 0, 3]
        single = alone.post("/sessions", json=body).json()["id"]
        expected = [alone.post(f"/sessions/{single}/step", json={"state": s}).json()
                    for s in states]
        assert answers == expected
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=10)


@pytest.mark.parametrize("backend", ["folder", "redis"])
def test_a_step_on_a_version_another_worker_moved_on_is_a_409(backend, tmp_path):
    """A worker's step read version v; another worker committed v + 1 meanwhile: the
    first one's write is refused (409), and its next step reads the session again."""
    from app.api.errors import ApiError
    from app.api.models import SessionStepRequest
    from app.api.service import session_cycle

    store, process = shared_store(backend, tmp_path)
    try:
        first = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        second = TestClient(create_app(**TEST_TIME_LIMITS, store=store()))
        start = [*first.get("/maps/moving_00").json()["start"], 0.0, 0.0]
        session_id = first.post("/sessions", json={"map_id": "moving_00"}).json()["id"]
        sessions = first.app.state.sessions
        session = sessions.get(session_id)
        out = session_cycle(sessions, session, SessionStepRequest(state=start), commit=False)
        assert second.post(f"/sessions/{session_id}/step",
                           json={"state": start}).status_code == 200
        with pytest.raises(ApiError) as refused:
            sessions.commit(session, path_changed=out["replanned"])
        assert refused.value.status == 409
        again = first.post(f"/sessions/{session_id}/step", json={"state": start})
        assert again.status_code == 200
        assert first.get(f"/sessions/{session_id}").json()["metrics"]["steps"] == 2
    finally:
        if process is not None:
            process.terminate()
            process.wait(timeout=10)


def test_a_stored_session_keeps_controller_memory_by_planner_family():
    """The stored controller memory is {family: state}: a Controller's under "dwa", a
    controller with a ``family`` under its own; another family's entry is not restored."""
    from app.api.shared_sessions import controller_state, restore_controller
    from mcdwa.dwa.planners import make_planner

    assert list(controller_state(make_planner("dwb").controller())) == ["dwa"]

    class Warm:  # e.g. an MPPI controller's warm start
        family = "mppi"
        restored: list = []

        def state(self):
            return {"warm_start": [[0.5, 0.1]]}

        def restore(self, state):
            self.restored.append(state)

    warm = Warm()
    assert controller_state(warm) == {"mppi": {"warm_start": [[0.5, 0.1]]}}
    restore_controller(warm, {"dwa": {"oscillation": {"x": 1}}})
    assert warm.restored == []
    restore_controller(warm, {"mppi": {"warm_start": [[0.2, 0.0]]}})
    assert warm.restored == [{"warm_start": [[0.2, 0.0]]}]


@pytest.mark.parametrize("backend", ["folder", "redis"])
def test_with_two_workers_every_connection_reaches_the_session(backend, tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    import httpx

    from tests.conftest import free_port

    repo = Path(__file__).resolve().parents[1]
    redis_process, store = None, []
    if backend == "redis":
        redis_port = free_port()
        redis_process = start_redis(redis_port)
        store = ["--store", f"redis://127.0.0.1:{redis_port}/0"]
    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "app.cli", "api", "--port", str(port),
                                "--workers", "2", "--data-dir", str(tmp_path), *store],
                               cwd=repo, env={**os.environ, "PYTHONPATH": str(repo)})
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert process.poll() is None and time.monotonic() < deadline, "no server"
            time.sleep(0.1)
        for _ in range(30):  # the first path search starts the path process: retry a 503
            created = httpx.post(f"{url}/sessions", json={"map_id": "moving_00"}, timeout=60)
            if created.status_code != 503:
                break
            time.sleep(2)
        assert created.status_code == 201, created.text
        session, start = created.json()["id"], created.json()["path"][0]
        statuses = []
        for _ in range(12):  # a new connection each time: both workers are reached
            with httpx.Client(base_url=url, timeout=60) as client:
                statuses.append(client.post(f"/sessions/{session}/step", json={
                    "state": [*start, 0.0, 0.0, 0.0]}).status_code)
        assert statuses == [200] * 12
        assert httpx.get(f"{url}/sessions/{session}").json()["metrics"]["steps"] == 12
    finally:
        process.terminate()
        process.wait(timeout=20)
        if redis_process is not None:
            redis_process.terminate()
            redis_process.wait(timeout=10)


def test_a_parse_task_is_timed_from_its_start_not_from_its_queue():
    """Two bodies of 1 s each under a 1.6 s limit: the second waits for the first in this
    process (not in the child's queue), so neither is cut off and the child is not killed
    (which would also have cancelled the first)."""
    import asyncio

    from app.api.budget import ParsePool

    pool = ParsePool(time_limit_s=1.6)

    async def both():
        await pool.ready()
        return await asyncio.gather(pool.run(time.sleep, 1.0), pool.run(time.sleep, 1.0),
                                    return_exceptions=True)

    try:
        assert asyncio.run(both()) == [None, None]
        assert pool.restarts == 0
    finally:
        pool.shutdown()


def test_a_shared_session_step_is_one_thread_hop(monkeypatch, tmp_path):
    """Read, cycle and commit run in one worker-thread call; a re-plan adds the path's
    hop and the cycle's second one (the cycle thread never waits on the search)."""
    import anyio.to_thread

    import app.api.routers.sessions as session_routes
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
