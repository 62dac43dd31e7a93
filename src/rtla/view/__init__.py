"""The 3-D web viewer of rtla (``rtla view``, the ``view`` extra: viser).

A top layer, beside :mod:`rtla.cli` and :mod:`rtla.plots`: it uses the core, the core
never imports it. Importing this package does not import viser; only
:mod:`rtla.view.app`, :mod:`rtla.view.scene` and :mod:`rtla.view.babble` talk to a
viser server.

* :mod:`rtla.view.settings` -- :class:`ViewSettings`, every default of ``rtla view``;
* :mod:`rtla.view.poses` -- batched rigid transforms and quaternions;
* :mod:`rtla.view.urdf_visuals` -- a URDF's visual meshes, ``package://`` paths
  resolved offline;
* :mod:`rtla.view.body` -- what is drawn of an arm (URDF meshes or capsules) and how
  it moves with q;
* :mod:`rtla.view.session` -- the computations: predict, learn, refine, simulate,
  export;
* :mod:`rtla.view.scene`, :mod:`rtla.view.panels`, :mod:`rtla.view.player` -- the
  scene, the GUI and the playback thread;
* :mod:`rtla.view.app` -- :class:`~rtla.view.app.ReachViewer`, all of it together;
* :mod:`rtla.view.babble` -- a babbling store's goals and a model's error map;
* :mod:`rtla.view.headless` -- a headless Chromium that drives a running viewer
  through its page (tests, benchmark, screenshots);
* :mod:`rtla.view.wire` -- viser's websocket protocol without a browser.
"""

from __future__ import annotations

from rtla.view.settings import ViewSettings

__all__ = ["ViewSettings"]
