"""Reference paths parametrised by arc length, with their curvature.

A :class:`Path` is a plane curve given by its curvature kappa(s) on a fine arc-length
grid (piecewise linear between grid points, so straights, arcs and clothoids are
exact); heading and position follow by integration from the start pose. The
optimiser uses kappa(s) directly (a spatial, Frenet-frame formulation); the
Cartesian pose serves plots, projections and re-simulation.

Constructors: :func:`straight`, :func:`arc`, :func:`turn`, :func:`lane_change`,
:func:`from_segments` (straight, arc and clothoid pieces), :func:`from_waypoints`
(a smoothing spline through a list of points) and :func:`path_from_spec` (the
``[path]`` table of a scenario).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Path", "straight", "arc", "turn", "lane_change", "from_segments", "random_path",
           "from_waypoints", "path_from_spec", "PATH_KINDS", "PATH_KEYS", "SEGMENT_KEYS"]

#: The kinds of path a scenario's ``[path]`` names (:func:`path_from_spec` builds them).
PATH_KINDS = ("straight", "arc", "turn90", "uturn", "lane_change", "segments", "waypoints")

#: The keys each path kind reads (besides ``kind``): :func:`path_from_spec`.
PATH_KEYS: dict[str, tuple[str, ...]] = {
    "straight": ("length",), "arc": ("radius", "angle", "lead_in", "transition", "lead_out"),
    "turn90": ("radius", "lead_in", "lead_out", "transition", "direction"),
    "uturn": ("radius", "lead_in", "lead_out", "transition", "direction"),
    "lane_change": ("offset", "length", "lead_in", "lead_out"),
    "segments": ("segments",), "waypoints": ("points", "smoothing")}

#: The keys each segment kind of a ``segments`` path reads (:func:`from_segments`).
SEGMENT_KEYS: dict[str, tuple[str, ...]] = {"straight": ("length",),
                                            "arc": ("radius", "angle"),
                                            "clothoid": ("length", "k0", "k1")}


@dataclasses.dataclass(frozen=True)
class Path:
    """A curve given by its curvature on an arc-length grid.

    Attributes
    ----------
    s : ndarray
        Arc-length grid from 0 to the length, m.
    kappa : ndarray
        Curvature at ``s`` (1/m, positive turning left).
    x, y, heading : ndarray
        Pose along the grid (m, m, rad), integrated from the start pose.
    description : dict
        How the path was made (for summaries).
    breakpoints : tuple of float
        Arc lengths (m) inside the path where the curvature or its slope jumps (joints
        of straights, arcs and clothoids); a transcription puts nodes there.
    """

    s: np.ndarray
    kappa: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    description: dict
    breakpoints: tuple[float, ...] = ()

    @classmethod
    def from_curvature(cls, s: ArrayLike, kappa: ArrayLike,
                       start: tuple[float, float, float] = (0.0, 0.0, 0.0),
                       description: dict | None = None,
                       breakpoints: Sequence[float] | np.ndarray = ()) -> Path:
        """Integrate a curvature table from the start pose (x0, y0, heading0)."""
        s = np.asarray(s, float)
        kappa = np.asarray(kappa, float)
        ds = np.diff(s)
        heading = start[2] + np.concatenate([[0.0], np.cumsum(ds * (kappa[1:] + kappa[:-1])
                                                              / 2)])
        # position: Simpson on each grid step with the midpoint heading (exact for a
        # linear heading to O(ds^5))
        hm = start[2] + np.concatenate([[0.0], np.cumsum(ds * (kappa[1:] + kappa[:-1]) / 2)])
        mid = hm[:-1] + ds * (3 * kappa[:-1] + kappa[1:]) / 8
        dx = ds / 6 * (np.cos(heading[:-1]) + 4 * np.cos(mid) + np.cos(heading[1:]))
        dy = ds / 6 * (np.sin(heading[:-1]) + 4 * np.sin(mid) + np.sin(heading[1:]))
        x = start[0] + np.concatenate([[0.0], np.cumsum(dx)])
        y = start[1] + np.concatenate([[0.0], np.cumsum(dy)])
        return cls(s, kappa, x, y, heading, description or {},
                   tuple(float(b) for b in breakpoints if 0 < b < s[-1]))

    @property
    def length(self) -> float:
        """Arc length of the path, m."""
        return float(self.s[-1])

    def curvature(self, s: float | np.ndarray) -> np.ndarray:
        """Curvature at arc length(s) ``s`` (1/m)."""
        return np.interp(s, self.s, self.kappa)

    def pose(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position and heading at arc length(s) ``s``: (x, y, heading)."""
        return (np.interp(s, self.s, self.x), np.interp(s, self.s, self.y),
                np.interp(s, self.s, self.heading))

    def to_cartesian(self, s: float | np.ndarray, e_y: float | np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Point at arc length ``s`` displaced ``e_y`` to the left of the path (m)."""
        px, py, th = self.pose(s)
        return px - np.sin(th) * e_y, py + np.cos(th) * e_y

    def to_frenet(self, x: ArrayLike, y: ArrayLike, s_hint: ArrayLike | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Project points onto the path: arc length s and signed offset e_y (left +).

        Parameters
        ----------
        x, y : array_like
            Points, m.
        s_hint : array_like, optional
            Approximate arc lengths; the search is then limited to +-5 m around them
            (for paths that come close to themselves).

        One point given as scalars (a closed loop's every step) is projected on scalars
        (:meth:`_frenet_point`), the same operations, to the same bits, in about half
        the time.
        """
        if np.ndim(x) == 0 and np.ndim(y) == 0 and (s_hint is None or np.size(s_hint) == 1):
            # one point (a closed loop's every step): the same operations on scalars
            hint = None if s_hint is None else float(np.ravel(s_hint)[0])
            sp, ep = self._frenet_point(float(np.ravel(x)[0]), float(np.ravel(y)[0]), hint)
            return np.array([sp]), np.array([ep])
        x = np.atleast_1d(np.asarray(x, float))
        y = np.atleast_1d(np.asarray(y, float))
        s_out = np.empty_like(x)
        e_out = np.empty_like(x)
        for k in range(len(x)):
            hint = None if s_hint is None else float(np.atleast_1d(s_hint)[k])
            if not (np.isfinite(x[k]) and np.isfinite(y[k])):
                s_out[k], e_out[k] = np.nan, np.nan
                continue
            if hint is None or not np.isfinite(hint):
                lo, hi = 0, len(self.s)
            else:
                hint = min(max(hint, 0.0), self.length)
                lo = int(np.searchsorted(self.s, hint - 5.0))
                hi = max(int(np.searchsorted(self.s, hint + 5.0)) + 1, lo + 2)
            d2 = (self.x[lo:hi] - x[k]) ** 2 + (self.y[lo:hi] - y[k]) ** 2
            i = lo + int(np.argmin(d2))
            # refine on the neighbouring grid segments
            best = (math.inf, self.s[i], 0.0)
            for a in (i - 1, i):
                if a < 0 or a + 1 >= len(self.s):
                    continue
                ex, ey = self.x[a + 1] - self.x[a], self.y[a + 1] - self.y[a]
                seg2 = ex * ex + ey * ey
                if seg2 == 0.0:  # doubled grid point at a curvature jump
                    continue
                lam = np.clip(((x[k] - self.x[a]) * ex + (y[k] - self.y[a]) * ey) / seg2, 0, 1)
                qx, qy = self.x[a] + lam * ex, self.y[a] + lam * ey
                dist2 = (x[k] - qx) ** 2 + (y[k] - qy) ** 2
                if dist2 < best[0]:
                    side = ex * (y[k] - self.y[a]) - ey * (x[k] - self.x[a])
                    best = (dist2, self.s[a] + lam * (self.s[a + 1] - self.s[a]),
                            math.copysign(math.sqrt(dist2), side))
            s_out[k], e_out[k] = best[1], best[2]
        # refine: the foot point is where the offset is normal to the heading
        for _ in range(3):
            px, py, th = self.pose(s_out)
            along = (x - px) * np.cos(th) + (y - py) * np.sin(th)
            s_out = np.clip(s_out + along / (1 - self.curvature(s_out) * e_out), 0, self.length)
            px, py, th = self.pose(s_out)
            e_out = -(x - px) * np.sin(th) + (y - py) * np.cos(th)
        return s_out, e_out

    def _frenet_point(self, x: float, y: float, hint: float | None) -> tuple[float, float]:
        """:meth:`to_frenet` of one point, on scalars: the same operations, the same bits."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return math.nan, math.nan
        if hint is None or not math.isfinite(hint):
            lo, hi = 0, len(self.s)
        else:
            hint = min(max(hint, 0.0), self.length)
            lo = int(np.searchsorted(self.s, hint - 5.0))
            hi = max(int(np.searchsorted(self.s, hint + 5.0)) + 1, lo + 2)
        d2 = (self.x[lo:hi] - x) ** 2 + (self.y[lo:hi] - y) ** 2
        i = lo + int(np.argmin(d2))
        best = (math.inf, float(self.s[i]), 0.0)
        for a in (i - 1, i):
            if a < 0 or a + 1 >= len(self.s):
                continue
            xa, ya = float(self.x[a]), float(self.y[a])
            ex, ey = float(self.x[a + 1]) - xa, float(self.y[a + 1]) - ya
            seg2 = ex * ex + ey * ey
            if seg2 == 0.0:
                continue
            lam = min(max(((x - xa) * ex + (y - ya) * ey) / seg2, 0.0), 1.0)
            qx, qy = xa + lam * ex, ya + lam * ey
            dist2 = (x - qx) ** 2 + (y - qy) ** 2
            if dist2 < best[0]:
                side = ex * (y - ya) - ey * (x - xa)
                sa = float(self.s[a])
                best = (dist2, sa + lam * (float(self.s[a + 1]) - sa),
                        math.copysign(math.sqrt(dist2), side))
        s_out, e_out = best[1], best[2]
        for _ in range(3):
            px, py, th = (float(np.interp(s_out, self.s, v))
                          for v in (self.x, self.y, self.heading))
            along = (x - px) * float(np.cos(th)) + (y - py) * float(np.sin(th))
            kap = float(np.interp(s_out, self.s, self.kappa))
            s_out = min(max(s_out + along / (1 - kap * e_out), 0.0), self.length)
            px, py, th = (float(np.interp(s_out, self.s, v))
                          for v in (self.x, self.y, self.heading))
            e_out = -(x - px) * float(np.sin(th)) + (y - py) * float(np.cos(th))
        return s_out, e_out


#: Most points of a path's arc-length grid (the grid is coarser than ``ds`` beyond).
MAX_GRID = 400_000


def _grid(length: float, ds: float = 0.01):
    n = min(MAX_GRID, max(200, int(math.ceil(length / ds))))
    return np.linspace(0.0, length, n + 1)


def from_segments(segments: Sequence[dict],
                  start: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  ds: float = 0.01) -> Path:
    """Path of straight, arc and clothoid pieces.

    Parameters
    ----------
    segments : list of dict
        Each ``{"kind": "straight", "length": L}``, ``{"kind": "arc", "radius": R,
        "angle": deg}`` (positive angle turns left) or ``{"kind": "clothoid",
        "length": L, "k0": 1/m, "k1": 1/m}``.
    start : tuple
        Start pose (x, y, heading), m and rad.
    ds : float
        Grid spacing, m.
    """
    pieces = []  # (length, k0, k1)
    for seg in segments:
        kind = seg["kind"]
        if kind == "straight":
            pieces.append((float(seg["length"]), 0.0, 0.0))
        elif kind == "arc":
            R, ang = float(seg["radius"]), math.radians(float(seg["angle"]))
            k = math.copysign(1.0 / R, ang)
            pieces.append((abs(ang) * R, k, k))
        elif kind == "clothoid":
            pieces.append((float(seg["length"]), float(seg["k0"]), float(seg["k1"])))
        else:
            raise ValueError(f"segment kind {kind!r}: allowed are straight, arc, clothoid")
    if any(p[0] <= 0 for p in pieces):
        raise ValueError("every segment needs a positive length")
    total = sum(p[0] for p in pieces)
    edges = np.cumsum([0.0] + [p[0] for p in pieces])
    # grid with a point on every joint, so that jumps sit exactly on grid points
    s = np.unique(np.concatenate([_grid(total, ds), edges]))
    # piecewise-linear curvature; at a joint with a jump, the grid point is doubled so
    # that interpolation is exact on both sides
    ss, kk = [], []
    for j, (L, k0, k1) in enumerate(pieces):
        inside = s[(s >= edges[j]) & (s <= edges[j + 1])]
        ss.append(inside)
        kk.append(k0 + (k1 - k0) * (inside - edges[j]) / L)
    s_all, k_all = np.concatenate(ss), np.concatenate(kk)
    return Path.from_curvature(s_all, k_all, start, {"kind": "segments",
                                                      "segments": segments}, edges[1:-1])


def straight(length: float) -> Path:
    """A straight line of ``length`` m along +X."""
    return from_segments([{"kind": "straight", "length": length}])


def arc(radius: float, angle: float, lead_in: float = 0.0, transition: float = 0.0,
        lead_out: float = 0.0) -> Path:
    """Straight lead-in, optional clothoid transitions, an arc of ``angle`` deg.

    Parameters
    ----------
    radius : float
        Arc radius, m.
    angle : float
        Turned angle, deg (positive left).
    lead_in, lead_out : float
        Straight lengths before and after, m.
    transition : float
        Length of the clothoids into and out of the arc, m (0: curvature jumps).
    """
    k = math.copysign(1.0 / radius, angle)
    segs = []
    if lead_in > 0:
        segs.append({"kind": "straight", "length": lead_in})
    turned = math.radians(abs(angle))
    if transition > 0:
        # each clothoid turns kappa * transition / 2; the arc the rest
        turned -= abs(k) * transition
        if turned <= 0:
            raise ValueError("transition too long for the turn angle and radius")
        segs.append({"kind": "clothoid", "length": transition, "k0": 0.0, "k1": k})
    segs.append({"kind": "arc", "radius": radius,
                 "angle": math.copysign(math.degrees(turned), angle)})
    if transition > 0:
        segs.append({"kind": "clothoid", "length": transition, "k0": k, "k1": 0.0})
    if lead_out > 0:
        segs.append({"kind": "straight", "length": lead_out})
    p = from_segments(segs)
    return dataclasses.replace(p, description={"kind": "arc", "radius": radius, "angle": angle,
                                               "lead_in": lead_in, "transition": transition,
                                               "lead_out": lead_out})


def turn(radius: float, angle: float, lead_in: float, lead_out: float,
         transition: float | None = None) -> Path:
    """A turn (90 deg, U-turn, ...) with clothoid transitions of radius/3 by default."""
    transition = radius / 3 if transition is None else transition
    return arc(radius, angle, lead_in, transition, lead_out)


def lane_change(offset: float, length: float, lead_in: float = 0.0,
                lead_out: float = 0.0) -> Path:
    """A lane change of ``offset`` m (left +) over ``length`` m along X.

    The lateral position is the quintic smoothstep y = offset (10 u^3 - 15 u^4 + 6 u^5),
    u = X / length, whose curvature is zero at both ends; its curvature against arc
    length is tabulated and integrated (so the path is exactly the curvature profile).
    """
    n = 20000
    X = np.linspace(0.0, length, n + 1)
    u = X / length
    yp = offset / length * (30 * u**2 - 60 * u**3 + 30 * u**4)
    ypp = offset / length**2 * (60 * u - 180 * u**2 + 120 * u**3)
    kap = ypp / (1 + yp**2) ** 1.5
    sp = np.sqrt(1 + yp**2)
    s = np.concatenate([[0.0], np.cumsum(np.diff(X) * (sp[1:] + sp[:-1]) / 2)])
    parts_s, parts_k = [], []
    if lead_in > 0:
        parts_s.append(np.linspace(0, lead_in, min(MAX_GRID, max(2, int(lead_in / 0.01))))[:-1])
        parts_k.append(np.zeros_like(parts_s[-1]))
    parts_s.append(lead_in + s)
    parts_k.append(kap)
    if lead_out > 0:
        so = np.linspace(0, lead_out, min(MAX_GRID, max(2, int(lead_out / 0.01))))[1:]
        parts_s.append(lead_in + s[-1] + so)
        parts_k.append(np.zeros_like(so))
    return Path.from_curvature(np.concatenate(parts_s), np.concatenate(parts_k),
                               description={"kind": "lane_change", "offset": offset,
                                            "length": length, "lead_in": lead_in,
                                            "lead_out": lead_out})


def from_waypoints(points: ArrayLike, smoothing: float = 0.0) -> Path:
    """A smooth path through (or near) waypoints.

    A parametric cubic smoothing spline (SciPy ``make_smoothing_spline``; ``smoothing``
    0 interpolates) in chord length; its curvature is tabulated against arc length
    and integrated from the first waypoint with the spline's start heading.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Waypoints (m), at least 4, in driving order.
    smoothing : float
        Smoothing parameter lam of the spline (0: interpolate).
    """
    from scipy.interpolate import CubicSpline, make_smoothing_spline

    P = np.asarray(points, float)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) < 4:
        raise ValueError("waypoints need at least 4 points [x, y]")
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    if np.any(np.diff(chord) <= 0):
        raise ValueError("waypoints must be distinct and in order")
    if smoothing > 0:
        sx = make_smoothing_spline(chord, P[:, 0], lam=smoothing)
        sy = make_smoothing_spline(chord, P[:, 1], lam=smoothing)
    else:
        sx = CubicSpline(chord, P[:, 0], bc_type="natural")
        sy = CubicSpline(chord, P[:, 1], bc_type="natural")
    q = np.linspace(0.0, chord[-1], 20001)
    dx, dy = sx(q, 1), sy(q, 1)
    ddx, ddy = sx(q, 2), sy(q, 2)
    speed = np.hypot(dx, dy)
    if not np.all(speed > 1e-9 * max(1.0, chord[-1])):  # the spline stops: a reversal
        raise ValueError("the path's curvature is not finite: the waypoints reverse or "
                         "turn back on themselves")
    kap = (dx * ddy - dy * ddx) / speed**3
    s = np.concatenate([[0.0], np.cumsum(np.diff(q) * (speed[1:] + speed[:-1]) / 2)])
    start = (float(sx(0.0)), float(sy(0.0)), math.atan2(dy[0], dx[0]))
    return Path.from_curvature(s, kap, start, {"kind": "waypoints", "points": P.tolist(),
                                               "smoothing": smoothing})


def random_path(rng: np.random.Generator, k_max: float, scale: float = 1.0) -> Path:
    """A random path of the success suites (``benchmarks/bench_success.py``, ``bench_slopes``).

    A straight lead-in, then 2 to 4 pieces of clothoids, arcs and straights (a clothoid
    back to straight before a straight), back to straight at the end.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random numbers (the draw is a function of its state).
    k_max : float
        The largest curvature a clothoid reaches, 1/m.
    scale : float
        The pieces' lengths are those of the full-size vehicle times this (0.1 for the
        scale model), dimensionless.
    """
    segs: list[dict] = [{"kind": "straight", "length": 3.0 * scale}]
    k = 0.0
    for _ in range(rng.integers(2, 5)):
        kind = rng.choice(["clothoid", "arc", "straight"], p=[0.5, 0.3, 0.2])
        if kind == "clothoid":
            k1 = float(rng.uniform(-k_max, k_max))
            segs.append({"kind": "clothoid", "length": float(rng.uniform(4, 12)) * scale,
                         "k0": k, "k1": k1})
            k = k1
        elif kind == "arc" and abs(k) > 0.05 * k_max:
            ang = math.degrees(float(rng.uniform(4, 12)) * scale * abs(k))
            segs.append({"kind": "arc", "radius": 1 / abs(k), "angle": math.copysign(ang, k)})
        else:
            if abs(k) > 1e-12:  # back to straight first
                segs.append({"kind": "clothoid", "length": float(rng.uniform(4, 10)) * scale,
                             "k0": k, "k1": 0.0})
                k = 0.0
            segs.append({"kind": "straight", "length": float(rng.uniform(2, 8)) * scale})
    if abs(k) > 1e-12:
        segs.append({"kind": "clothoid", "length": 6.0 * scale, "k0": k, "k1": 0.0})
    segs.append({"kind": "straight", "length": 2.0 * scale})
    return from_segments(segs)


def path_from_spec(spec: dict) -> Path:
    """Build a path from a scenario's ``[path]`` table (validated by the loader).

    Keys by ``kind``: straight (length); arc (radius, angle, lead_in, transition,
    lead_out); turn90 and uturn (radius, lead_in, lead_out, transition, direction
    "left"/"right"); lane_change (offset, length, lead_in, lead_out); segments
    (segments = list of tables); waypoints (points = [[x, y], ...], smoothing).
    """
    kind = spec["kind"]
    sign = -1.0 if spec.get("direction", "left") == "right" else 1.0
    if kind == "straight":
        return straight(spec["length"])
    if kind == "arc":
        return arc(spec["radius"], spec["angle"], spec.get("lead_in", 0.0),
                   spec.get("transition", 0.0), spec.get("lead_out", 0.0))
    if kind in ("turn90", "uturn"):
        ang = sign * (90.0 if kind == "turn90" else 180.0)
        return turn(spec["radius"], ang, spec.get("lead_in", 5.0), spec.get("lead_out", 5.0),
                    spec.get("transition"))
    if kind == "lane_change":
        return lane_change(spec["offset"], spec["length"], spec.get("lead_in", 0.0),
                           spec.get("lead_out", 0.0))
    if kind == "segments":
        return from_segments(spec["segments"])
    if kind == "waypoints":
        return from_waypoints(spec["points"], spec.get("smoothing", 0.0))
    raise ValueError(f"path kind {kind!r}: allowed are {', '.join(PATH_KINDS)}")
