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
