"""Design spaces of a study: a grid, a list, or a Latin hypercube of design variables.

A design variable is a key of a scenario file, ``section.key`` (``front.bias``,
``drivetrain.torque_split``, ``joint.front_to_joint``, ``terrain.mu0``) or a top-level
key (``speed``); structural choices (``drivetrain.inter_unit``, ``rear.drive``) take
strings in grid and list designs. A point is a dict of key -> value; :func:`point_key`
names it independently of the order of its keys.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math

import numpy as np

__all__ = ["Design", "point_key", "apply_point", "DESIGN_KINDS", "MAX_POINTS"]

#: Most points of a design (a grid's are counted before any is made).
MAX_POINTS = 100_000

#: The kinds of design a study takes: a full grid, a list of points, a Latin hypercube.
DESIGN_KINDS = ("grid", "list", "lhs")


@dataclasses.dataclass(frozen=True)
class Design:
    """The design variables of a study and how they are sampled.

    Attributes
    ----------
    kind : {"grid", "list", "lhs"}
        ``grid``: every combination of the listed values; ``list``: the i-th values of
        every variable together (equal lengths); ``lhs``: a Latin hypercube of
        ``samples`` points in the box given by each variable's [min, max].
    variables : dict
        Key -> list of values (grid, list) or (min, max) (lhs).
    samples : int
        Points of a Latin hypercube.
    seed : int
        Seed of the Latin hypercube (the same seed gives the same points).
    """

    kind: str
    variables: dict
    samples: int = 10
    seed: int = 0

    def __post_init__(self):
        if self.kind not in DESIGN_KINDS:
            raise ValueError(f"kind = {self.kind!r}: allowed are {', '.join(DESIGN_KINDS)}")
        if not self.variables:
            raise ValueError("variables: the design is empty; give at least one variable")
        for key, vals in self.variables.items():
            if self.kind == "lhs":
                if len(vals) != 2 or not all(isinstance(v, (int, float)) for v in vals) \
                        or not np.all(np.isfinite(vals)) or not vals[0] < vals[1]:
                    raise ValueError(f"variables.{key}: a Latin hypercube needs [min, max] "
                                     "with finite min < max")
            elif not vals:
                raise ValueError(f"variables.{key}: no values")
        if self.kind == "list" and len({len(v) for v in self.variables.values()}) != 1:
            raise ValueError("variables: a list design needs the same number of values for "
                             "every variable")
        if self.kind == "lhs" and self.samples < 1:
            raise ValueError(f"samples = {self.samples} must be >= 1")
        if self.size > MAX_POINTS:
            raise ValueError(f"variables: the {self.kind} has {self.size:.4g} points, more "
                             f"than the limit of {MAX_POINTS}; use fewer values (or an lhs)")

    @property
    def size(self) -> int:
        """The number of design points (a grid's is the product of its value counts)."""
        if self.kind == "grid":
            return math.prod(len(v) for v in self.variables.values())
        if self.kind == "list":
            return len(next(iter(self.variables.values())))
        return self.samples

    def points(self) -> list[dict]:
        """The design points, in a fixed order."""
        keys = list(self.variables)
        if self.kind == "grid":
            return [dict(zip(keys, combo, strict=True))
                    for combo in itertools.product(*(self.variables[k] for k in keys))]
        if self.kind == "list":
            n = len(next(iter(self.variables.values())))
            return [{k: self.variables[k][i] for k in keys} for i in range(n)]
        rng = np.random.default_rng(self.seed)
        n = self.samples
        out: list[dict[str, float]] = [{} for _ in range(n)]
        for k in keys:
            lo, hi = self.variables[k]
            # one sample in each of n equal strata, strata shuffled per variable
            u = (rng.permutation(n) + rng.uniform(size=n)) / n
            for i in range(n):
                out[i][k] = float(lo + (hi - lo) * u[i])
        return out


def point_key(point: dict) -> str:
    """A short hash naming a design point (independent of the order of its keys)."""
    text = json.dumps(point, sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def apply_point(data: dict, point: dict) -> dict:
    """A copy of the scenario dict ``data`` with the point's keys set."""
    out = copy.deepcopy(data)
    for key, value in point.items():
        section, _, leaf = key.rpartition(".")
        if section:
            out.setdefault(section, {})[leaf] = value
        else:
            out[leaf] = value
    return out
