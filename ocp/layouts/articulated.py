"""The articulated layouts: steered by the articulation joints' commanded rates.

Each servo joint's angle (``zeta``, ``zeta2``, ...) and rate are states, bounded by
``zeta_max``; the controls are the commanded articulation rates (``steer_rate``,
``steer_rate2``, ...; bounded by ``rate_max``), with ``free_bias`` the differential
biases ``bias_<unit>`` (bounded by ``bias_max``), with ``free_speed`` the mean track
speed ``speed`` (within ``speed_bounds``). Every unit drives through a differential. The
steering torque of the objective is each joint's torque M (the steering term sums
their squares). :class:`Articulated` steers the two-unit vehicle, :class:`Train` the
train of three units (the same declaration over the structure's servo joints, with
the same bounds at every joint).

Baseline: the pure-pursuit curvature becomes the no-slip articulation angle zeta_d of
the first joint (:func:`zeta_for_curvature`) and its command is the articulation rate
k_p (zeta_d - zeta), clipped to the rate and angle bounds; a joint behind it follows the
angle of the joint ahead of it the same way (a train's joints come to steer alike, as
its steady turns do).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from atvsteer.dynamics.model import bias_input, bias_unit

from .base import LayoutSpec, Series, Variable, pursuit_curvature
from .options import ArticulationOptions

__all__ = ["Articulated", "Train", "zeta_for_curvature"]


def zeta_for_curvature(kappa: ArrayLike, l_front: float, l_rear: float) -> np.ndarray:
    """No-slip articulation angle (rad) of front-CG path curvature ``kappa`` (1/m).

    Inverts kappa = sin(zeta) / (l' + l cos(zeta)) (turning centre where the lateral
    axes through both CGs meet).
    """
    kappa = np.asarray(kappa, float)
    return np.arctan(kappa * l_front) + np.arcsin(
        np.clip(kappa * l_rear / np.sqrt(1 + (kappa * l_front) ** 2), -1, 1))


class Articulated(LayoutSpec):
    """Articulated steering (see the module docstring)."""

    name = "articulated"
    vehicle_layout = "articulated"
    options = ArticulationOptions
    reach_option = "zeta_max"
    description = "articulation-rate steering, differentials in both units"
    controls_label = "controls"
    steering_panel = "articulation angle zeta (deg)"

    def check(self, problem) -> None:
        """Every unit must drive through a differential, every joint be a servo."""
        super().check(problem)
        v = problem.vehicle
        for u in v.units:
            if v.unit(u).drive != "differential":
                raise ValueError(f"{u}.drive must be 'differential' for optimal steering "
                                 f"of the {self.name} layout")
        if not v.structure.servo:
            raise ValueError(f"the {self.name} layout steers by servo joints; "
                             f"{v.layout!r} has none")
        o = problem.options
        for name, bounds in o.joint_bounds.items():
            joint = v.structure.joint(name)  # raises for a joint the vehicle has not
            if "rate_max" in bounds and not joint.servo:
                raise ValueError(f"joint_bounds.{name}.rate_max: allowed for the free joint "
                                 f"{name!r} is zeta_max only (a tow pin has no rate command)")
        lo, hi = o.speed_bounds
        if o.free_speed and not (0 < lo <= problem.speed <= hi < math.inf):
            raise ValueError("free_speed needs finite speed_bounds (min, max) with "
                             "0 < min <= speed <= max")

    @staticmethod
    def _joints(problem):
        return problem.vehicle.structure.servo_joints

    def rated_controls(self, problem) -> tuple[str, ...]:
        """The commanded rate of every servo joint (one servo rating for all)."""
        return tuple(j.steer for j in self._joints(problem))

    def control_names(self, problem, input_names) -> tuple[str, ...]:
        """The model inputs that are controls: the rates, freed biases, the freed speed."""
        steer = {j.steer for j in self._joints(problem)}
        out = []
        for name in input_names:
            if name in steer:
                out.append(name)
            elif bias_unit(name) and problem.options.free_bias:
                out.append(name)
            elif name == "speed" and problem.options.free_speed:
                out.append(name)
        return tuple(out)

    def variables(self, problem, model):
        """Path and body states, zeta and its rate; the rate, biases and speed as controls."""
        pr = problem
        var = self.common_variables(pr, model)
        joints = self._joints(pr)
        several = len(pr.vehicle.structure.joints) > 1
        states: tuple[str, ...] = ("vx", "vy", "r")
        for j in pr.vehicle.structure.joints:  # a free joint's angle: within zeta_max too
            at = f" at {j.name}" if several else ""
            what = "articulation" if j.servo else "hitch"
            zmax = pr.options.angle_max(j.name)
            var[j.angle] = Variable(j.angle, "rad", -zmax, zmax, zmax, f"{what} angle{at}")
            var[j.rate] = Variable(j.rate, "rad/s", scale=pr.options.rate_bound(j.name),
                                   description=f"{what} rate{at}")
            states += (j.angle, j.rate)
        steer = {j.steer: (f" at {j.name}" if several else "", pr.options.rate_bound(j.name))
                 for j in joints}
        controls = self.control_names(pr, model.input_names)
        for name in controls:
            if name in steer:
                at, rmax = steer[name]
                var[name] = Variable(name, "rad/s", -rmax, rmax, rmax,
                                     f"commanded articulation rate{at}")
            elif name == "speed":
                lo, hi = pr.options.speed_bounds
                var[name] = Variable(name, "m/s", lo, hi, pr.speed, "mean track speed")
            else:
                bmax = pr.options.bias_max
                var[name] = Variable(name, "-", -bmax, bmax, bmax,
                                     f"differential bias of the {bias_unit(name)} unit")
        return self.assemble(pr, model, states, {}, controls, joints[0].steer, var)

    def lqr_states(self, layout):
        """All but the time and, with several servo joints, the joints' behind the first.

        The tracking LQR acts on the first joint's command (:attr:`Layout.steer`); the
        joints behind it follow their planned profile, so their angles and rates, which
        that command cannot move, are left out (else the LQR is not stabilisable).
        """
        behind = {n for j in layout.spec.structure.servo_joints[1:] for n in (j.angle, j.rate)}
        return tuple(n for n in layout.states if n != "t" and n not in behind)

    steering_torque_name = "the joint torque M"

    def steering_torque(self, get, par):
        """The joint torque M of the (first) steering actuator, N m."""
        return get(f"{self.structure.joints[0].name}_torque")

    def steering_torques(self, get, par):
        """Each servo joint's torque M, N m."""
        return [get(f"{j.name}_torque") for j in self.structure.servo_joints]

    @property
    def structure(self):
        """The structure the layout steers."""
        from atvsteer.dynamics.structure import structure_of

        return structure_of(self.vehicle_layout)

    def fixed_metrics(self, problem) -> dict:
        """With fixed biases each differential sets F2 - F1 = b G of its unit."""
        if problem.options.free_bias:
            return {}
        v = problem.vehicle
        b = ", ".join(f"{u} {v.unit(u).bias:g}" for u in v.units)
        return {"peak_dF_FG": f"the differentials fix F2 - F1 = b G of each unit "
                              f"(b: {b}) for the {self.name} layout"}

    def min_turn_radius(self, problem) -> float:
        """R = (l' + l cos zeta) / sin zeta at the largest usable angle (zeta_reach)."""
        j = problem.vehicle.joint
        z = problem.zeta_reach
        return (j.joint_to_rear + j.front_to_joint * math.cos(z)) / math.sin(z)

    def reach_text(self, problem) -> str:
        """Articulation up to the usable angle."""
        return f"articulation up to {math.degrees(problem.zeta_reach):.3g} deg"

    def steady_sweep(self, problem, steps: int):
        """Articulation angles from straight running to the usable angle."""
        values = np.linspace(0.0, problem.zeta_reach, steps + 1)[1:]
        return values, f"articulation up to {math.degrees(problem.zeta_reach):.3g} deg"

    def baseline_policy(self, problem, model, controller, lookahead, substeps):
        """Pure pursuit to the no-slip articulation angle, a rate command towards it."""
        pr, path = problem, problem.path
        lf, lr = self.pursuit_lengths(pr.vehicle)
        ufix = model.default_inputs(pr.speed, pr.vehicle)
        joints = self._joints(pr)
        rates = [(model.input_names.index(j.steer), j.angle, pr.options.angle_max(j.name),
                  pr.options.rate_bound(j.name)) for j in joints]

        def policy(obs):
            kappa = pursuit_curvature(obs, path, lookahead)
            u = ufix.copy()
            zeta_d = float(zeta_for_curvature(kappa, lf, lr))
            for i_rate, angle, zmax, rmax in rates:
                zeta_d = float(np.clip(zeta_d, -zmax, zmax))
                u[i_rate] = float(np.clip(controller.gain * (zeta_d - obs.state[angle]),
                                          -rmax, rmax))
                # a joint behind the first follows the angle of the joint ahead of it
                # (so the units behind fall in line; steering every joint towards the
                # pursuit angle at once would multiply the loop's gain)
                zeta_d = float(obs.state[angle])
            return u, u

        return policy, None

    def kinematic(self, problem, t, kappa):
        """The no-slip articulation angle of each curvature, its rate as the command."""
        lf, lr = self.pursuit_lengths(problem.vehicle)
        free = zeta_for_curvature(kappa, lf, lr)
        states, inputs = {"r": problem.speed * kappa}, {}
        for j in self._joints(problem):  # every joint alike, within its own bounds
            zmax, rmax = problem.options.angle_max(j.name), problem.options.rate_bound(j.name)
            zeta = np.clip(free, -zmax, zmax)
            rate = np.gradient(zeta, t) if len(t) > 1 else 0 * zeta
            states[j.angle], states[j.rate] = zeta, rate
            inputs[j.steer] = np.clip(rate, -rmax, rmax)
        return states, inputs

    def control_series(self):
        """The commanded articulation rate (deg/s); freed biases (%)."""
        st = self.structure
        several = len(st.servo_joints) > 1
        return [*(Series(f"u_{j.steer}", lambda c, n=j.steer: np.rad2deg(c[f"u_{n}"]),
                         f"commanded articulation rate{' at ' + j.name if several else ''} "
                         "(deg/s)") for j in st.servo_joints),
                *(Series(f"u_{b}", lambda c, b=b: 100 * c[f"u_{b}"], f"{b} (%)")
                  for b in map(bias_input, st.units))]

    def steering_series(self):
        """The (first joint's) articulation angle, deg."""
        a = self.structure.servo_joints[0].angle
        return Series(a, lambda c: np.rad2deg(c[a]), "articulation angle (deg)", a)


class Train(Articulated):
    """The train of three units, steered at both joints (see the module docstring)."""

    name = "train"
    vehicle_layout = "train"
    description = "articulation-rate steering at every joint, differentials in every unit"
