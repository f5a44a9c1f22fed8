"""``throwlab view``: a 3-D viewer in the browser (viser). :mod:`~throwlab.view.scene` turns a MuJoCo
model into scene nodes; :mod:`~throwlab.view.app` is the server, its controls and the throws it runs.
Importing this package is light; :class:`ThrowViewer` needs the ``view`` extra (viser)."""

from throwlab.view.cfg import ViewCfg

__all__ = ["ViewCfg"]
