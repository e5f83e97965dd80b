"""The playground in a real browser: `mcdwa serve` + Debian's Chromium via Playwright.

Starts `mcdwa serve` on free ports with a small candidate grid (5 x 9 = 45,
software WebGL is slow), opens the viewer, waits for the scene nodes, types a
new weight into a slider's number box, checks the server's planner (GET
/scene, POST /step) and the page's "Why this one" table saw it, clicks the
ground and checks the goal moved there, and saves a screenshot
(``$MCDWA_ARTIFACTS/playground.png`` if set, else pytest's tmp dir).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from app.viewer.state import camera_pose
from mcdwa import load_map
from mcdwa.maps.bundled import resolve_map

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                 "--use-angle=swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
REPO = Path(__file__).resolve().parents[1]

if not Path(CHROMIUM).exists():
    pytest.skip(f"{CHROMIUM} is absent (apt-get install chromium); browser test skipped",
                allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api",
                               reason="playwright (PyPI) is not installed; browser test skipped")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def get_json(url: str) -> dict:
    with urllib.request.urlopen(url, timeout=5) as response:
        return json.load(response)


def post_json(url: str, body: dict) -> dict:
    request = urllib.request.Request(url, data=json.dumps(body).encode(),
                                     headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.load(response)


def wait_for(predicate, timeout: float, what: str):
    """Poll ``predicate`` until it returns a truthy value; fail naming ``what``."""
    deadline = time.monotonic() + timeout
    last_error = None
    while time.monotonic() < deadline:
        try:
            value = predicate()
            if value:
                return value
        except Exception as error:  # server not up yet, element not rendered yet
            last_error = error
        time.sleep(0.2)
    pytest.fail(f"timed out after {timeout} s waiting for {what} (last error: {last_error!r})")


@pytest.fixture(scope="module")
def served():
    viewer_port, api_port = free_port(), free_port()
    command = [sys.executable, "-m", "app.cli", "serve", "--viewer-port", str(viewer_port),
               "--api-port", str(api_port), "--map", "moving_00", "--planner", "mc-dwa",
               "--set", "v_samples=5", "--set", "yaw_rate_samples=9"]
    process = subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
    api = f"http://127.0.0.1:{api_port}"
    try:
        wait_for(lambda: get_json(f"{api}/scene"), 30, "GET /scene of `mcdwa serve`")
        yield f"http://127.0.0.1:{viewer_port}", api
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


NODES = ("/map/ground", "/map/blocks", "/path/main", "/robots/main", "/goal",
         "/candidates/all", "/candidates/chosen")

FIND_NUMBER_BOX = """(label) => {
    const tag = [...document.querySelectorAll('label')].find(l => l.textContent === label);
    if (!tag) return false;
    let row = tag;
    while (row && !row.querySelector('input:not([type=hidden])')) row = row.parentElement;
    const box = row && row.querySelector('input:not([type=hidden])');
    if (!box) return false;
    box.setAttribute('data-test-box', label);
    return true;
}"""

BREAKDOWN_WEIGHT = """(term) => {
    for (const row of document.querySelectorAll('tr')) {
        const cells = [...row.querySelectorAll('td')].map(c => c.textContent.trim());
        if (cells[0] === term) return cells[1];
    }
    return null;
}"""


def test_playground_in_chromium(served, tmp_path):
    viewer_url, api = served
    scene = get_json(f"{api}/scene")
    assert scene["params"] == {"v_samples": 5, "yaw_rate_samples": 9}
    old_goal, old_start = scene["goal"], scene["state"][:2]
    grid = load_map(resolve_map("moving_00"))

    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.goto(viewer_url)
            page.wait_for_function(
                "(names) => window.__viserMutable && names.every("
                "n => window.__viserMutable.nodeRefFromName[n] !== undefined)",
                arg=list(NODES), timeout=30_000)

            # A weight typed into the slider's number box reaches the server's planner.
            wait_for(lambda: page.evaluate(FIND_NUMBER_BOX, "path_adherence"), 15,
                     "the path_adherence slider")
            box = page.locator("[data-test-box=path_adherence]")
            box.fill("3.5")
            box.press("Enter")
            scene = wait_for(lambda: (s := get_json(f"{api}/scene"))["params"].get(
                "path_adherence") == 3.5 and s, 10, "/scene to report path_adherence = 3.5")
            step = post_json(f"{api}/step", scene)
            assert step["weights"]["path_adherence"] == 3.5
            assert step["best_breakdown"]["path_adherence"]["weight"] == 3.5
            # ... and the viewer's own next decision, shown in "Why this one", uses it.
            wait_for(lambda: page.evaluate(BREAKDOWN_WEIGHT, "path_adherence") == "3.5", 10,
                     "the breakdown table to show weight 3.5")

            # A click on the ground sets the goal: the canvas centre shows the camera's
            # look-at point, 3 m from the start towards the goal.
            wait_for(lambda: page.evaluate(
                "() => window.__viserPointer && window.__viserPointer.hasSceneClickFilter()"),
                10, "the scene click filter")
            page.mouse.click(700, 450)
            scene = wait_for(lambda: (s := get_json(f"{api}/scene"))["goal"] != old_goal and s,
                             10, "the goal to move after a click")
            goal = scene["goal"]
            expected = camera_pose(grid, grid.start, grid.goal, "robot")[1]
            assert np.hypot(goal[0] - expected[0], goal[1] - expected[1]) < 0.2, (goal, expected)

            # Shift-click moves the start instead (the robot restarts there; the goal stays).
            page.keyboard.down("Shift")
            page.mouse.click(700, 520)  # a little ahead of the start, on free ground
            page.keyboard.up("Shift")
            moved = wait_for(lambda: (s := get_json(f"{api}/scene"))["state"][:2] != old_start
                             and s, 10, "shift-click to move the start")
            assert moved["goal"] == goal and moved["history"] == []
            assert moved["state"][3:] == [0.0, 0.0]  # at rest at the new start
            scene = moved

            page.get_by_role("button", name="Step").click()
            # one cycle executed: its command joins the history (with path_adherence at 3.5
            # and only 5 x 9 candidates, standing still can be the best command)
            before = scene["history"]
            stepped = wait_for(lambda: (s := get_json(f"{api}/scene"))["history"] != before
                               and s, 10, "a single step to execute one cycle")
            assert len(stepped["history"]) == len(scene["history"]) + 1
            page.get_by_role("button", name="Play").click()  # run ~3 s for the screenshot
            time.sleep(3.0)
            page.get_by_role("button", name="Pause").click()
            time.sleep(1.0)  # let the last frame render
            shot = tmp_path / "playground.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10_000
            if os.environ.get("MCDWA_ARTIFACTS"):
                target = Path(os.environ["MCDWA_ARTIFACTS"])
                target.mkdir(parents=True, exist_ok=True)
                shutil.copy(shot, target / "playground.png")
        finally:
            browser.close()
