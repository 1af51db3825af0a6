"""Monte Carlo samples of uncertain terrain and vehicle parameters.

Each uncertain quantity is a *factor* on its nominal value (the scenario's), so a
distribution reads the same for any preset:

- ``{ normal = sd }``: factor ~ N(1, sd), clipped to 1 +- 3 sd and to at least 0.05;
- ``{ uniform = [low, high] }``: factor ~ U(low, high).

Keys are scenario keys (``terrain.mu0``, ``front.mass``, ``joint.height``, ...),
``speed`` (the mean track speed), and the groups ``mass`` and ``cg_height`` (one factor
for that value of every unit of the vehicle, however many units it has). The samples
come from ``numpy.random.default_rng(seed)``, one variable after the other in the order
given, so a seed always gives the same samples.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

__all__ = ["MonteCarlo", "GROUPS"]

#: Keys that stand for one factor on a key of every unit table (group -> the key in each
#: unit's table): ``mass`` sets ``front.mass``, ``middle.mass``, ``rear.mass``, ... of the
#: units the vehicle has.
GROUPS = {"mass": "mass", "cg_height": "cg_height"}


@dataclasses.dataclass(frozen=True)
class MonteCarlo:
    """A Monte Carlo design over factors on nominal values.

    Attributes
    ----------
    variables : dict
        Key -> ``{"normal": sd}`` or ``{"uniform": [low, high]}`` (see module docstring).
    samples : int
        Number of samples.
    seed : int
        Seed of numpy's default generator.
    """

    variables: dict
    samples: int
    seed: int = 0

    def __post_init__(self):
        if not 1 <= self.samples <= 100_000:
            raise ValueError(f"samples = {self.samples}: must lie in [1, 100000]")
        if not self.variables:
            raise ValueError("vary: give at least one uncertain variable")
        for key, dist in self.variables.items():
            if not isinstance(dist, dict) or len(dist) != 1:
                raise ValueError(f"vary.{key}: give one of {{ normal = sd }} or "
                                 "{ uniform = [low, high] }")
            (kind, val), = dist.items()
            if kind == "normal":
                if not (isinstance(val, (int, float)) and math.isfinite(val) and
                        0 < val <= 0.3):
                    raise ValueError(f"vary.{key}.normal: the factor's standard deviation "
                                     f"must lie in (0, 0.3], got {val!r}")
            elif kind == "uniform":
                ok = (isinstance(val, (list, tuple)) and len(val) == 2 and
                      all(isinstance(v, (int, float)) and math.isfinite(v) for v in val))
                if not ok or not 0.05 <= val[0] < val[1] <= 5.0:
                    raise ValueError(f"vary.{key}.uniform: [low, high] factors with "
                                     f"0.05 <= low < high <= 5, got {val!r}")
            else:
                raise ValueError(f"vary.{key}: unknown distribution {kind!r} (allowed: "
                                 "normal, uniform)")

    def factors(self) -> list[dict]:
        """The sampled factors, one dict (key -> factor) per sample."""
        rng = np.random.default_rng(self.seed)
        cols = {}
        for key, dist in self.variables.items():
            (kind, val), = dist.items()
            if kind == "normal":
                f = 1.0 + val * rng.standard_normal(self.samples)
                cols[key] = np.maximum(np.clip(f, 1 - 3 * val, 1 + 3 * val), 0.05)
            else:
                cols[key] = rng.uniform(val[0], val[1], self.samples)
        return [{k: float(c[i]) for k, c in cols.items()} for i in range(self.samples)]

    def points(self, nominal: Callable[[str], float | None],
               units: tuple[str, ...]) -> list[dict]:
        """Sampled values: scenario key -> value, from ``nominal(key) -> value``.

        Parameters
        ----------
        nominal : callable
            Scenario key -> its nominal value (SI units), or None where the vehicle has
            no such key.
        units : tuple of str
            The vehicle's unit tables (``Vehicle.units``): a group (:data:`GROUPS`) sets
            its key in each of them that ``nominal`` knows, with the group's one factor.
        """
        out = []
        for fac in self.factors():
            pt = {}
            for key, f in fac.items():
                keys = ((f"{u}.{GROUPS[key]}" for u in units) if key in GROUPS else (key,))
                for k in keys:
                    v = nominal(k)
                    if v is not None:
                        pt[k] = float(v) * f
            out.append(pt)
        return out
