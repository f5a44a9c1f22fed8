"""Task environments built on the :class:`~throwlab.sim.protocol.Simulator` protocol."""
