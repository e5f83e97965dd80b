"""Property-based fuzz of the OpenAPI schema (schemathesis): no request gets a 5xx.

Deterministic (``derandomize=True``) and small (a few dozen examples per
operation) so it stays well under a minute on two cores. Both schema-valid
and schema-violating bodies are generated (schemathesis's positive and
negative modes); every answer must be < 500, conform to the documented status
codes and, when it is a success, to the documented response schema.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import schemathesis
import uvicorn
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

import mcdwa
from app.api import create_app
from tests.conftest import TEST_TIME_LIMITS, free_port

APP = create_app(**TEST_TIME_LIMITS)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@schema.parametrize()
@settings(max_examples=30, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    response = case.call(timeout=600)  # /simulate may take ~10 s of CPU; a loaded machine more
    assert response.status_code < 500, (case.method, case.path, case.body, response.text)
    case.validate_response(response, checks=[not_a_server_error, status_code_conformance,
                                             content_type_conformance,
                                             response_schema_conformance])


# ------------------------------------------------ hypothesis: valid-looking /step bodies

SPECS = mcdwa.parameter_specs()


def _parameter_value(name: str, inside: bool) -> st.SearchStrategy:
    """A value inside a parameter's range (bounds included), or one just outside it."""
    spec = SPECS[name]
    if spec["kind"] == "bool":
        return st.booleans()
    if spec["kind"] == "choice":
        return st.sampled_from(spec["choices"]) if inside else st.just("bogus")
    lo, hi = spec["min"], spec["max"]
    if not inside:
        return st.sampled_from([lo - 1, hi + 1])
    if spec["kind"] == "int":
        return st.integers(lo, min(hi, 30))
    return st.floats(lo, hi, allow_nan=False)


@st.composite
def step_bodies(draw) -> dict:
    """/step bodies on a bundled map: mostly valid (so the planner runs), some values off."""
    names = draw(st.lists(st.sampled_from(sorted(SPECS)), max_size=4, unique=True))
    params = {name: draw(_parameter_value(name, draw(st.integers(0, 9)) > 0)) for name in names}
    if draw(st.booleans()):
        params[draw(st.sampled_from(sorted(mcdwa.TERMS)))] = draw(st.floats(-1, 120))
    if draw(st.integers(0, 4)) > 0:  # near the map's start, which is free
        position = draw(st.tuples(st.floats(2.9, 3.9), st.floats(5.5, 6.5)))
    else:
        position = draw(st.tuples(st.floats(-1, 41), st.floats(-1, 41)))
    state = [*position, draw(st.floats(-7, 7)), draw(st.floats(-3, 6)), draw(st.floats(-7, 7))]
    obstacles = draw(st.lists(st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(-2, 2),
                                        st.floats(-2, 2), st.floats(-0.5, 3)), max_size=3))
    history = draw(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), max_size=3))
    return {"map_id": "moving_00", "state": state, "goal": [34.15, 36.32],
            "path": [[3.37, 6.01], [34.15, 36.32]] if draw(st.booleans()) else None,
            "planner": draw(st.sampled_from(mcdwa.PLANNER_NAMES)), "params": params,
            "obstacles": [list(o) for o in obstacles], "history": [list(h) for h in history],
            "include_candidates": draw(st.booleans())}


@given(body=step_bodies())
@settings(max_examples=60, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))
def test_random_step_bodies_get_a_decision_or_a_named_4xx(body):
    with TestClient(APP) as client:
        response = client.post("/step", json=body)
    assert response.status_code in (200, 404, 422), (body, response.text)
    if response.status_code == 200:
        decision = response.json()
        assert all(math.isfinite(v) for v in decision["command"].values())
        assert 0 <= decision["admissible_count"] <= decision["candidate_count"]
    else:
        detail = response.json()["errors"]
        assert detail and all(item["msg"] for item in detail)
        assert detail[0]["loc"][0] == "body", detail
        assert all(isinstance(item["loc"], list) for item in detail)


# ------------------------------------- the schemathesis CLI, as docs/API.md says to run it

REPO = Path(__file__).resolve().parents[1]


def _case(label: str, positive: bool) -> SimpleNamespace:
    mode = SimpleNamespace(is_positive=positive)
    return SimpleNamespace(meta=SimpleNamespace(generation=SimpleNamespace(mode=mode)),
                           operation=SimpleNamespace(label=label))


def _answer(status: int, *kinds: str) -> SimpleNamespace:
    body = {"errors": [{"loc": ["body"], "msg": "m", "type": kind} for kind in kinds]}
    return SimpleNamespace(status_code=status, json=lambda: body)


def test_the_semantic_check_refuses_a_422_the_schema_could_have_prevented():
    from schemathesis.checks import CHECKS
    from schemathesis.core.hooks import load_from_path

    load_from_path(str(REPO / "tests" / "schemathesis_hooks.py"))  # as schemathesis.toml does
    check = CHECKS.get_one("semantic_rejections_only")

    check(None, _answer(422, "in_obstacle"), _case("POST /step", True))  # map-dependent: fine
    check(None, _answer(422, "float_type"), _case("POST /step", False))  # negative data: fine
    check(None, _answer(200), _case("POST /step", True))
    with pytest.raises(AssertionError, match="float_type"):
        check(None, _answer(422, "in_obstacle", "float_type"), _case("POST /step", True))
    with pytest.raises(AssertionError, match="parameter_error"):  # not for a session's step
        check(None, _answer(422, "parameter_error"), _case("POST /sessions/{session_id}/step",
                                                          True))
    with pytest.raises(AssertionError, match="in_obstacle"):  # no 422 expected on GET /maps
        check(None, _answer(422, "in_obstacle"), _case("GET /maps", True))


def test_schemathesis_cli_all_checks_and_the_stateful_phase_find_nothing():
    """The done-when of issue 12, small: ``schemathesis run --checks all`` with every phase
    against a real uvicorn, reading the repo's schemathesis.toml. A failure or a
    schema-mismatch warning makes it exit non-zero. (30 examples per operation, seeded:
    with 10, every generated /plan of one phase can miss the map, and schemathesis's
    "all valid data refused" heuristic fires; the map-dependent refusals are semantic.)"""
    port = free_port()
    config = uvicorn.Config(create_app(**TEST_TIME_LIMITS), host="127.0.0.1", port=port,
                            log_level="warning", lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        assert thread.is_alive(), "uvicorn exited during startup"
        time.sleep(0.01)
    command = [str(Path(sys.executable).with_name("schemathesis")), "run",
               f"http://127.0.0.1:{port}/openapi.json", "--checks", "all",
               "--phases", "examples,coverage,fuzzing,stateful", "--max-examples", "30",
               "--seed", "1", "--workers", "1", "--no-color",
               # Speed is the benchmarks' (benchmarks/api_latency.py), not this test's: the
               # server's own time limits bound a request, not schemathesis's 10 s defaults
               # (a 500-step /simulate on a busy machine took 24 s: a network error, or with
               # a longer timeout the response-time check that `--checks all` includes).
               "--request-timeout", str(TEST_TIME_LIMITS["simulate_time_limit_s"] + 60),
               "--max-response-time", str(TEST_TIME_LIMITS["simulate_time_limit_s"] + 60)]
    try:
        run = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=900)
    finally:
        server.should_exit = True
        thread.join(timeout=10)
    summary = run.stdout[run.stdout.find("SUMMARY"):]
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    assert "Configuration:" in run.stdout and "schemathesis.toml" in run.stdout
    assert "Failures:" not in summary and "Schema validation mismatch" not in run.stdout
    assert "Stateful" in summary and "Scenarios:" in run.stdout
