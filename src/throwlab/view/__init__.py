"""``throwlab view``: a 3-D viewer in the browser (viser). :mod:`~throwlab.view.scene` turns a MuJoCo
model into scene nodes; :mod:`~throwlab.view.take` a throw into frames, markers and a camera;
:mod:`~throwlab.view.player` plays them (pause, step, scrub); :mod:`~throwlab.view.flight` reads a
flight log beside its plan; :mod:`~throwlab.view.app` is the server, its modes and the throws it runs.
Importing this package is light; :class:`ThrowViewer` needs the ``view`` extra (viser)."""

from throwlab.view.cfg import ViewCfg

__all__ = ["ViewCfg"]
