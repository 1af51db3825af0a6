"""The path-frame (Frenet) vector field of a vehicle, written once.

The front CG's pose is written in the frame of a reference path of curvature kappa
(1/m): its lateral offset ``e_y`` (m, left +) and heading error ``e_psi`` (rad). The
states of the path frame are ``e_y``, ``e_psi``, the model's body-frame states (its
states without the ground-frame pose X, Y, theta), any actuator states (for example
the track speed difference ``dv`` of skid steering) and, in arc length, the time
``t``. Their rates in time are

    d(e_y)/dt   = vx sin(e_psi) + vy cos(e_psi)
    d(e_psi)/dt = r - kappa ds/dt,   ds/dt = (vx cos e_psi - vy sin e_psi) / (1 - kappa e_y)
    d(body)/dt  = the model's
    d(a)/dt     = the actuator's rate (a control)
    dt/dt       = 1

and in arc length each is divided by ds/dt. :func:`path_frame_rates` is used by the
optimal steering transcription (:mod:`atvsteer.ocp.transcription`, in s), the tracking
LQR (:mod:`atvsteer.closedloop.tracking`, in time) and the linearised response
(:mod:`atvsteer.dynamics.linear`, in time).
"""

from __future__ import annotations

import casadi as ca

__all__ = ["POSE", "body_states", "frenet_rates", "path_frame_rates", "model_state"]

#: The model states of the ground-frame pose, replaced by (e_y, e_psi) in the path frame.
POSE = ("X", "Y", "theta")


def body_states(state_names) -> tuple[str, ...]:
    """The model's states without the pose: those the path frame carries as they are."""
    return tuple(n for n in state_names if n not in POSE)


def model_state(state_names, state, path_pose=None):
    """The model's state vector from path-frame states (CasADi), by name.

    Parameters
    ----------
    state_names : sequence of str
        The model's states (:attr:`Model.state_names`).
    state : mapping of str
        Values of the path-frame states: ``e_y``, ``e_psi`` and the body-frame states.
    path_pose : tuple, optional
        The path's pose (x in m, y in m, heading in rad) at the point. On level ground the
        model does not depend on its pose: ``None`` puts (X, Y, theta) = 0. On ground that
        is not level (docs/model.md section 4a) the slope under each unit depends on
        where the vehicle is and how it heads: the front CG's pose is then
        X = x - sin(heading) e_y, Y = y + cos(heading) e_y, theta = heading + e_psi.
    """
    if path_pose is None:
        return ca.vertcat(*[state.get(n, 0) for n in state_names])
    px, py, hd = path_pose
    pose = {"X": px - ca.sin(hd) * state["e_y"], "Y": py + ca.cos(hd) * state["e_y"],
            "theta": hd + state["e_psi"]}
    return ca.vertcat(*[pose[n] if n in pose else state[n] for n in state_names])


def frenet_rates(e_y, e_psi, vx, vy, r, kappa):
    """Path-error kinematics of the front CG (CasADi symbols or numbers).

    Returns (d e_y / dt, d e_psi / dt, d s / dt) for the body-frame velocities of the
    front unit (see the module docstring).
    """
    sdot = (vx * ca.cos(e_psi) - vy * ca.sin(e_psi)) / (1 - kappa * e_y)
    return vx * ca.sin(e_psi) + vy * ca.cos(e_psi), r - kappa * sdot, sdot


def path_frame_rates(names, state, model_rates, actuator_rates, kappa):
    """Rates in time of the path-frame states ``names``, and ds/dt.

    Parameters
    ----------
    names : sequence of str
        The path-frame states wanted, in order: any of ``e_y``, ``e_psi``, ``t``, the
        model's body-frame states and the actuator states.
    state : mapping of str
        Values of (at least) ``e_y``, ``e_psi``, ``vx``, ``vy``, ``r``.
    model_rates : mapping of str
        The model's time derivative of each body-frame state named in ``names``.
    actuator_rates : mapping of str
        Actuator state -> its rate (the control that drives it).
    kappa
        Path curvature at the point, 1/m.

    Returns
    -------
    (rates, sdot)
        A column (CasADi) of the rates in the order of ``names``, and ds/dt.
    """
    de_y, de_psi, sdot = frenet_rates(state["e_y"], state["e_psi"], state["vx"], state["vy"],
                                      state["r"], kappa)
    rate = {"e_y": de_y, "e_psi": de_psi, "t": 1}
    rate.update(actuator_rates)
    out = [rate[n] if n in rate else model_rates[n] for n in names]
    return ca.vertcat(*out), sdot
