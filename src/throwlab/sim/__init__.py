"""Physics backends behind the :class:`~throwlab.sim.protocol.Simulator` protocol."""

from throwlab.sim.protocol import SimState, Simulator

__all__ = ["SimState", "Simulator"]
