"""The shared map store (issue 12, defects 3 and 5): folder, Redis and memory backends,
byte bound, pagination, and a map posted to one uvicorn worker used from the others."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

import mcdwa
from app.api import create_app
from app.api.state import MapRegistry, content_id
from app.api.store import DirectoryStore, MemoryStore, RedisStore, decode_map, encode_map
from mcdwa.maps.bundled import bundled_maps
from mcdwa.maps.obstacles import MovingObstacle
from tests.conftest import free_port

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def redis_url():
    """A real redis-server (Debian's package) on a free port, without persistence."""
    binary = shutil.which("redis-server")
    if binary is None:
        pytest.skip("redis-server is not installed (apt-get install redis-server; .ci/run "
                    "installs it): the Redis store is not tested")
    port = free_port()
    process = subprocess.Popen([binary, "--port", str(port), "--bind", "127.0.0.1",
                                "--save", "", "--appendonly", "no"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import redis

    client = redis.Redis(port=port)
    deadline = time.monotonic() + 10
    while True:
        try:
            client.ping()
            break
        except redis.ConnectionError:
            assert process.poll() is None, "redis-server exited at start"
            assert time.monotonic() < deadline, "redis-server did not answer within 10 s"
            time.sleep(0.05)
    yield f"redis://127.0.0.1:{port}/0"
    process.terminate()
    process.wait(timeout=10)


@pytest.fixture(params=["memory", "directory", "redis"])
def make_store(request, tmp_path):
    def make(max_bytes: int = 10 ** 9):
        if request.param == "memory":
            return MemoryStore(max_bytes=max_bytes)
        if request.param == "directory":
            return DirectoryStore(tmp_path / f"maps-{max_bytes}", max_bytes=max_bytes)
        url = request.getfixturevalue("redis_url")
        import redis

        redis.Redis.from_url(url).flushdb()
        return RedisStore(url, max_bytes=max_bytes)
    return make


def small_maps(count: int) -> list[mcdwa.GridMap]:
    return [mcdwa.GridMap.from_array(np.zeros((10, 10), bool), 0.1 * (i + 1))
            for i in range(count)]


def test_a_stored_map_decodes_to_the_same_map(make_store):
    occupancy = np.zeros((6, 9), dtype=np.int16)
    occupancy[2, 3:6] = 100
    occupancy[4, 1] = -1
    grid = mcdwa.GridMap(occupancy=occupancy, resolution=0.25, origin=(1.0, -2.0, 0.5),
                         name="room", start=(1.5, -1.5, 0.3), goal=(2.5, -1.0),
                         moving_obstacles=(MovingObstacle((1.2, -1.8), (2.0, -1.8), 0.4, 0.2,
                                                          0.25),))
    store = make_store()
    map_id = content_id(grid)
    assert store.put(map_id, *encode_map(grid)) is True
    assert store.put(map_id, *encode_map(grid)) is False  # same content, same id
    back = decode_map(*store.get(map_id))
    assert np.array_equal(back.occupancy, occupancy)
    assert content_id(back) == map_id
    assert back.moving_obstacles == grid.moving_obstacles and back.name == "room"
    assert store.count() == 1 and store.get("sha256-0000000000000000") is None


def test_the_store_is_bounded_by_bytes_least_recently_used_first(make_store):
    grids = small_maps(3)
    ids = [content_id(g) for g in grids]
    sizes = [make_store(1).cost(*encode_map(g)) for g in grids]  # the folder's: disk use
    store = make_store(sizes[0] + sizes[2])  # room for two of the three
    store.put(ids[0], *encode_map(grids[0]))
    time.sleep(0.01)  # the folder store orders by modification time
    store.put(ids[1], *encode_map(grids[1]))
    time.sleep(0.01)
    assert store.get(ids[0]) is not None  # ids[1] is now the least recently used
    time.sleep(0.01)
    store.put(ids[2], *encode_map(grids[2]))
    assert store.get(ids[1]) is None
    assert store.get(ids[0]) is not None and store.get(ids[2]) is not None
    assert store.size_bytes() == sizes[0] + sizes[2]


def test_store_ids_page_in_order(make_store):
    store = make_store()
    ids = sorted(content_id(g) for g in small_maps(5))
    for grid in small_maps(5):
        store.put(content_id(grid), *encode_map(grid))
    assert store.ids_after("", 2) == ids[:2]
    assert store.ids_after(ids[1], 10) == ids[2:]


def test_get_maps_pages_bundled_maps_first_then_posted_ones(tmp_path):
    with TestClient(create_app(store=DirectoryStore(tmp_path))) as client:
        posted = sorted(client.post("/maps", json={"occupancy": g.occupancy.tolist(),
                                                   "resolution": g.resolution}).json()["id"]
                        for g in small_maps(3))
        seen, cursor, pages = [], "", 0
        while cursor is not None:
            page = client.get("/maps", params={"limit": 7, "cursor": cursor}).json()
            assert len(page["maps"]) <= 7
            seen += [m["id"] for m in page["maps"]]
            cursor, pages = page["next_cursor"], pages + 1
        assert seen == [*bundled_maps(), *posted]
        assert pages == -(-len(seen) // 7)  # ceil: the last page is the last non-empty one
        assert client.get("/maps", params={"cursor": "x:y"}).status_code == 422
        assert client.get("/maps", params={"limit": 0}).status_code == 422
        assert client.get("/health").json()["maps"] == len(bundled_maps()) + 3


def test_two_apps_on_one_folder_share_posted_maps(tmp_path):
    grid = small_maps(1)[0]
    first = TestClient(create_app(store=DirectoryStore(tmp_path)))
    second = TestClient(create_app(store=DirectoryStore(tmp_path)))
    body = {"occupancy": grid.occupancy.tolist(), "resolution": 0.1,
            "start": [0.25, 0.25, 0.0], "goal": [0.75, 0.75]}
    map_id = first.post("/maps", json=body).json()["id"]
    plan = second.post("/plan", json={"map_id": map_id, "robot_radius": 0.05})
    assert plan.status_code == 200, plan.text
    assert plan.json()["path"][-1] == [0.75, 0.75]


def test_the_redis_store_is_shared_between_registries(redis_url):
    import redis

    redis.Redis.from_url(redis_url).flushdb()
    grid = small_maps(1)[0]
    map_id = MapRegistry(None, store=RedisStore(redis_url)).add(grid, evictable=True)
    other = MapRegistry(None, store=RedisStore(redis_url))
    assert np.array_equal(other.get(map_id).occupancy, grid.occupancy)


@pytest.mark.parametrize("backend", ["folder", "redis"])
def test_with_two_uvicorn_workers_a_posted_map_works_on_every_connection(backend, tmp_path,
                                                                         request):
    port = free_port()
    store = ["--store", request.getfixturevalue("redis_url")] if backend == "redis" else []
    command = [sys.executable, "-m", "app.cli", "api", "--port", str(port), "--workers", "2",
               "--data-dir", str(tmp_path), *store]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(command, cwd=REPO, env=env)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{url}/health", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert process.poll() is None, "the server exited at start"
            assert time.monotonic() < deadline, "the server did not answer within 60 s"
            time.sleep(0.1)
        grid = small_maps(1)[0]
        body = {"occupancy": grid.occupancy.tolist(), "resolution": 0.1,
                "start": [0.25, 0.25, 0.0], "goal": [0.75, 0.75]}
        map_id = httpx.post(f"{url}/maps", json=body, timeout=30).json()["id"]
        statuses = set()
        for _ in range(12):  # a new connection each time: both workers are reached
            with httpx.Client(base_url=url, timeout=30) as client:
                statuses.add(client.post("/plan", json={"map_id": map_id,
                                                        "robot_radius": 0.05}).status_code)
        assert statuses == {200}
    finally:
        process.terminate()
        process.wait(timeout=20)


def test_a_folder_store_never_opens_a_path_a_client_names(tmp_path):
    store_dir = tmp_path / "maps"
    (tmp_path / "secret.meta.json").write_text('{"name": "secret"}')
    (tmp_path / "secret.cells").write_bytes(b"\0")
    with TestClient(create_app(store=DirectoryStore(store_dir))) as client:
        for map_id in ("../secret", "..%2Fsecret"):
            assert client.get(f"/maps/{map_id}").status_code == 404
            got = client.post("/plan", json={"map_id": "../secret"})
            assert got.status_code in (404, 422) and "secret\"" not in got.text
    assert DirectoryStore(store_dir).meta("../secret") is None
