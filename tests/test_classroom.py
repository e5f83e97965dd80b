"""The classroom on one port (issue 23): a view per browser, a sandbox per browser, the
presenter lock, scenarios. Browsers are viser websocket clients
(:class:`benchmarks.classroom_load.ViserClient`: the page's protocol, every message
received, localStorage answered), so these run without Chromium; test_browser.py does
the same in real Chromium."""

from __future__ import annotations

import json
import threading
import time
from collections import OrderedDict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from app.viewer.classroom import LINK_KEY, PAGE_KEY, Classroom
from app.viewer.scenario import (
    ScenarioError,
    apply_scenario,
    parse_scenario,
    scenario_json,
    scenario_of,
)
from app.viewer.state import Playground
from benchmarks.classroom_load import ViserClient
from tests.conftest import free_port

SMALL = {"v_samples": 5, "yaw_rate_samples": 9}
TOKEN = "s3cret"


@pytest.fixture
def room():
    classroom = Classroom(Playground("moving_00", "mc-dwa", overrides=SMALL),
                          port=free_port(), presenter_token=TOKEN, grace_s=0.6)
    clients: list[ViserClient] = []

    def connect(storage=None) -> ViserClient:
        before = len(classroom.views)
        client = ViserClient(f"ws://127.0.0.1:{classroom.port}", storage).start()
        clients.append(client)
        client.wait_for(lambda: client.find("open my own sandbox")
                        or client.find("close my sandbox"))
        client.wait_for(lambda: len(classroom.views) > before)
        return client

    classroom.connect = connect
    yield classroom
    for client in clients:
        client.close()
    classroom.stop()


def wait(predicate, timeout: float = 10.0, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def open_sandbox(room: Classroom, client: ViserClient):
    before = set(room.sandboxes)
    client.click("open my own sandbox")
    client.wait_for(lambda: client.find("close my sandbox"))
    key = wait(lambda: set(room.sandboxes) - before, what="the new sandbox").pop()
    return room.sandboxes[key]


def test_two_students_get_their_own_sandboxes_on_one_port(room):
    anna, ben = room.connect(), room.connect()
    assert len(room.views) == 2 and not room.sandboxes
    box_a = open_sandbox(room, anna)
    box_b = open_sandbox(room, ben)
    assert box_a.playground is not box_b.playground is not room.playground
    assert anna.storage["mcdwa-sandbox"] == box_a.key != ben.storage["mcdwa-sandbox"]
    assert box_a.playground.planner.params.v_samples == 5  # a copy of the shared scenario
    anna.click("Play")
    wait(lambda: box_a.playground.steps >= 5, what="Anna's sandbox to play")
    assert box_b.playground.steps == 0 and room.playground.steps == 0
    # a bad value in Anna's panel is refused there only, naming the field
    anna.set_value("v_max", -3.0)
    wait(lambda: "v_max" in anna.text() and "⚠" in anna.text(), what="Anna's error")
    assert "⚠" not in ben.text()
    assert box_b.playground.planner.params.v_max == room.playground.planner.params.v_max
    # a second sandbox for the same browser is refused (here: it is in one already)
    assert anna.find("open my own sandbox") is None


def test_the_presenter_lock_refuses_a_students_reset(room):
    student, presenter = room.connect(), room.connect()
    room.playground.step()
    student.set_value("episode", "Reset")
    wait(lambda: "only the presenter can reset" in student.text(), what="the refusal")
    assert room.playground.steps == 1
    assert "only the presenter" not in presenter.text()  # refusals go to that panel only
    presenter.set_value("presenter token", "wrong")
    presenter.click("unlock the shared simulation")
    wait(lambda: "wrong token" in presenter.text(), what="the wrong token's refusal")
    presenter.set_value("presenter token", TOKEN)
    presenter.click("unlock the shared simulation")
    presenter.wait_for(lambda: presenter.find("push this scenario to every sandbox"))
    presenter.set_value("episode", "Reset")
    wait(lambda: room.playground.steps == 0, what="the presenter's reset")
    # the student watches it read-only: its panel follows the presenter's planner change
    presenter.set_value("planner", "dwa")
    wait(lambda: room.playground.planner_name == "dwa", what="the presenter's planner")
    wait(lambda: any(e["props"].get("label") == "planner" and e.get("value") == "dwa"
                     for e in list(student.gui.values())), what="the student's dropdown")


def test_a_closed_tab_frees_its_sandbox_after_the_grace_period(room):
    anna = room.connect()
    box = open_sandbox(room, anna)
    storage = anna.storage
    anna.close()
    wait(lambda: box.client_id is None, what="the disconnect")
    # a reload within the grace period gets the same sandbox back
    again = room.connect(storage)
    again.wait_for(lambda: again.find("close my sandbox"))
    assert room.sandboxes[box.key] is box and box.client_id is not None
    # a second tab of the same browser gets none while the first is open
    tab = room.connect(storage)
    tab.click("open my own sandbox")
    wait(lambda: "another tab" in tab.text(), what="the second tab's refusal")
    again.close()
    tab.close()
    wait(lambda: box.key not in room.sandboxes, timeout=5, what="the sandbox to be freed")
    assert box.driver.stopped and box.driver not in room.scheduler.drivers


def test_a_scenario_shared_by_code_and_pushed_to_every_sandbox(room):
    anna, ben, presenter = room.connect(), room.connect(), room.connect()
    box_a, box_b = open_sandbox(room, anna), open_sandbox(room, ben)
    anna.set_value("path_adherence", 4.5)
    wait(lambda: box_a.playground.param_value("path_adherence") == 4.5, what="the weight")
    anna.click("share as a code")
    code = wait(lambda: next((w for w in anna.text().replace("*", " ").split()
                              if len(w) == 5 and w in room.codes), None), what="the code")
    ben.set_value("scenario code", code.lower())  # typed in lower case
    ben.click("open the code")
    wait(lambda: box_b.playground.param_value("path_adherence") == 4.5, what="Ben's scenario")
    wait(lambda: f"Opened scenario **{code}**" in ben.text(), what="Ben's note")
    ben.set_value("scenario code", "ZZZZZ")
    ben.click("open the code")
    wait(lambda: "no scenario has the code" in ben.text(), what="an unknown code's refusal")
    # the presenter pushes the shared scenario to every sandbox
    presenter.set_value("presenter token", TOKEN)
    presenter.click("unlock the shared simulation")
    presenter.click("push this scenario to every sandbox")
    wait(lambda: box_a.playground.param_value("path_adherence")
         == room.playground.param_value("path_adherence") != 4.5, what="the push")
    wait(lambda: "pushed a scenario" in anna.text(), what="Anna told of the push")
    assert box_b.playground.param_value("path_adherence") != 4.5


def test_a_scenario_link_opens_it_in_a_sandbox_of_its_own(room):
    """The page's script copies ``?scenario=CODE`` into localStorage (LINK_JS; this client
    runs no JavaScript, so its storage holds the code as the script would leave it)."""
    anna = room.connect()
    box_a = open_sandbox(room, anna)
    anna.set_value("path_adherence", 4.5)
    wait(lambda: box_a.playground.param_value("path_adherence") == 4.5, what="the weight")
    anna.click("share as a code")
    code = wait(lambda: next((w for w in anna.text().replace("*", " ").split()
                              if len(w) == 5 and w in room.codes), None), what="the code")
    wait(lambda: f"{room.url}/?scenario={code}" in anna.text(), what="the link in the note")
    before = set(room.sandboxes)
    ben = room.connect({LINK_KEY: code.lower(), PAGE_KEY: room.url + "/"})
    ben.wait_for(lambda: f"Scenario **{code}** from its link" in ben.text())
    (key,) = set(room.sandboxes) - before
    assert room.sandboxes[key].playground.param_value("path_adherence") == 4.5
    assert room.playground.param_value("path_adherence") != 4.5  # not the shared one
    carl = room.connect({LINK_KEY: "ZZZZZ"})
    carl.wait_for(lambda: "Scenario link: scenario code: no scenario has the code" in
                  carl.text())
    assert "read-only" in carl.text()  # still the shared screen


def test_scenario_round_trip_and_errors_name_the_field():
    pg = Playground("door_00", "dwa", overrides=SMALL)
    pg.set_param("v_max", 0.7)
    pg.set_compare(["mc-dwa"])
    scenario = scenario_of(pg, cycle=12)
    other = Playground("moving_00", "mc-dwa")
    apply_scenario(other, parse_scenario(scenario_json(scenario)))
    assert (other.map_name, other.planner_name, other.compare) == ("door_00", "dwa",
                                                                   ("mc-dwa",))
    assert other.planner.params.v_max == 0.7 and other.steps == 12
    np.testing.assert_allclose(other.goal, pg.goal)
    # the same cycle as the original played to 12
    for _ in range(12):
        pg.step()
    np.testing.assert_allclose(other.main.state, pg.main.state)
    bad = dict(scenario, goal=[1.0, "x"])
    with pytest.raises(ScenarioError, match="goal: a list of 2"):
        parse_scenario(json.dumps(bad))
    with pytest.raises(ScenarioError, match="unknown field.*colour"):
        parse_scenario(json.dumps(dict(scenario, colour=1)))
    with pytest.raises(ScenarioError, match="not JSON"):
        parse_scenario(b"{nope")
    with pytest.raises(ScenarioError, match="params.v_max"):
        apply_scenario(other, parse_scenario(json.dumps(dict(scenario, params={"v_max": -1}))))
    with pytest.raises(ScenarioError, match="start:"):
        apply_scenario(other, parse_scenario(json.dumps(dict(scenario, start=[0.0, 0.0]))))


def test_the_navigator_travels_in_a_scenario_saved_loaded_and_coded():
    pg = Playground("dense_03", "ros-dwa", overrides=SMALL)
    pg.set_navigator("nav2")
    scenario = scenario_of(pg)
    assert scenario["navigator"] == "nav2"
    other = Playground("moving_00", "mc-dwa")
    apply_scenario(other, parse_scenario(scenario_json(scenario)))  # saved, loaded
    assert other.navigator == "nav2" and other.main.navigator.config.name == "nav2"
    classroom = Classroom.__new__(Classroom)  # the code table only, no server
    classroom.codes, classroom.lock = OrderedDict(), threading.RLock()
    code = classroom.share_code(SimpleNamespace(playground=pg))
    third = Playground("moving_00", "mc-dwa")
    apply_scenario(third, classroom.scenario_of_code(code.lower()))
    assert third.navigator == "nav2"
    # a scenario saved before the field existed opens without a navigator
    older = {k: v for k, v in scenario.items() if k != "navigator"}
    apply_scenario(other, parse_scenario(json.dumps(older)))
    assert other.navigator == "none" and other.main.navigator is None
    with pytest.raises(ScenarioError, match="navigator: unknown navigator 'ros'"):
        parse_scenario(json.dumps(dict(scenario, navigator="ros")))


def test_a_rest_session_starts_from_a_scenario_file_or_code():
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient

    from app.api import create_app
    from tests.conftest import TEST_TIME_LIMITS

    pg = Playground("lesson_door", "dwa", overrides={"v_max": 1.2})
    pg.set_navigator("nav2")
    pg.set_start(6.0, 21.0, 0.3)
    scenario = scenario_of(pg)
    app = create_app(**TEST_TIME_LIMITS)
    with TestClient(app) as client:
        made = client.post("/sessions", json={"scenario": scenario})
        assert made.status_code == 201, made.text
        info = made.json()
        assert (info["map_id"], info["planner"], info["navigator"]) == ("lesson_door", "dwa",
                                                                        "nav2")
        assert info["path"][0] == pytest.approx([6.0, 21.0], abs=0.05)  # the scenario's start
        assert info["goal"] == pytest.approx(pg.goal.tolist())
        session = app.state.sessions.get(info["id"])
        assert session.planner.params.v_max == 1.2  # its parameters
        # the body's own fields win over the scenario's
        own = client.post("/sessions", json={"scenario": scenario, "navigator": "none",
                                             "params": {"v_max": 0.8}}).json()
        assert own["navigator"] == "none"
        assert app.state.sessions.get(own["id"]).planner.params.v_max == 0.8
        bad = client.post("/sessions", json={"scenario": dict(scenario, goal=[1.0])})
        assert bad.status_code == 422 and "scenario: goal" in bad.text
        # a code needs the playground of mcdwa serve
        alone = client.post("/sessions", json={"scenario_code": "ABCDE"})
        assert alone.status_code == 422 and "no_playground" in alone.text
        classroom = Classroom.__new__(Classroom)  # the code table only, no server
        classroom.codes, classroom.lock = OrderedDict(), threading.RLock()
        code = classroom.share_code(SimpleNamespace(playground=pg))
        app.state.scenario_codes = classroom.scenario_of_code  # what mcdwa serve sets
        coded = client.post("/sessions", json={"scenario_code": code})
        assert coded.status_code == 201, coded.text
        assert (coded.json()["planner"], coded.json()["navigator"]) == ("dwa", "nav2")
        unknown = client.post("/sessions", json={"scenario_code": "ZZZZZ"})
        assert unknown.status_code == 404 and "no scenario has the code" in unknown.text
        both = client.post("/sessions", json={"scenario_code": code, "scenario": scenario})
        assert both.status_code == 422


def test_a_sandbox_keeps_its_history_compact_and_the_same():
    """Sandboxes keep the kept cycles' rollouts as float32 (what held most of a sandbox's
    memory); the scores, re-scores, time plots and resumed episodes do not change."""
    from mcdwa.dwa.rescore import rescore

    full = Playground("moving_00", "mc-dwa", overrides=SMALL)
    compact = Playground("moving_00", "mc-dwa", overrides=SMALL, compact_history=True)
    for _ in range(15):
        full.step()
        compact.step()
    kept, whole = compact.record(10).decision, full.record(10).decision
    assert kept.rollouts.dtype == np.float32 and whole.rollouts.dtype == np.float64
    assert kept.rollouts.nbytes * 2 == whole.rollouts.nbytes
    np.testing.assert_allclose(kept.rollouts, whole.rollouts, rtol=1e-6, atol=1e-5)
    assert compact.series == full.series
    weights = {key: 2.0 * value for key, value in whole.weights.items()}
    assert rescore(kept, weights).best == rescore(whole, weights).best
    np.testing.assert_array_equal(rescore(kept, weights).total, rescore(whole, weights).total)
    compact.resume_from(10)
    full.resume_from(10)
    for _ in range(5):
        full.step()
        compact.step()
    np.testing.assert_array_equal(compact.main.state, full.main.state)


def test_serve_limits_malloc_arenas_unless_the_environment_says(monkeypatch):
    from app.serve import limit_malloc_arenas

    monkeypatch.setenv("MALLOC_ARENA_MAX", "4")
    assert limit_malloc_arenas() is False  # the user's setting stands
    monkeypatch.delenv("MALLOC_ARENA_MAX")
    assert limit_malloc_arenas(8) is (Path("/lib/x86_64-linux-gnu/libc.so.6").exists()
                                      or Path("/usr/lib/x86_64-linux-gnu/libc.so.6").exists())


def test_one_scheduler_steps_each_playing_sandbox_at_its_own_speed():
    """The classroom's one simulation thread (Scheduler.run_pass, called here at chosen
    times): a driver at speed 1 steps every Δt, one at speed 0.5 every 2 Δt, a paused one
    never, a stopped (closed) one is dropped."""
    from app.viewer.viewer import Driver, Scheduler

    scheduler = Scheduler(threads=False)
    fast, slow, paused, closed = (
        Driver(Playground("moving_00", "mc-dwa", overrides=SMALL), scheduler=scheduler)
        for _ in range(4))
    dt = fast.playground.planner.params.dt
    assert slow.playground.planner.params.dt == dt
    fast.playing = slow.playing = closed.playing = True
    slow.speed = 0.5
    closed.stop()
    assert scheduler.drivers == [fast, slow, paused]
    steps = []
    for k in range(6):  # passes at 0, Δt, ..., 5 Δt (a hair after, against rounding)
        earliest = scheduler.run_pass(k * dt + 1e-9)
        steps.append((fast.cycles, slow.cycles, paused.cycles, closed.cycles))
        assert earliest == pytest.approx((k + 1) * dt)  # the fast one is due next
    assert steps == [(1, 1, 0, 0), (2, 1, 0, 0), (3, 2, 0, 0), (4, 2, 0, 0), (5, 3, 0, 0),
                     (6, 3, 0, 0)]
    assert (fast.playground.steps, slow.playground.steps, paused.playground.steps) == (6, 3, 0)
    fast.playing = slow.playing = False  # paused: nothing is due, nothing steps
    assert scheduler.run_pass(6 * dt + 1e-9) is None
    assert (fast.cycles, slow.cycles) == (6, 3)


def test_one_drawer_draws_each_view_when_it_has_something_new_and_is_due():
    """The classroom's one draw thread (Drawer.run_pass): a view is drawn when its
    playground moved or a redraw was asked for, not before its next frame is due; a
    stopped view is dropped."""
    from app.viewer.viewer import Drawer, Viewer

    drawer = Drawer(threads=False)
    views = [Viewer(Playground("moving_00", "mc-dwa", overrides=SMALL), port=free_port(),
                    threads=False, drawer=drawer) for _ in range(2)]
    try:
        first, second = views
        assert drawer.views == views
        drawer.run_pass()  # whatever the new views asked for
        drawn = [view.frames_drawn for view in views]
        for view in views:
            view.next_frame_at = 0.0  # both due
        first.playground.step()  # only the first one's simulation moved
        drawer.run_pass()
        assert [v.frames_drawn - d for v, d in zip(views, drawn, strict=True)] == [1, 0]
        first.playground.step()
        first.next_frame_at = float("inf")  # moved, but its next frame is not due
        second.request_redraw()  # asked for
        drawer.run_pass()
        assert [v.frames_drawn - d for v, d in zip(views, drawn, strict=True)] == [1, 1]
        second.stop()
        assert drawer.views == [first]
    finally:
        for view in views:
            view.stop()
