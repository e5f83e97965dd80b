"""Module layout (issue 18): the split simulator keeps its old import path, the API and the
simulator share one position check, and the viewer's panel does not import the viewer."""

from __future__ import annotations

import ast
from pathlib import Path

import app.viewer
import mcdwa.checks
import mcdwa.experiments.episode
import mcdwa.experiments.sim as sim
import mcdwa.experiments.stepper


def test_the_old_sim_module_re_exports_the_split_ones():
    for module in (mcdwa.checks, mcdwa.experiments.episode, mcdwa.experiments.stepper):
        for name in sim.__all__:
            if name in vars(module) and getattr(getattr(module, name), "__module__", "") \
                    == module.__name__:
                assert getattr(sim, name) is getattr(module, name)
    assert sim.check_position is mcdwa.checks.check_position
    assert sim.Simulation is mcdwa.experiments.stepper.Simulation
    assert sim.Episode is mcdwa.experiments.episode.Episode


def test_api_and_simulator_share_the_position_check():
    from app.api import service

    assert service.check_position is mcdwa.checks.check_position
    assert mcdwa.experiments.stepper.check_point is mcdwa.checks.check_point


def test_the_panel_does_not_import_the_viewer():
    """gui.py <-> viewer.py was an import cycle (viewer.py builds the Gui)."""
    tree = ast.parse((Path(app.viewer.__file__).parent / "gui.py").read_text())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "viewer" not in imported and "app.viewer.viewer" not in imported
