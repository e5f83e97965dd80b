"""Params (robot, window, sampling, path use): Table I defaults, validated replace(), errors."""

import json
import math

import pytest

from mcdwa import make_planner
from mcdwa.dwa.params import MAX_CANDIDATES, ParameterError, Params, check_weight
from mcdwa.dwa.registry import TERMS, parameter_specs


def test_defaults_are_table_one():
    p = Params()
    # Table I: Δt 0.1 s, T 2.0 s, v 0..2 m/s, ω ±1.57 rad/s, a_v 0.4, a_ω 0.78, a_lat 1.0,
    # robot radius 0.4, safe margin 0.2
    assert p.dt == 0.1
    assert p.horizon == 2.0
    assert p.v_min == 0.0
    assert p.v_max == 2.0
    assert p.yaw_rate_min == -1.57
    assert p.yaw_rate_max == 1.57
    assert p.accel_max == 0.4
    assert p.yaw_accel_max == 0.78
    assert p.lateral_accel_max == 1.0
    assert p.robot_radius == 0.4
    assert p.safety_margin == 0.2
    # Eq. 6: λ1 = λ2 = 0.5 and Eq. 7: α = 0.5 are the defaults of the terms' own options
    heading, attraction = TERMS["dual_heading"], TERMS["goal_attraction"]
    # the literal readings: aim at the final goal, θ_final from the global path's last segment
    assert heading.default_options() == {"lambda_goal": 0.5, "lambda_path": 0.5,
                                         "goal_source": "final", "path_heading": "global_final"}
    assert attraction.default_options() == {"alpha": 0.5, "goal_source": "final"}


def test_steps_and_candidates_from_defaults():
    p = Params()
    assert p.steps == 20  # 2.0 s / 0.1 s
    assert p.candidates == 800  # 20 v samples x 40 yaw-rate samples


def test_replace_float_int_bool_choice():
    p = Params().replace(v_max="1.5", v_samples=7.0, use_lateral_limit="true",
                         braking_check="min_clearance", horizon=1.0)
    assert p.v_max == 1.5 and isinstance(p.v_max, float)  # string "1.5" -> 1.5
    assert p.v_samples == 7 and isinstance(p.v_samples, int)  # 7.0 is an integer value
    assert p.use_lateral_limit is True  # "true" -> True
    assert p.braking_check == "min_clearance"
    assert p.steps == 10  # 1.0 / 0.1
    assert p.candidates == 7 * 40


@pytest.mark.parametrize("text, expected", [("True", True), ("yes", True), ("on", True),
                                            ("1", True), ("false", False), ("OFF", False),
                                            ("0", False), ("no", False)])
def test_bool_strings(text, expected):
    assert Params().replace(predict_obstacles=text).predict_obstacles is expected


def test_bool_rejects_other_strings():
    with pytest.raises(ParameterError, match="use_lateral_limit"):
        Params().replace(use_lateral_limit="maybe")


def test_replace_does_not_mutate_original():
    base = Params()
    base.replace(v_max=1.0)
    assert base.v_max == 2.0


def test_unknown_parameter():
    with pytest.raises(ParameterError, match="unknown parameter 'speed'"):
        Params().replace(speed=1.0)


def test_params_hold_no_term_weights_or_options():
    # weights live in a planner's term list and options in their terms (the registry)
    for name in ("heading", "weights", "goal_alpha", "clearance_cap", "curvature_mode"):
        with pytest.raises(ParameterError, match=f"unknown parameter '{name}'"):
            Params().replace(**{name: 1.0})


@pytest.mark.parametrize("weight", [-0.1, 100.5, float("nan"), float("inf"), "heavy"])
def test_bad_weight(weight):
    with pytest.raises(ParameterError, match=r"heading .*\[0.0, 100.0\]"):
        check_weight("heading", weight)


@pytest.mark.parametrize("value", [10**400, -(10**400)])
def test_an_integer_too_large_for_a_float_is_a_parameter_error(value):
    # float(10**400) raises OverflowError; the message names the field and the range
    with pytest.raises(ParameterError, match=r"v_samples = -?1000.*\.\.\. is not a number in \[1"):
        Params().replace(v_samples=value)
    with pytest.raises(ParameterError, match=r"weight path_adherence = .* \[0.0, 100.0\]"):
        check_weight("path_adherence", value)


def test_out_of_range_message_names_field_and_range():
    with pytest.raises(ParameterError) as info:
        Params().replace(dt=5.0)
    message = str(info.value)
    assert "dt" in message and "[0.01, 1.0]" in message  # dt range from its metadata


def test_out_of_range_int_message():
    with pytest.raises(ParameterError, match=r"v_samples .*\[1, 200\]"):
        Params().replace(v_samples=201)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), "nan"])
def test_nan_and_inf_rejected(value):
    with pytest.raises(ParameterError, match="accel_max"):
        Params().replace(accel_max=value)


@pytest.mark.parametrize("value", [2.5, "3.5", float("nan"), True])
def test_int_field_rejects_non_integers(value):
    with pytest.raises(ParameterError, match="yaw_rate_samples"):
        Params().replace(yaw_rate_samples=value)


def test_float_field_rejects_bool_and_garbage():
    with pytest.raises(ParameterError, match="v_max"):
        Params().replace(v_max=True)
    with pytest.raises(ParameterError, match="v_max"):
        Params().replace(v_max="fast")


def test_choice_rejects_unknown_value():
    with pytest.raises(ParameterError, match="normalization.*minmax, sum, none"):
        Params().replace(normalization="zscore")


def test_v_min_above_v_max():
    with pytest.raises(ParameterError, match="v_min = 1.5 must be <= v_max = 1.0"):
        Params().replace(v_min=1.5, v_max=1.0)


def test_v_min_equal_v_max_is_allowed():
    p = Params().replace(v_min=1.0, v_max=1.0)
    assert (p.v_min, p.v_max) == (1.0, 1.0)


def test_horizon_dt_too_few_steps():
    # 0.5 s / 0.25 s = 2 steps < 3
    with pytest.raises(ParameterError, match="2 rollout steps"):
        Params().replace(horizon=0.5, dt=0.25)
    # 0.3 / 0.1 = 3 steps is the smallest allowed
    assert Params().replace(horizon=0.3).steps == 3


def test_too_many_steps():
    # 10 s / 0.01 s = 1000 > 200
    with pytest.raises(ParameterError, match="1000 rollout steps"):
        Params().replace(horizon=10.0, dt=0.01)


def test_too_many_candidates():
    # 200 * 101 = 20200 > 20000
    assert MAX_CANDIDATES == 20_000
    with pytest.raises(ParameterError, match="20200 candidates"):
        Params().replace(v_samples=200, yaw_rate_samples=101)
    assert Params().replace(v_samples=200, yaw_rate_samples=100).candidates == 20_000


def test_parameter_specs_numeric_fields_have_ranges_and_units():
    specs = parameter_specs()
    assert "weights" not in specs
    for name, spec in specs.items():
        assert spec["kind"] in {"float", "int", "bool", "choice"}, name
        assert spec["help"], name
        if spec["kind"] in {"float", "int"}:
            assert spec["min"] <= spec["default"] <= spec["max"], name
            assert "unit" in spec, name
        if spec["kind"] == "choice":
            assert spec["default"] in spec["choices"], name
    assert specs["dt"]["unit"] == "s"
    assert (specs["dt"]["min"], specs["dt"]["max"]) == (0.01, 1.0)
    assert specs["v_max"]["unit"] == "m/s"
    assert specs["yaw_rate_max"]["unit"] == "rad/s"
    assert specs["v_samples"]["kind"] == "int"
    assert specs["braking_check"]["choices"] == ("arc", "min_clearance")
    # term options are listed as <term>.<option>, with the term named
    alpha = specs["goal_attraction.alpha"]
    assert (alpha["default"], alpha["min"], alpha["max"], alpha["unit"]) == (0.5, 0.0, 5.0, "1/m")
    assert alpha["term"] == "goal_attraction" and alpha["group"] == "term"
    assert specs["curvature_variation.mode"]["choices"] == ("y_only", "rotation_invariant")


def test_to_dict_is_json():
    data = json.loads(json.dumps(Params().replace(v_max=1.25).to_dict()))
    assert data["v_max"] == 1.25
    assert data["dt"] == 0.1
    assert math.isclose(data["yaw_rate_max"], 1.57)
    assert "weights" not in data


def test_core_v2_path_parameters_became_term_options(tmp_path):
    # A preset file (or --set) of core v2 names goal_source / path_heading as parameters:
    # they set the option of every term of the planner that has it.
    old = tmp_path / "old-dwa.yaml"
    old.write_text("name: old-dwa\nparams: {goal_source: path_lookahead, v_max: 1.0}\n"
                   "terms:\n  - {term: heading, weight: 2.0}\n  - {term: velocity, weight: 0.2}\n")
    planner = make_planner(str(old))
    assert planner.options("heading")["goal_source"] == "path_lookahead"
    assert planner.params.v_max == 1.0
    assert make_planner("dwa").options("heading") == planner.options("heading")
    moved = make_planner("mc-dwa", goal_source="final", path_heading="local")
    assert moved.options("goal_attraction")["goal_source"] == "final"
    assert moved.options("dual_heading")["goal_source"] == "final"
    assert moved.options("dual_heading")["path_heading"] == "local"
    with pytest.raises(ParameterError, match="goal_source"):
        make_planner("mc-dwa", goal_source="sideways")
    # an entry's own option wins over the moved parameter
    both = tmp_path / "both.yaml"
    both.write_text("name: both\nparams: {goal_source: final}\nterms:\n"
                    "  - {term: heading, weight: 2.0, options: {goal_source: path_lookahead}}\n"
                    "  - {term: goal_distance, weight: 1.0}\n")
    planner = make_planner(str(both))
    assert planner.options("heading")["goal_source"] == "path_lookahead"
    assert planner.options("goal_distance")["goal_source"] == "final"
