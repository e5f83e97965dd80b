"""MPPI in the playground (issue 20): selectable like a DWA preset, its samples coloured by
softmax weight and by each critic, the optimal sequence drawn, its settings on sliders, and
a running simulation switched between families (DWA <-> MPPI) both ways."""

from __future__ import annotations

import numpy as np
import pytest

from app.viewer.colours import candidate_colors, colormap, quantities
from app.viewer.state import Playground
from tests.conftest import free_port

SMALL = {"v_samples": 5, "yaw_rate_samples": 9}


def test_switching_a_running_simulation_between_families():
    playground = Playground("dense_00", "mc-dwa", overrides=SMALL)
    playground.step()
    playground.set_planner("mppi-table-i")
    playground.set_param("batch_size", 100)
    assert playground.planner.family == "mppi" and playground.overrides == {"batch_size": 100}
    for _ in range(2):
        playground.step()
    decision = playground.decision
    assert decision.objective == "cost" and decision.rollouts.shape == (100, 57, 5)
    assert playground.steps == 3
    playground.set_param("temperature", 0.5)
    assert playground.planner.settings.temperature == 0.5
    playground.set_planner("dwa")  # and back: overrides of the other family are dropped
    playground.step()
    assert playground.decision.planner == "dwa" and playground.overrides == {}
    assert playground.steps == 4


def test_mppi_colours_by_softmax_and_by_each_critic():
    playground = Playground("dense_00", "mppi-table-i", overrides={"batch_size": 50})
    decision = playground.decision
    options = quantities(decision)
    assert options[:2] == ["softmax", "total"] and "mppi_path_align" in options
    assert "rejected_by" not in options  # no admissibility mask: the limits are costs
    by_weight = candidate_colors(decision, "softmax")
    heaviest = int(np.argmax(decision.softmax))
    np.testing.assert_array_equal(by_weight.colors[heaviest], colormap(1.0))  # log scale top
    by_cost = candidate_colors(decision, "total")
    cheapest = int(np.argmin(decision.total))
    np.testing.assert_array_equal(by_cost.colors[cheapest], colormap(1.0))  # lower is better
    assert "lower is better" in by_cost.legend
    for key in decision.term_keys:
        for kind in ("raw", "weighted"):
            assert candidate_colors(decision, key, kind).colors.shape == (50, 3)


@pytest.fixture
def viewer():
    pytest.importorskip("viser")
    from app.viewer.viewer import Viewer

    instance = Viewer(Playground("dense_00", "mc-dwa", overrides=SMALL), port=free_port(),
                      threads=False)
    yield instance
    instance.stop()


def test_the_viewer_selects_mppi_draws_it_and_switches_back(viewer):
    gui, playground = viewer.gui, viewer.playground
    assert "mppi" in gui.planner.options and "mppi-table-i" in gui.planner.options
    assert gui.mppi_controls["temperature"].disabled  # a DWA planner runs
    gui.planner.value = "mppi-table-i"  # as a browser's dropdown would
    assert playground.planner.family == "mppi" and gui.message.content == ""
    assert not gui.mppi_controls["temperature"].disabled
    gui.mppi_controls["batch_size"].value = 200
    gui.mppi_controls["gamma"].value = 0.0
    assert playground.planner.settings.batch_size == 200
    assert playground.planner.settings.gamma == 0.0
    assert "mppi_path_align" in gui.weight_controls
    gui.weight_controls["mppi_path_align"].value = 7.0
    assert playground.planner.weights["mppi_path_align"] == 7.0
    playground.step()
    viewer.draw()
    assert gui.color_by.options[:2] == ("softmax", "total")
    layers = viewer.layers.candidate_handles
    assert layers["/candidates/optimal"].visible
    np.testing.assert_allclose(layers["/candidates/optimal"].points[:, 0, :2],
                               playground.decision.optimal_trajectory[:-1, :2], rtol=1e-6)
    gui.color_by.value = "mppi_cost"
    viewer.draw()
    assert "mppi_cost" in gui.legend.content
    gui.planner.value = "mc-dwa"  # back to DWA while running
    playground.step()
    viewer.draw()
    assert playground.decision.planner == "mc-dwa" and not layers["/candidates/optimal"].visible


# ------------------------------------------------------------ Window, Explain, ghosts (issue 20)
def mppi_cycle(batch=60):
    playground = Playground("dense_00", "mppi-table-i", overrides={"batch_size": batch})
    for _ in range(3):  # a warm start that is not zero, a robot that moves
        playground.step()
    return playground, playground.decision


def test_the_window_figure_of_mppi_is_its_sample_cloud():
    from app.viewer.figures import (
        NOISE_RGB,
        cell_at,
        figure_axes,
        mppi_figure,
        velocity_space_figure,
    )

    playground, decision = mppi_cycle()
    params, state = playground.planner.params, decision.state
    coloring = candidate_colors(decision, "softmax")
    figure = velocity_space_figure(decision, params, state, stage=8, coloring=coloring)
    np.testing.assert_array_equal(figure, mppi_figure(decision, params, state, stage=8,
                                                      coloring=coloring))
    axes = figure_axes(decision, params, state)
    assert axes.limits == (params.yaw_rate_min, params.yaw_rate_max, params.v_min,
                           params.v_max)
    # zoomed: on the acceleration box, where every first control lies
    zoomed = figure_axes(decision, params, state, zoom=True)
    w_lo, w_hi, v_lo, v_hi = zoomed.limits
    window = decision.window
    assert w_lo <= window.yaw_rate_lo and window.yaw_rate_hi <= w_hi
    assert v_lo <= window.v_lo and window.v_hi <= v_hi
    assert velocity_space_figure(decision, params, state, stage=8, coloring=coloring,
                                 zoom=True).shape == figure.shape
    # a click on a dot names its sample (pin it); a click on empty space names none
    column, row = axes.pixel(decision.controls[7, 1], decision.controls[7, 0])
    picked = cell_at(decision, params, axes, float(column), float(row))
    np.testing.assert_array_equal(decision.controls[picked], decision.controls[7])
    assert cell_at(decision, params, axes, 1.0, 1.0) is None
    # the heaviest sample is drawn last: its dot has its colour at its first control
    heaviest = int(np.argmax(coloring.score))
    column, row = axes.pixel(decision.controls[heaviest, 1], decision.controls[heaviest, 0])
    x, y = int(np.rint(column)), int(np.rint(row))
    np.testing.assert_array_equal(figure[y, x], coloring.colors[heaviest])
    # stage 2, before the dots: the warm start's first control (the noise's centre) is a
    # filled diamond, and the 2-sigma ellipse passes through (w + 2 sigma_w, v)
    early = mppi_figure(decision, params, state, stage=2, coloring=coloring)
    warm = decision.warm_start[0]
    column, row = axes.pixel(warm[1], warm[0])
    x, y = int(np.rint(column)), int(np.rint(row))  # off the diagonals: the red cross of the
    diagonal = [early[y + d, x + e] for d in (-2, 2) for e in (-2, 2)]  # current (v, ω)
    assert any(np.array_equal(pixel, NOISE_RGB) for pixel in diagonal)
    sigma_v, sigma_w = decision.noise_std
    assert (sigma_v, sigma_w) == (playground.planner.settings.vx_std,
                                  playground.planner.settings.wz_std)
    column, row = axes.pixel(warm[1] + 2 * sigma_w, warm[0])
    patch = early[int(row) - 2:int(row) + 3, int(column) - 2:int(column) + 3]
    assert (patch == NOISE_RGB).all(axis=-1).any()
    # stage 2 draws no dots: fewer pixels differ from the empty axes than at stage 8
    empty = mppi_figure(decision, params, state, stage=1)
    assert (early != empty).any(axis=-1).sum() < (figure != empty).any(axis=-1).sum()


def test_the_window_caption_of_mppi_says_what_it_sampled():
    from app.viewer.colours import vspace_caption

    playground, decision = mppi_cycle()
    caption = vspace_caption(decision, 9, "softmax")
    s = playground.planner.settings
    assert "not a grid" in caption and f"σ_v {s.vx_std:.3g} m/s" in caption
    assert f"σ_ω {s.wz_std:.3g} rad/s" in caption
    window = decision.window
    assert f"v {window.v_lo:.2f} → {window.v_hi:.2f}" in caption
    assert f"{len(decision.controls)} sequences of {s.time_steps} controls" in caption


def test_effective_sample_size_by_hand():
    from app.viewer.frame import effective_sample_size

    assert effective_sample_size(np.array([0.5, 0.5])) == 2.0
    assert effective_sample_size(np.array([1.0, 0.0, 0.0])) == 1.0
    assert effective_sample_size(np.full(4, 0.25)) == 4.0
    assert effective_sample_size(np.array([0.8, 0.2])) == pytest.approx(1 / 0.68)


def test_explain_says_what_this_mppi_cycle_did():
    from app.viewer.frame import MPPI_EXPLAIN_STAGES, explain_colouring, explain_text
    from app.viewer.settings import ViewSettings

    playground, decision = mppi_cycle()
    params, settings = playground.planner.params, ViewSettings()
    texts = []
    for stage in range(1, 10):
        quantity, kind = explain_colouring(stage, decision, settings)
        coloring = candidate_colors(decision, quantity, kind)
        text = explain_text(stage, decision, params, decision.state, settings, coloring)
        assert text.startswith(f"**{stage}/9 — {MPPI_EXPLAIN_STAGES[stage - 1]}.**")
        assert "admissible" not in text and "normalised" not in text  # DWA's words
        texts.append(text)
    assert explain_colouring(5, decision, settings) == ("mppi_cost", "weighted")
    assert explain_colouring(8, decision, settings) == ("softmax", "weighted")
    s = playground.planner.settings
    assert f"σ_v = {s.vx_std:.3g} m/s" in texts[1]
    # stage 6: the critic of largest mean cost, found here from the costs themselves
    means = {key: float(np.mean(value)) for key, value in decision.weighted.items()}
    spreads = {key: float(np.std(value)) for key, value in decision.weighted.items()}
    assert f"Largest mean cost: `{max(means, key=means.get)}`" in texts[5]
    assert f"which is what moves the weights: `{max(spreads, key=spreads.get)}`" in texts[5]
    # stage 7: the cheapest sample
    assert f"#{int(np.argmin(decision.total))} with" in texts[6]
    # stage 8: the effective sample size 1 / sum w^2 and the temperature
    ess = 1.0 / float(np.sum(decision.softmax ** 2))
    assert f"is {ess:.1f} of {len(decision.controls)}" in texts[7]
    assert f"λ = {s.temperature:.3g}" in texts[7]
    assert int(np.argmax(decision.softmax)) == decision.best == int(np.argmin(decision.total))
    # stage 9: the command is the new sequence's first control
    assert f"v = {decision.sequence[0, 0]:.3f} m/s, ω = {decision.sequence[0, 1]:+.3f}" \
        in texts[8]


def test_ghosts_are_labelled_dwa_only(viewer):
    from app.viewer.gui import GHOSTS_LABEL
    from mcdwa.mppi.planner import MPPI_PRESETS

    gui = viewer.gui
    assert gui.ghosts_folder.label == GHOSTS_LABEL and "DWA presets only" in GHOSTS_LABEL
    assert not set(MPPI_PRESETS) & set(gui.compare)


def test_the_viewer_draws_mppis_window_and_explain(viewer):
    gui, playground = viewer.gui, viewer.playground
    gui.planner.value = "mppi-table-i"
    gui.mppi_controls["batch_size"].value = 100
    playground.step()
    viewer.draw()
    assert "not a grid" in gui.vspace_caption.content
    viewer.settings.explain_stage = 8
    viewer.draw()
    assert gui.explain_note.content.startswith("**8/9 — softmax.**")
    assert "effective sample size" in gui.explain_note.content


# ------------------------------------------------------------ pinning a sample (issue 20)
def table_rows(html: str, title: str) -> dict[str, list[str]]:
    """The rows (first cell -> the others) of the breakdown table headed ``title``."""
    import re

    part = html.split(f"<b>{title}</b>", 1)[1].split("</table>", 1)[0]
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", part):
        cells = [re.sub(r"<.*?>", "", c) for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row)]
        rows[cells[0]] = cells[1:]
    return rows


def test_pinning_an_mppi_sample_shows_its_per_critic_table():
    from app.viewer.colours import breakdown_table, raw_text

    # PathFollow at power 2, so the cost is (w · raw)^p and not w · raw
    playground = Playground("dense_00", "mppi-table-i",
                            overrides={"batch_size": 60, "mppi_path_follow.cost_power": 2})
    for _ in range(3):
        playground.step()
    decision = playground.decision
    pinned = 7 if decision.best != 7 else 8
    html = breakdown_table(decision, pinned=pinned)
    assert "norm" not in html and "contrib" not in html  # DWA's columns
    heaviest = int(np.argmax(decision.softmax))
    assert f"<b>heaviest</b> #{heaviest}:" in html and f"<b>pinned</b> #{pinned}:" in html
    rows = table_rows(html, "pinned")
    assert rows["critic"] == ["weight", "power", "raw", "cost", "Δ"]
    weights = playground.planner.weights
    powers = {use.term: use.options.get("cost_power", 1) for use in playground.planner.terms}
    assert powers["mppi_path_follow"] == 2 and decision.powers == powers
    critic_total = 0.0
    for key in decision.raw:
        raw = float(decision.raw[key][pinned])
        cost = (weights[key] * raw) ** powers[key]  # Nav2: (weight · term)^power
        critic_total += cost
        best_cost = (weights[key] * float(decision.raw[key][heaviest])) ** powers[key]
        assert rows[key][:4] == [f"{weights[key]:.3g}", str(powers[key]), raw_text(key, raw),
                                 raw_text(key, cost)], key
        assert float(rows[key][4]) == pytest.approx(cost - best_cost, rel=1e-3, abs=1e-9)
    # the control cost γ/σ² Σ_t (cv − u)·u per axis: cv the sample's clamped controls, u the
    # sequence it was sampled around (the warm start: one iteration per cycle)
    s = playground.planner.settings
    assert s.iteration_count == 1
    cv, u = decision.sequences[pinned], decision.warm_start
    control = s.gamma * (np.sum((cv[:, 0] - u[:, 0]) * u[:, 0]) / s.vx_std ** 2
                         + np.sum((cv[:, 1] - u[:, 1]) * u[:, 1]) / s.wz_std ** 2)
    assert float(rows["control cost"][3]) == pytest.approx(control, rel=1e-3, abs=1e-9)
    total = critic_total + control
    assert float(rows["total"][3]) == pytest.approx(total, rel=1e-3)
    # the softmax weight exp(−(c − min c)/λ) / Σ over every sample
    totals = np.sum([(weights[k] * decision.raw[k]) ** powers[k] for k in decision.raw],
                    axis=0) + decision.control_costs
    soft = np.exp(-(totals - totals.min()) / s.temperature)
    assert float(rows["softmax weight"][3]) == pytest.approx(soft[pinned] / soft.sum(),
                                                             rel=2e-3)
    # unpinned: the runner-up (the second-heaviest sample) is shown beside the heaviest
    assert f"<b>runner-up</b> #{int(np.argsort(-decision.softmax)[1])}:" in \
        breakdown_table(decision)


def test_the_viewer_pins_an_mppi_sample(viewer):
    gui, playground = viewer.gui, viewer.playground
    gui.planner.value = "mppi-table-i"
    gui.mppi_controls["batch_size"].value = 100
    playground.step()
    viewer.draw()
    viewer.pin(5 if playground.decision.best != 5 else 6)
    viewer.draw()
    assert f"<b>pinned</b> #{viewer.settings.pinned}:" in gui.breakdown.content
    assert "softmax weight" in gui.breakdown.content and "norm" not in gui.breakdown.content


def test_a_pinned_mppi_sample_keeps_its_index_and_says_new_cycles_are_new_samples(viewer):
    gui, playground = viewer.gui, viewer.playground
    gui.planner.value = "mppi-table-i"
    gui.mppi_controls["batch_size"].value = 100
    playground.step()
    viewer.draw()
    first = playground.steps  # the live cycle, executed by the next step
    pinned = 5 if playground.decision.best != 5 else 6
    viewer.pin(pinned)
    viewer.draw()
    assert viewer.frame().pin_note == ""  # the cycle it was pinned in
    playground.step()
    playground.step()
    frame = viewer.frame()  # a new cycle: fresh samples, the (v, ω) is nobody's any more
    assert viewer.settings.pinned == pinned and frame.pinned == pinned
    assert f"sample #{pinned}" in frame.pin_note and "new samples" in frame.pin_note
    viewer.draw()
    assert "new samples" in gui.breakdown.content
    viewer.freeze(first)  # back on the pinned cycle: the very sample, no note
    frame = viewer.frame()
    assert frame.pinned == pinned and frame.pin_note == ""
    # a smaller batch has no such sample: the pin is dropped, and says why
    gui.mppi_controls["batch_size"].value = 4
    viewer.freeze(None)
    playground.step()
    frame = viewer.frame()
    assert viewer.settings.pinned is None and frame.pinned is None
    assert "dropped" in frame.pin_note


def test_a_frozen_mppi_cycle_is_re_weighted_and_its_sensitivity_is_the_cheapest_sample(viewer):
    from mcdwa.dwa.rescore import rescore

    gui, playground = viewer.gui, viewer.playground
    gui.planner.value = "mppi-table-i"
    gui.mppi_controls["batch_size"].value = 100
    for _ in range(3):
        playground.step()
    viewer.freeze(1)
    frozen = playground.record(1).decision
    key = "mppi_path_align"
    playground.set_param(key, 0.5 * frozen.weights[key])  # 14 -> 7 (the slider: 0..20)
    frame = viewer.frame()
    decision = frame.decision
    # the same samples, each critic's cost (w · raw)^p plus the control cost, the cheapest
    # one marked and the command the softmax-weighted mean's, as the optimizer gives it
    assert decision.sequences is frozen.sequences
    expected = sum((playground.planner.weights[k] * frozen.raw[k]) ** frozen.powers[k]
                   for k in frozen.raw) + frozen.control_costs
    np.testing.assert_allclose(decision.total, expected)
    assert decision.best == int(np.argmin(expected))
    soft = np.exp(-(expected - expected.min()) / frozen.temperature)
    np.testing.assert_allclose(decision.softmax, soft / soft.sum())
    np.testing.assert_allclose(decision.command, decision.sequence[0])
    assert "cheapest sample" in frame.rescore_note and "command" in frame.rescore_note
    # the sensitivity of the re-weighted cycle: where the cheapest sample changes
    table = frame.sensitivity
    assert table and set(table) == set(frozen.term_keys)
    for name, row in table.items():
        entry = row["increase"] or row["decrease"]
        if entry is not None:
            assert isinstance(entry["delta"], float) and isinstance(entry["weight"], float)
            # just past the crossing (real samples cross close together)
            past = rescore(decision, {name: min(max(row["weight"] + 1.00001 * entry["delta"],
                                                    0.0), 100.0)})
            assert int(np.argmin(past.total)) == entry["candidate"] != decision.best
    viewer.draw()
    assert "cheapest sample" in gui.sensitivity.content
