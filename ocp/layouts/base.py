"""The declaration every optimal-steering layout makes, and the record it resolves to.

A layout is declared once, as a subclass of :class:`LayoutSpec` registered with
:func:`register`. It states everything the rest of the optimal-steering code needs:

- its variables as :class:`Variable` records (name, unit, bounds, scale,
  description) and its controls (:meth:`LayoutSpec.variables` resolves them for one
  problem into a :class:`Layout`),
- how the model's inputs are made from its states and controls
  (:meth:`LayoutSpec.model_inputs`, including actuator states such as the track speed
  difference) and how a run's actuator states are read back from its model inputs
  (:meth:`LayoutSpec.actuator_columns`),
- the steering torque of the objective (:meth:`LayoutSpec.steering_torque`),
- its baseline controller (:meth:`LayoutSpec.baseline_policy`) and the control the
  tracking LQR acts on (:attr:`Layout.steer`),
- its reach: the no-slip turning radius, the steady sweep of its steering bound and
  the words for both (:meth:`LayoutSpec.min_turn_radius`, :meth:`LayoutSpec.steady_sweep`,
  :meth:`LayoutSpec.reach_text`, :attr:`LayoutSpec.reach_option`),
- its options record (:attr:`LayoutSpec.options`, a dataclass of :mod:`.options`: the
  ``Problem.options`` it takes, with their defaults; one schema, read by the problem,
  the scenario loader and the comparison),
- its plot labels (:meth:`LayoutSpec.control_series`, :meth:`LayoutSpec.steering_series`).

The transcription, solver, baseline driver, tracking, comparison and plots are written
once over these; none asks which layout it has.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .options import LAYOUT_OPTIONS, NoOptions, option_names

if TYPE_CHECKING:
    from atvsteer.dynamics.model import Model
    from atvsteer.dynamics.params import Vehicle
    from atvsteer.dynamics.simulate import SimResult

    from ..baseline import PurePursuit
    from ..drive import Observation
    from ..problem import Problem

__all__ = ["Variable", "Layout", "LayoutSpec", "Series", "LAYOUT_OPTIONS", "pursuit_curvature"]



@dataclasses.dataclass(frozen=True)
class Variable:
    """One state or control of a layout's optimal control problem.

    Attributes
    ----------
    name : str
    unit : str
        SI unit.
    lower, upper : float
        Bounds (infinite: free).
    scale : float
        Typical magnitude (the NLP works in variables divided by it).
    description : str
    """

    name: str
    unit: str
    lower: float = -math.inf
    upper: float = math.inf
    scale: float = 1.0
    description: str = ""


@dataclasses.dataclass(frozen=True)
class Series:
    """A line of a figure: what it draws of a run's columns, and its label.

    Attributes
    ----------
    column : str
        The column it is made from (a line is drawn only where the run has it).
    values : callable
        ``values(columns) -> ndarray`` in the plotted unit.
    label : str
        Legend or axis label.
    short : str
        Short name for legends (``zeta``, ``eps``).
    """

    column: str
    values: Callable[[Any], np.ndarray]
    label: str
    short: str = ""


@dataclasses.dataclass(frozen=True)
class Layout:
    """The variables of one layout for one problem (what :meth:`LayoutSpec.variables` makes).

    Attributes
    ----------
    name : str
        The layout's registered name.
    spec : LayoutSpec
        Its declaration.
    states : tuple of str
        States of the problem in d/ds: ``e_y``, ``e_psi``, the model states listed in
        ``model_states``, the actuator states, ``t`` last.
    model_states : tuple of str
        Model states carried by the problem (the pose X, Y, theta is replaced by the
        path states).
    actuators : dict of str to str
        Actuator state -> the control that is its time derivative.
    controls : tuple of str
        Controls, piecewise constant on each interval.
    steer : str
        The control that steers (the one the tracking LQR acts on).
    variables : dict of str to Variable
        Every state and control.
    """

    name: str
    spec: LayoutSpec
    states: tuple[str, ...]
    model_states: tuple[str, ...]
    actuators: dict
    controls: tuple[str, ...]
    steer: str
    variables: dict

    @property
    def lower(self) -> dict:
        """Lower bound of each state and control (-inf: free)."""
        return {n: v.lower for n, v in self.variables.items()}

    @property
    def upper(self) -> dict:
        """Upper bound of each state and control (inf: free)."""
        return {n: v.upper for n, v in self.variables.items()}

    @property
    def scale(self) -> dict:
        """Typical magnitude of each state and control."""
        return {n: v.scale for n, v in self.variables.items()}

    def index(self, name: str) -> int:
        """Position of state ``name`` in :attr:`states`."""
        return self.states.index(name)

    def model_inputs(self, model: Model, ufix: Sequence | np.ndarray,
                     state: Callable[[str], Any], control: Callable[[str], Any]) -> list:
        """The model's inputs, ordered as ``model.input_names`` (see :class:`LayoutSpec`)."""
        return self.spec.model_inputs(model, ufix, state, control, self.controls)


def typical_curvature(problem) -> float:
    """The path's largest |curvature|, at least 1/50 1/m: the scale of turning rates."""
    return max(float(abs(problem.path.kappa).max()), 1.0 / 50.0)


def pursuit_curvature(obs, path, lookahead: float) -> float:
    """Pure-pursuit curvature kappa = 2 sin(alpha) / d to the look-ahead point, 1/m.

    The look-ahead point lies ``lookahead`` further along the path than the front CG's
    projection (straight on beyond the path's end); alpha is its bearing in the front
    unit's frame, d its distance.
    """
    x = obs.state
    sl = min(obs.s + lookahead, path.length)
    px, py, _ = path.pose(sl)
    if sl >= path.length:  # extend straight beyond the end
        _, _, th_end = path.pose(path.length)
        extra = obs.s + lookahead - path.length
        px, py = px + extra * math.cos(th_end), py + extra * math.sin(th_end)
    dx, dy = px - x["X"], py - x["Y"]
    d = math.hypot(dx, dy)
    alpha = math.atan2(dy, dx) - x["theta"]
    return 2 * math.sin(alpha) / max(d, 1e-6)


class LayoutSpec:
    """Base of a layout declaration (see the module docstring).

    Class attributes a subclass sets: :attr:`name`, :attr:`vehicle_layout`,
    :attr:`options`, :attr:`reach_option`, :attr:`description`. A subclass must pickle
    (a module-level class with no state beyond its attributes), as a study worker
    receives it.
    """

    #: Registered name (``Problem.layout``; the default layout of a vehicle is the one
    #: named as its ``vehicle.layout``).
    name: str = ""
    #: The model structure it runs on: ``articulated``, ``coupled`` or ``single``.
    vehicle_layout: str = ""
    #: Its options record (a dataclass of :mod:`.options`): the type of ``Problem.options``.
    options: type = NoOptions
    #: The ``[ocp]`` key that bounds its steering (named in reach messages).
    reach_option: str = ""
    #: One line for messages and listings.
    description: str = ""

    @property
    def option_names(self) -> tuple[str, ...]:
        """The names of its options (the fields of :attr:`options`)."""
        return option_names(self.options)

    def __reduce__(self):
        return (type(self), ())

    def __eq__(self, other):
        return type(self) is type(other)

    def __hash__(self):
        return hash(type(self))

    def __repr__(self):
        return f"{type(self).__name__}()"

    # --- the problem -------------------------------------------------------------------
    def check(self, problem: Problem) -> None:
        """Raise ValueError if ``problem`` (its vehicle, options) does not fit the layout."""
        v = problem.vehicle
        if v.layout != self.vehicle_layout:
            raise ValueError(f"the {self.name} layout steers a {self.vehicle_layout} vehicle, "
                             f"not a {v.layout} one")

    def rated_controls(self, problem: Problem) -> tuple[str, ...]:
        """The controls a steering actuator's rate rating bounds (none by default).

        Mission design's ``steering.rate_max`` (:mod:`ocp.mission`) bounds each of them.
        """
        return ()

    def variables(self, problem: Problem, model: Model) -> Layout:
        """The :class:`Layout` of ``problem`` on ``model`` (bounds from the problem)."""
        raise NotImplementedError

    def common_variables(self, problem: Problem, model: Model) -> dict:
        """The path states, the body-frame velocities and the time, for any layout."""
        pr = problem
        V0 = pr.speed
        kmax = typical_curvature(pr)
        tol = pr.tolerance
        return {
            "e_y": Variable("e_y", "m", -tol, tol, tol, "lateral offset of the front CG"),
            "e_psi": Variable("e_psi", "rad", scale=0.1, description="heading error"),
            "vx": Variable("vx", "m/s", 0.2 * V0, scale=V0,
                           description="forward speed of the front CG"),
            "vy": Variable("vy", "m/s", scale=0.1 * V0,
                           description="lateral speed of the front CG"),
            "r": Variable("r", "rad/s", scale=V0 * kmax, description="yaw rate of the front unit"),
            "t": Variable("t", "s", scale=pr.path.length / V0, description="time"),
        }

    def assemble(self, problem: Problem, model: Model, model_states: Sequence[str],
                 actuators: dict, controls: Sequence[str], steer: str,
                 variables: dict) -> Layout:
        """The :class:`Layout` record from the parts a subclass declares."""
        states = ("e_y", "e_psi", *model_states, *actuators, "t")
        return Layout(self.name, self, states, tuple(model_states), dict(actuators),
                      tuple(controls), steer, variables)

    def model_inputs(self, model: Model, ufix: Sequence | np.ndarray,
                     state: Callable[[str], Any], control: Callable[[str], Any],
                     controls: Sequence[str]) -> list:
        """The model's inputs, ordered as ``model.input_names``.

        ``ufix`` gives the fixed inputs by position (straight running at V0, the
        vehicle's biases); ``state(name)`` and ``control(name)`` return the values of the
        problem's states and controls; ``controls`` names the controls. Works alike on
        CasADi symbols and numbers. The default: a control named as a model input is
        that input, every other input is fixed.
        """
        return [control(n) if n in controls else ufix[k]
                for k, n in enumerate(model.input_names)]

    def actuator_columns(self, columns: dict) -> dict:
        """The actuator states of a run, read back from its model inputs (none here)."""
        return {}

    def steering_torque(self, get: Callable[[str], Any], par: Callable[[str], Any]) -> Any:
        """The torque that steers the vehicle, N m (``get``: an output, ``par``: a parameter)."""
        raise NotImplementedError

    def steering_torques(self, get: Callable[[str], Any], par: Callable[[str], Any]) -> list:
        """Every torque that steers the vehicle, N m (one per steering actuator).

        The steering objective sums their squares. Default: :meth:`steering_torque` alone.
        """
        return [self.steering_torque(get, par)]

    #: What :meth:`steering_torque` is, in words: layouts whose steering torques are
    #: different quantities are not compared on the steering effort.
    steering_torque_name: str = ""

    def fixed_metrics(self, problem: Problem) -> dict:
        """Comparison metrics this layout fixes by construction: metric -> why.

        A metric that a layout cannot vary (for example |F2 - F1| of a unit whose
        differential sets it) decides no winner in a comparison.
        """
        return {}

    def lqr_states(self, layout: Layout) -> tuple[str, ...]:
        """The states the tracking LQR feeds back (default: all but the time ``t``).

        A layout with a mode its steering cannot move (a locked joint) leaves it out,
        else the LQR of the path-error dynamics is not stabilisable.
        """
        return tuple(n for n in layout.states if n != "t")

    # --- reach ---------------------------------------------------------------------------
    def min_turn_radius(self, problem: Problem) -> float:
        """Smallest no-slip turning radius of the front CG within the problem's bounds, m."""
        raise NotImplementedError

    def reach_text(self, problem: Problem) -> str:
        """What bounds the vehicle's reach, in words (for messages)."""
        raise NotImplementedError

    def steady_sweep(self, problem: Problem, steps: int) -> tuple[list, str]:
        """Steady-solver values from straight running to the steering bound, and words."""
        raise NotImplementedError

    # --- baseline ------------------------------------------------------------------------
    def pursuit_lengths(self, vehicle: Vehicle) -> tuple[float, float]:
        """(l_front, l_rear), m: the lengths that set the default look-ahead (l + l') / 4."""
        return vehicle.hinge.front_to_joint, vehicle.hinge.joint_to_rear

    def baseline_policy(self, problem: Problem, model: Model, controller: PurePursuit,
                        lookahead: float, substeps: int
                        ) -> tuple[Callable[[Observation], tuple], Callable[[SimResult], object]]:
        """The pure-pursuit policy of :func:`ocp.drive.drive` and its columns hook.

        Returns (policy, columns): ``policy(obs) -> (u_start, u_end)``; ``columns(res)``
        adds the layout's actuator states and control rates to the run.
        """
        raise NotImplementedError

    def kinematic(self, problem: Problem, t: np.ndarray, kappa: np.ndarray
                  ) -> tuple[dict, dict]:
        """The no-slip steady turn at each path curvature: (states, inputs) by name.

        ``t`` (s) and ``kappa`` (1/m) are samples along the path driven at V0. The
        states and inputs a layout steers with (the others are straight running at
        V0); they make the initial guess when the baseline cannot drive the path
        (:func:`ocp.guess.kinematic_run`).
        """
        raise NotImplementedError

    # --- figures -------------------------------------------------------------------------
    #: Axis label of the controls panel of a controls figure.
    controls_label: str = "controls"

    def control_series(self) -> list[Series]:
        """The controls drawn in a controls figure, the steering control first.

        The first is always drawn (with the baseline's); the others where they vary.
        """
        raise NotImplementedError

    def steering_series(self) -> Series:
        """The steering state of a run (its label names the axis of a controls figure)."""
        raise NotImplementedError

    #: Axis label of this layout's panel in a comparison's steering figure (layouts
    #: with the same label share a panel).
    steering_panel: str = ""
