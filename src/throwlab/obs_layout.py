"""Observation layouts: named slices of an observation vector (stdlib only).

Shared by the training env (:mod:`throwlab.tasks.throw.observations`), checkpoints, and the
deploy contract (:mod:`throwlab.deploy.contract`), which must not import torch.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class ObsTerm:
    """One named slice of an observation group."""

    name: str
    start: int
    stop: int
    scale: float
    noise: float
    """Half-width of the uniform noise added before scaling (0: none)."""
    unit: str


@dataclass(frozen=True)
class ObsLayout:
    """Ordered terms of one group; ``to_dict`` is what checkpoints and exports store."""

    group: str
    terms: tuple[ObsTerm, ...]

    @property
    def dim(self) -> int:
        return self.terms[-1].stop if self.terms else 0

    def term(self, name: str) -> ObsTerm:
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"observation group {self.group!r} has no term {name!r}")

    def to_dict(self) -> dict[str, Any]:
        return {"group": self.group, "dim": self.dim, "terms": [asdict(t) for t in self.terms]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ObsLayout:
        return cls(group=data["group"], terms=tuple(ObsTerm(**t) for t in data["terms"]))


def build_layout(group: str, spec: list[tuple[str, int, float, float, str]]) -> ObsLayout:
    """Layout from (name, dim, scale, noise, unit) rows, in order."""
    terms, start = [], 0
    for name, dim, scale, noise, unit in spec:
        terms.append(ObsTerm(name, start, start + dim, scale, noise, unit))
        start += dim
    return ObsLayout(group, tuple(terms))
