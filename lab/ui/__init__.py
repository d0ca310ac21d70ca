"""lab.ui — the Mapless Lab browser app (viser): live 3D view, world editing, training control,
live curves, checkpoint scrubbing. ``lab serve`` runs `serve`; `LabApp` builds the app on a given
viser server (what the tests use). Talks to training only through lab.server.
"""

from lab.ui.app import LabApp, serve

__all__ = ["LabApp", "serve"]
