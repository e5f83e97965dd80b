"""The one parameter space: every key kind, checks, values, apply, and one unknown-key message
on every surface (CLI, REST, viewer state, tune, preset files, make_planner)."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.viewer.state import Playground
from mcdwa import ParameterError, PresetError, Term, make_planner
from mcdwa.cli import main
from mcdwa.dwa.presets import load_preset
from mcdwa.dwa.registry import Option, register_term, unregister_term
from mcdwa.dwa.space import (
    PARAMETERS,
    FieldKey,
    OptionKey,
    WeightKey,
    WeightsKey,
    unknown_key_message,
)
from mcdwa.experiments import tune
from tests.conftest import TEST_TIME_LIMITS

SMALL = {"v_samples": 5, "yaw_rate_samples": 9}  # K = 45


# ------------------------------------------------------------------ resolve
def test_resolve_every_kind_of_key():
    field = PARAMETERS.resolve("v_max")
    assert isinstance(field, FieldKey)
    assert (field.spec["min"], field.spec["max"], field.spec["unit"]) == (0.0, 5.0, "m/s")
    weight = PARAMETERS.resolve("path_adherence")
    assert isinstance(weight, WeightKey) and weight.term.key == "path_adherence"
    assert (weight.spec["min"], weight.spec["max"]) == (0.0, 100.0)
    option = PARAMETERS.resolve("goal_attraction.alpha")
    assert isinstance(option, OptionKey)
    assert (option.term.key, option.option.name, option.option.default) == (
        "goal_attraction", "alpha", 0.5)  # Eq. 7: α = 0.5
    assert option.spec["group"] == "term" and option.spec["term"] == "goal_attraction"
    assert isinstance(PARAMETERS.resolve("weights"), WeightsKey)


@pytest.mark.parametrize("key", ["v_mx", "clearence.cap", "clearance.radius", "weight",
                                 "nothing_like_it", ""])
def test_unknown_keys_raise_the_one_message(key):
    with pytest.raises(ParameterError) as caught:
        PARAMETERS.resolve(key)
    assert str(caught.value) == PARAMETERS.unknown_message(key)
    assert str(caught.value).startswith(f"unknown parameter {key!r}")


def test_unknown_key_message_lists_the_close_matches():
    assert "did you mean v_max" in PARAMETERS.unknown_message("v_mx")
    assert "did you mean clearance.cap" in PARAMETERS.unknown_message("clearence.cap")
    assert "did you mean weights" in PARAMETERS.unknown_message("weight")
    assert "did you mean" not in PARAMETERS.unknown_message("nothing_like_it")
    assert PARAMETERS.unknown_message("clearance.radius") == (
        "unknown parameter 'clearance.radius': term clearance has no option 'radius' "
        "(its options: cap, measure)")


def test_unknown_key_message_from_a_given_key_list():
    text = unknown_key_message("alpah", ["alpha", "beta"], {})
    assert text.startswith("unknown parameter 'alpah'; did you mean alpha? A key is ")


# ------------------------------------------------------------------ validate, get, apply
def test_validate_converts_and_checks_each_kind():
    assert PARAMETERS.validate("v_max", "1.5") == 1.5
    assert PARAMETERS.validate("v_samples", 7.0) == 7 and isinstance(
        PARAMETERS.validate("v_samples", 7.0), int)
    assert PARAMETERS.validate("use_lateral_limit", "yes") is True
    assert PARAMETERS.validate("heading", "2") == 2.0
    assert PARAMETERS.validate("goal_attraction.alpha", 0.8) == 0.8
    assert PARAMETERS.validate("weights", {"heading": 1, "velocity": "0.5"}) == {
        "heading": 1.0, "velocity": 0.5}
    with pytest.raises(ParameterError, match=r"v_max = 9 m/s is outside \[0.0, 5.0\]"):
        PARAMETERS.validate("v_max", 9)
    with pytest.raises(ParameterError, match=r"weight heading = 101 is outside \[0.0, 100.0\]"):
        PARAMETERS.validate("heading", 101)
    with pytest.raises(ParameterError, match="goal_attraction.alpha"):
        PARAMETERS.validate("goal_attraction.alpha", 7.0)
    with pytest.raises(ParameterError, match="weights: 'v_max' is not a score term key"):
        PARAMETERS.validate("weights", {"v_max": 1.0})
    with pytest.raises(ParameterError, match="weights must be a mapping"):
        PARAMETERS.validate("weights", 1.0)


def test_get_reads_fields_weights_options_and_the_weights_mapping():
    planner = make_planner("dwa")  # heading 2.0, clearance 0.2, velocity 0.2 (Fox)
    assert PARAMETERS.get(planner, "v_max") == 2.0
    assert PARAMETERS.get(planner, "heading") == planner.weights["heading"]
    assert PARAMETERS.get(planner, "energy") == 0.0  # unused term: weight 0
    assert PARAMETERS.get(planner, "goal_attraction.alpha") == 0.5  # unused: its default
    assert PARAMETERS.get(planner, "weights") == dict(planner.weights)
    assert planner.value("heading") == PARAMETERS.get(planner, "heading")  # delegates


def test_apply_routes_every_kind_and_validates_the_whole():
    planner = make_planner("dwa")
    changed = PARAMETERS.apply(planner, {"v_max": "1.2", "heading": 3,
                                         "goal_attraction.alpha": 0.8,
                                         "weights": {"velocity": 0.7}})
    assert changed.params.v_max == 1.2
    assert changed.weights["heading"] == 3.0 and changed.weights["velocity"] == 0.7
    assert changed.weights["goal_attraction"] == 0.0  # added by its option, weight 0
    assert changed.options("goal_attraction")["alpha"] == 0.8
    assert changed.name == planner.name and changed.weight_rule == planner.weight_rule
    assert planner.params.v_max == 2.0  # the original is unchanged
    with pytest.raises(ParameterError, match="v_min = 1.5 must be <= v_max = 1.0"):
        PARAMETERS.apply(planner, {"v_min": 1.5, "v_max": 1.0})
    assert planner.with_params(v_max=1.2).params == changed.params  # with_params delegates


def test_a_registered_term_resolves_with_no_edit():
    term = Term("space_probe", lambda rollouts, ctx: np.zeros(len(rollouts)),
                options=(Option("gain", 1.0, min=0.0, max=5.0, tunable=True),), source="user")
    register_term(term)
    try:
        assert isinstance(PARAMETERS.resolve("space_probe"), WeightKey)
        assert PARAMETERS.resolve("space_probe.gain").option.max == 5.0
        assert "space_probe.gain" in PARAMETERS.known_keys()
        planner = make_planner("dwa", **{"space_probe": 0.5, "space_probe.gain": 2.0})
        assert planner.weights["space_probe"] == 0.5
        assert PARAMETERS.get(planner, "space_probe.gain") == 2.0
    finally:
        unregister_term("space_probe")
    with pytest.raises(ParameterError, match="unknown parameter 'space_probe'"):
        PARAMETERS.resolve("space_probe")


def test_preset_params_take_fields_only(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("name: p\nparams: {heading: 1.0}\nterms:\n  - {term: heading}\n")
    with pytest.raises(PresetError, match="'heading' is a term weight or option"):
        load_preset(path)


# ------------------------------------------------------------------ one message everywhere
KEY = "v_mx"
MESSAGE = PARAMETERS.unknown_message(KEY)


def test_the_message_names_the_close_match():
    assert MESSAGE.startswith("unknown parameter 'v_mx'; did you mean v_max or v_min? A key ")


def test_same_message_from_make_planner():
    with pytest.raises(ParameterError) as caught:
        make_planner("dwa", **{KEY: 1})
    assert str(caught.value) == MESSAGE


def test_same_message_on_the_cli(capsys):
    assert main(["run", "--map", "dense_00", "--max-steps", "2", "--set", f"{KEY}=1"]) == 2
    assert capsys.readouterr().err.strip() == f"mcdwa run: error: {MESSAGE}"


def test_same_message_on_rest():
    with TestClient(create_app(**TEST_TIME_LIMITS)) as client:
        body = {"map_id": "moving_00", "state": [5.37, 7.41, 0.545, 0, 0],
                "params": {KEY: 1.0}}
        for route in ("/step", "/simulate", "/sessions"):
            if route != "/step":
                body = {"map_id": "moving_00", "params": {KEY: 1.0}}
            response = client.post(route, json=body)
            assert response.status_code == 422, route
            (detail,) = response.json()["errors"]
            assert detail["loc"] == ["body", "params", KEY]
            assert detail["msg"] == MESSAGE


def test_same_message_in_the_viewer_state():
    playground = Playground("moving_00", "mc-dwa", overrides=SMALL)
    with pytest.raises(ParameterError) as caught:
        playground.set_param(KEY, 1.0)
    assert str(caught.value) == MESSAGE
    with pytest.raises(ParameterError) as caught:
        playground.param_value(KEY)
    assert str(caught.value) == MESSAGE


def test_same_message_in_tune(tmp_path):
    path = tmp_path / "space.yaml"
    path.write_text(f"dimensions:\n  {KEY}: [0, 1]\n")
    with pytest.raises(tune.TuneError) as caught:
        tune.load_space(path, make_planner("dwa"))
    assert str(caught.value) == f"--space {path}: {MESSAGE}"


def test_same_message_in_a_preset_file(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(f"name: p\nparams: {{{KEY}: 1}}\nterms:\n  - {{term: heading}}\n")
    with pytest.raises(PresetError) as caught:
        load_preset(path)
    assert str(caught.value) == f"{path}: params: {MESSAGE}"


def test_rest_inline_preset_term_without_weight_takes_its_default_weight():
    with TestClient(create_app(**TEST_TIME_LIMITS)) as client:
        body = {"map_id": "moving_00", "state": [5.37, 7.41, 0.545, 0, 0], "params": SMALL,
                "planner": {"name": "x", "terms": [{"term": "heading"}]}}
        response = client.post("/step", json=body)
    assert response.status_code == 200, response.text
    assert response.json()["weights"] == {"heading": 2.0}  # heading's default weight
