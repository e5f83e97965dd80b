"""Benchmark statistics: Wilson and bootstrap intervals, paired McNemar, seeds and starts."""

from __future__ import annotations

import json
import math
import zlib

import numpy as np
import pytest
import test_bench
from test_bench import FAST, bench_argv, make_row, room

from mcdwa import GridMap, save_map_yaml
from mcdwa.cli import main, parse_seeds
from mcdwa.experiments.aggregate import (
    aggregate,
    bootstrap_mean_interval,
    paired_success,
    wilson_interval,
)
from mcdwa.experiments.bench import MapTask, run_map_task
from mcdwa.experiments.pairs import START_JITTER, perturbed_start
from mcdwa.experiments.sim import check_point

two_maps = test_bench.two_maps  # the fixture: two tiny rooms
Z_95 = 1.959963984540054  # the 97.5 % quantile of the standard normal


def wilson_by_formula(k: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """(p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


# ---------------------------------------------------------------- Wilson
def test_wilson_interval_of_7_of_10_is_the_formula():
    low, high = wilson_interval(7, 10)
    assert (low, high) == pytest.approx(wilson_by_formula(7, 10), abs=1e-12)
    # by hand: p = 0.7, z² / n = 0.38415, centre 0.64450, half 0.24771
    assert (low, high) == pytest.approx((0.3968, 0.8922), abs=1e-4)


def test_wilson_interval_edges():
    # 0 of n: the lower end is 0 and the upper z² / (n + z²)
    low, high = wilson_interval(0, 3)
    assert low == pytest.approx(0.0, abs=1e-12)
    assert high == pytest.approx(Z_95**2 / (3 + Z_95**2), rel=1e-12)
    low, high = wilson_interval(3, 3)
    assert (low, high) == pytest.approx((3 / (3 + Z_95**2), 1.0), rel=1e-12)
    assert wilson_interval(0, 0) is None


# ---------------------------------------------------------------- bootstrap
def test_bootstrap_interval_of_a_large_sample_is_close_to_the_normal_one():
    values = np.random.default_rng(7).normal(3.0, 2.0, 400)
    low, high = bootstrap_mean_interval(values)
    half = Z_95 * values.std(ddof=1) / math.sqrt(len(values))  # ≈ 0.196
    assert low == pytest.approx(values.mean() - half, abs=0.02)
    assert high == pytest.approx(values.mean() + half, abs=0.02)
    assert bootstrap_mean_interval(values) == (low, high)  # seeded: the same every time


def test_bootstrap_interval_degenerate_cases():
    assert bootstrap_mean_interval([]) is None
    assert bootstrap_mean_interval([2.5]) is None
    assert bootstrap_mean_interval([2.5, 2.5, 2.5]) == (2.5, 2.5)
    low, high = bootstrap_mean_interval([1.0, 3.0])
    assert 1.0 <= low <= 2.0 <= high <= 3.0  # a resampled mean of {1, 3} is 1, 2 or 3


# ---------------------------------------------------------------- McNemar
def discordant_rows(b: int, c: int, both: int = 2, neither: int = 1) -> list[dict]:
    """Maps m0.. where R and O reach the goal as asked: b only R, c only O, both, neither."""
    outcomes = [(True, False)] * b + [(False, True)] * c + [(True, True)] * both + [
        (False, False)] * neither
    rows = []
    for index, (ours, theirs) in enumerate(outcomes):
        rows.append(make_row(f"m{index}", "R", "goal" if ours else "collision"))
        rows.append(make_row(f"m{index}", "O", "goal" if theirs else "stuck"))
    return rows


def test_mcnemar_exact_p_for_1_against_6():
    rows = discordant_rows(1, 6)
    rows += [make_row("gap", "R", "goal"), make_row("gap", "O", "no_path")]  # not paired
    test = paired_success(rows, "R", "O")
    test.pop("difference")
    assert test == {"reference": "R", "n": 10, "both_success": 2, "reference_only": 1,
                    "other_only": 6, "both_fail": 1, "p_value": pytest.approx(0.125)}
    # two-sided binomial, 7 trials, p = 1/2: P(X <= 1) + P(X >= 6) = 2 (1 + 7) / 2^7
    assert test["p_value"] == pytest.approx(2 * (1 + 7) / 2**7, rel=1e-12)


def test_mcnemar_without_discordant_pairs_has_p_1():
    assert paired_success(discordant_rows(0, 0), "R", "O")["p_value"] == 1.0
    # 5 against 0: 2 / 2^5
    assert paired_success(discordant_rows(5, 0), "R", "O")["p_value"] == pytest.approx(2 / 32)


def test_paired_table_ii_is_the_mean_difference_over_the_episodes_both_solved():
    rows = [make_row("m0", "R", "goal", PL=10.0, TS=100), make_row("m0", "O", "goal", PL=13.0,
                                                                     TS=100),
            make_row("m1", "R", "goal", PL=20.0, TS=200), make_row("m1", "O", "goal", PL=21.0,
                                                                     TS=200),
            make_row("m2", "R", "goal", PL=5.0, TS=50), make_row("m2", "O", "stuck", PL=1.0,
                                                                   TS=100)]
    difference = paired_success(rows, "R", "O")["difference"]
    # m0 and m1 only: PL 13 - 10 and 21 - 20 -> mean 2; TS the same on both
    assert difference["n"] == 2
    assert difference["PL"] == pytest.approx(2.0) and difference["TS"] == 0.0
    low, high = difference["ci"]["PL"]
    assert 1.0 <= low <= 2.0 <= high <= 3.0
    assert difference["ci"]["TS"] == (0.0, 0.0)
    assert difference["MSD"] is None and difference["ci"]["MSD"] is None


def test_aggregate_carries_intervals_and_pairs_against_the_reference():
    rows = discordant_rows(1, 6) + [make_row(f"m{i}", "mc-dwa", "goal") for i in range(10)]
    table = aggregate(rows)
    assert table["mc-dwa"]["paired"] is None  # the default reference when it is in the run
    assert table["R"]["paired"]["reference"] == "mc-dwa"
    assert table["R"]["paired"]["reference_only"] == 7  # R fails on 6 + 1 maps
    # R reaches 3 of 10: collision 7 of 10
    assert table["R"]["success_ci"] == pytest.approx(wilson_by_formula(3, 10))
    assert table["R"]["collision_ci"] == pytest.approx(wilson_by_formula(7, 10))
    assert table["O"]["stuck_ci"] == pytest.approx(wilson_by_formula(2, 10))
    assert aggregate(rows, reference="R")["O"]["paired"]["other_only"] == 6
    with pytest.raises(ValueError, match="--reference 'X' is not in the run"):
        aggregate(rows, reference="X")


# ---------------------------------------------------------------- seeds and starts
def test_parse_seeds_names_the_allowed_range():
    for bad in ("0", "-1", "x", "1001", "1,1", "-1,2", "", "2.5"):
        with pytest.raises(ValueError, match=r"--seeds .*1\.\.1000"):
            parse_seeds(bad)
    assert parse_seeds("1000")[-1] == 999


def test_seed_0_keeps_the_start_and_others_move_it_reproducibly():
    grid = room("jitter")
    start = (2.0, 3.0, 0.5)
    assert perturbed_start(grid, start, 0, robot_radius=0.4, key="jitter/0") == start
    moved = [perturbed_start(grid, start, seed, robot_radius=0.4, key="jitter/0")
             for seed in range(1, 30)]
    assert len(set(moved)) == len(moved)  # every seed its own offset
    for point in moved:
        assert all(abs(p - s) <= j for p, s, j in zip(point, start, START_JITTER, strict=True))
        check_point(grid, point, "start", 0.4)
    assert moved[0] == perturbed_start(grid, start, 1, robot_radius=0.4, key="jitter/0")
    assert moved[0] != perturbed_start(grid, start, 1, robot_radius=0.4, key="jitter/1")


def test_a_start_next_to_a_wall_shrinks_its_offset_until_the_disc_is_free():
    grid = room("wall")
    start = (0.55, 3.0, 0.0)  # the frame's inner edge is at x = 0.1: 0.05 m to spare
    shrunk = 0
    for seed in range(1, 40):
        point = perturbed_start(grid, start, seed, robot_radius=0.4, key="wall/0")
        check_point(grid, point, "start", 0.4)
        full = np.random.default_rng([seed, zlib.crc32(b"wall/0")]).uniform(-1, 1, 3) * 0.1
        if point == start:  # every halving still overlapped the wall
            continue
        offset = np.subtract(point, start)
        # the drawn offset, halved k times
        assert any(np.allclose(offset, full * 0.5**k, atol=1e-12) for k in range(5))
        shrunk += not np.allclose(offset, full, atol=1e-12)
    assert shrunk > 0  # some offsets toward the wall needed halving


def test_a_start_that_only_fits_where_it_is_is_kept():
    blocked = np.ones((20, 20), dtype=bool)
    blocked[6:14, 6:14] = False  # a 0.8 m pocket: the 0.4 m disc fits only at its centre
    grid = GridMap.from_array(blocked, 0.1, name="pocket")
    start = (1.0, 1.0, 0.0)
    radius = float(grid.clearance_at(np.array([start[:2]]))[0])  # 0.4 up to rounding
    assert radius == pytest.approx(0.4)
    check_point(grid, start, "start", radius)
    for seed in range(1, 6):
        assert perturbed_start(grid, start, seed, robot_radius=radius, key="pocket/0") == start


def test_every_planner_of_a_seed_starts_at_the_same_perturbed_start(tmp_path):
    save_map_yaml(room("room_01", wall=False, goal=(6.5, 4.0)), tmp_path / "room_01.yaml")
    task = MapTask(0, str(tmp_path / "room_01.yaml"), ("dwa", "mc-dwa"), (0, 1, 2),
                   overrides=tuple(item.split("=") for item in FAST), max_steps=3)
    rows = run_map_task(task).rows
    starts = {}
    for row in rows:
        starts.setdefault(row["seed"], set()).add((row["start_x"], row["start_y"],
                                                   row["start_yaw"]))
    assert all(len(s) == 1 for s in starts.values())
    assert starts[0] == {(1.0, 3.0, 0.0)}
    assert len({next(iter(s)) for s in starts.values()}) == 3


# ---------------------------------------------------------------- CLI
def test_cli_summary_has_intervals_pairs_and_reference(two_maps, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(bench_argv(two_maps, out, "--reference", "dwa", "--json")) == 0
    table = json.loads(capsys.readouterr().out)
    assert table["dwa"]["paired"] is None
    assert table["mc-dwa"]["paired"]["reference"] == "dwa"
    assert table["mc-dwa"]["paired"]["n"] == 2
    assert table["mc-dwa"]["timeout_ci"] == pytest.approx(wilson_by_formula(2, 2))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reference"] == "dwa" and summary["settings"]["reference"] == "dwa"
    text = (out / "summary.md").read_text()
    assert "### Success paired with dwa" in text and "PC_eq12 (1/m)" in text
