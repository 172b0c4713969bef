"""The constraint blocks behind one interface (base.py): horizontal periodicity by nodal
collocation, sliding periodicity by the mortar method, the gauges, the rigid rings."""

from bpf.constraints.base import Block, Constraint, Instant

__all__ = ["Block", "Constraint", "Instant"]
