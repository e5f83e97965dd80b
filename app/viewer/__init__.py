"""The 3D playground: a viser viewer drawing the planner core's decisions live.

- :mod:`app.viewer.state`: the playground model, one Simulation per robot (no viser);
- :mod:`app.viewer.colours`: a decision's candidate colours, segments and HTML (no viser);
- :mod:`app.viewer.settings`: the display settings the GUI writes and the viewer reads;
- :mod:`app.viewer.scene`: one draw function per scene layer;
- :mod:`app.viewer.gui`: the control panel;
- :mod:`app.viewer.lessons`: prepared failure cases for a class;
- :mod:`app.viewer.viewer`: the server, the simulation and draw threads.
"""

from .state import Playground

__all__ = ["Playground", "Viewer"]


def __getattr__(name: str):
    if name == "Viewer":  # imports viser only when the server is wanted
        from .viewer import Viewer

        return Viewer
    raise AttributeError(name)
