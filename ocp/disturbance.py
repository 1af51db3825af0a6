"""What the ground and the sensors do to a vehicle that its controller did not plan for.

A :class:`Disturbance` acts on the plant of the sampled-data loop (:func:`ocp.drive.drive`),
never on the controller's model:

- **terrain patches** (:class:`Patch`): pieces of the path, in the front CG's arc
  length, where scenario keys take other values (``terrain.mu0``, soil keys such as
  ``terrain.cohesion`` on soil, any numeric key of :func:`~dynamics.params.vehicle_with`).
  Assumption: a patch acts on the whole vehicle while the front CG is inside it, and
  its values change at the start of a control period (the model has one terrain for
  both units, and the loop's parameters are constant over a period);
- **a speed disturbance**: the key ``speed`` of a patch is a factor on the track
  speeds the plant receives (:data:`~atvsteer.dynamics.model.TRACK_SPEED_INPUTS`: a
  drivetrain that delivers less than commanded, on a grade or in deep snow);
- **measurement noise**: ``noise`` gives the standard deviation of a zero-mean
  Gaussian error on each measured quantity a controller reads (``e_y``, m; ``e_psi``,
  rad; ``vx``, ``vy``, m/s; ``r``, ``zeta_rate``, rad/s; ``zeta``, rad), drawn anew in
  every control period from ``numpy.random.default_rng(seed)`` in that order, so a seed
  always gives the same run. An error on ``e_y`` moves the measured position normal to
  the path, one on ``e_psi`` turns the measured heading. ``zeta`` and ``zeta_rate``
  are the errors of every joint's angle and rate sensor (a train's ``zeta2``, ...:
  one independent draw per joint, front to rear, angle before rate); a vehicle without
  a joint refuses them (they would act on nothing).
  ``track_speed`` (m/s) and ``track_force`` (N) are the errors of each sprocket's
  speed and force sensor (:data:`OUTPUT_NOISE`), which only an estimator reads
  (:mod:`closedloop.estimation`); they are drawn from a stream of their own
  (``default_rng((seed, 1))``), one per sprocket and quantity in the order the estimator
  lists them, so that they leave the state's errors as they are.

Parameter mismatch between the plan model and the plant (mass, CG height, yaw inertia)
is the *truth* vehicle of :func:`closedloop.tracking.track`, not a disturbance.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from atvsteer.dynamics.model import TRACK_SPEED_INPUTS
from atvsteer.dynamics.params import vehicle_with

if TYPE_CHECKING:
    from atvsteer.dynamics.model import Model
    from atvsteer.dynamics.params import Vehicle

__all__ = ["Patch", "Disturbance", "NOISE_KEYS", "OUTPUT_NOISE", "noise_of"]

#: The measured quantities that can carry noise, in the order their errors are drawn
#: (``zeta``, ``zeta_rate``: each joint's angle and rate, :func:`noise_of`), then the
#: drivetrain's sensors an estimator reads (:data:`OUTPUT_NOISE`).
NOISE_KEYS = ("e_y", "e_psi", "vx", "vy", "r", "zeta", "zeta_rate", "track_speed",
              "track_force")

#: The noise key of each measured model output, by the output's name's start: a
#: sprocket's speed ``vt_<unit>_<side>`` (m/s) and force ``F_<unit>_<side>`` (N).
OUTPUT_NOISE = {"vt_": "track_speed", "F_": "track_force"}

#: The noise keys of the front unit's states: the state they act on is named alike.
_BODY_NOISE = ("vx", "vy", "r")


def noise_of(structure) -> dict[str, str]:
    """State -> the noise key that reaches it, for a vehicle of ``structure``.

    In the order the errors are drawn: the path errors ``e_y`` and ``e_psi`` (which act
    on the measured pose), ``vx``, ``vy``, ``r``, then each joint's angle (``zeta``) and
    rate (``zeta_rate``), front to rear.

    Parameters
    ----------
    structure : dynamics.structure.Structure
        The vehicle's units and joints.
    """
    out = {n: n for n in ("e_y", "e_psi", *_BODY_NOISE)}
    for j in structure.joints:
        out[j.angle], out[j.rate] = "zeta", "zeta_rate"
    return out


@dataclasses.dataclass(frozen=True)
class Patch:
    """A piece of the path where the plant differs.

    Attributes
    ----------
    start, end : float
        Arc length of the front CG where the patch begins and ends, m.
    values : dict
        Scenario key -> value inside the patch (``terrain.mu0``, ...), and ``speed``: a
        factor on the plant's track speeds.
    """

    start: float
    end: float
    values: dict

    def __post_init__(self):
        if not (math.isfinite(self.start) and math.isfinite(self.end)
                and 0 <= self.start < self.end):
            raise ValueError(f"patch [{self.start!r}, {self.end!r}]: needs 0 <= start < end")
        if not self.values:
            raise ValueError("a patch needs at least one value")
        f = self.values.get("speed")
        if f is not None and not (isinstance(f, (int, float)) and 0.2 <= f <= 2.0):
            raise ValueError(f"patch speed = {f!r}: a factor on the track speeds in [0.2, 2]")

    def contains(self, s: float) -> bool:
        """Whether arc length ``s`` (m) lies in the patch."""
        return self.start <= s < self.end


@dataclasses.dataclass(frozen=True)
class Disturbance:
    """Terrain patches, a speed disturbance and measurement noise (module docstring).

    Attributes
    ----------
    patches : tuple of Patch
        Not overlapping.
    noise : dict
        Measured quantity (:data:`NOISE_KEYS`) -> standard deviation (SI units).
    seed : int
        Seed of the noise.
    """

    patches: tuple = ()
    noise: dict = dataclasses.field(default_factory=dict)
    seed: int = 0

    def __post_init__(self):
        ps = sorted(self.patches, key=lambda q: q.start)
        for a, b in zip(ps, ps[1:], strict=False):
            if b.start < a.end:
                raise ValueError(f"patches [{a.start:g}, {a.end:g}] and [{b.start:g}, "
                                 f"{b.end:g}] overlap")
        object.__setattr__(self, "patches", tuple(ps))
        for k, sd in self.noise.items():
            if k not in NOISE_KEYS:
                raise ValueError(f"noise.{k}: allowed are {', '.join(NOISE_KEYS)}")
            if not (isinstance(sd, (int, float)) and math.isfinite(sd) and sd >= 0):
                raise ValueError(f"noise.{k} = {sd!r}: a standard deviation >= 0")

    @property
    def empty(self) -> bool:
        """Whether it changes nothing."""
        return not self.patches and not any(self.noise.values())

    def plant(self, vehicle: Vehicle, model: Model) -> Plant:
        """A :class:`Plant` of ``vehicle`` (the truth) on ``model`` under this disturbance."""
        return Plant(self, vehicle, model)


class Plant:
    """The disturbance bound to one vehicle: what :func:`ocp.drive.drive` asks of it."""

    def __init__(self, dist: Disturbance, vehicle: Vehicle, model: Model):
        self.dist, self.model = dist, model
        self.p_nominal = model.p_value(vehicle)
        self.p_patch = [model.p_value(vehicle_with(vehicle, {k: v for k, v in q.values.items()
                                                             if k != "speed"}))
                        for q in dist.patches]
        self.i_speed = [k for k, n in enumerate(model.input_names) if n in TRACK_SPEED_INPUTS]
        self.rng = np.random.default_rng(dist.seed)
        #: the sprocket sensors' own stream, so that their noise leaves the state's as it is
        self.rng_outputs = np.random.default_rng((dist.seed, 1))
        self.names = model.state_names
        #: state -> its noise key, in the order the errors are drawn
        self.noisy = noise_of(vehicle.structure)

    def _patch(self, s: float):
        for k, q in enumerate(self.dist.patches):
            if q.contains(s):
                return k
        return None

    def p_at(self, s: float) -> np.ndarray:
        """The plant's parameter vector with the front CG at arc length ``s``."""
        k = self._patch(s)
        return self.p_nominal if k is None else self.p_patch[k]

    def inputs(self, s: float, u: np.ndarray) -> np.ndarray:
        """The inputs the plant receives when the controller commands ``u``."""
        k = self._patch(s)
        f = None if k is None else self.dist.patches[k].values.get("speed")
        if f is None:
            return u
        u = np.array(u, float)
        u[self.i_speed] *= f
        return u

    def measure_outputs(self, names, y: np.ndarray) -> np.ndarray:
        """The model outputs ``y`` (named ``names``) as measured: each with its noise.

        Drawn from a stream of their own (seeded by the seed and 1), one draw per output
        in ``names``' order where its key (:data:`OUTPUT_NOISE`) has noise, so that the
        state's errors (:meth:`measure`) are the same with and without them; an output
        without a key is measured as it is.
        """
        noise = self.dist.noise
        y = np.array(y, float)
        for k, n in enumerate(names):
            key = next((v for a, v in OUTPUT_NOISE.items() if n.startswith(a)), None)
            if key is not None and noise.get(key):
                y[k] += float(self.rng_outputs.normal(0.0, noise[key]))
        return y

    def measure(self, x: np.ndarray, e_y: float, e_psi: float, heading: float):
        """(x, e_y, e_psi) as measured: each with its noise (module docstring)."""
        noise = self.dist.noise
        if not any(noise.values()):
            return x, e_y, e_psi
        def draw(key):
            return float(self.rng.normal(0.0, noise[key])) if noise.get(key) else 0.0

        err = {n: draw(key) for n, key in self.noisy.items()}
        x = np.array(x, float)
        ix = {n: k for k, n in enumerate(self.names)}
        x[ix["X"]] -= math.sin(heading) * err["e_y"]
        x[ix["Y"]] += math.cos(heading) * err["e_y"]
        x[ix["theta"]] += err["e_psi"]
        for n in self.noisy:
            if n in ix:
                x[ix[n]] += err[n]
        return x, e_y + err["e_y"], e_psi + err["e_psi"]
