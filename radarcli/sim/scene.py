"""Simulated scenes: point scatterers, vehicles, guard rails, trajectories, amplitude models.

Frames and units
----------------
The world frame is fixed to the road at time 0: x forward (m), y left (m), ROS REP 103.
The host (and the radar at its origin, boresight +x) starts at the world origin and moves
along +x at ``host_speed_mps``. Every object's position and velocity are given in the world
frame, i.e. **absolute** (a car "at the same speed as the host" has ``vx_mps`` equal to the
host speed; a guard rail is static). The ground truth and the synthesised echoes use the
position **relative to the host** (the radar frame): range, azimuth (deg, positive to the
left) and radial velocity (m/s, > 0 receding) relative to the host.

Vehicles are reported at their reference point, the centre of the rear; their echo comes from
one scatterer there by default, or from several points given as offsets from it (world axes:
the offsets do not rotate during a lane change).

Visibility
----------
A target is *visible* at a time when its reference point is ahead of the radar (``x > 0`` in
the radar frame), inside the field of view (``|azimuth| <= fov_deg``) and nearer than the
maximum range (``MIN_RANGE_M <= range < max_range_m``, the end of the last range bin; nearer
than 1 cm is silent). Only visible targets are in the ground truth and only they echo; of a
visible target, the points that are themselves ahead, inside the field of view and in range
echo. So an object that leaves the range or the field of view, or that the host drives past,
goes silent and drops out of the truth; nothing in the truth has a range <= 0 or an azimuth
beyond ``fov_deg``.

Bounds: positions, offsets, extents and gaps within :data:`MAX_POSITION_M`, speeds within
:data:`MAX_SPEED_MPS`, radar cross-sections within :data:`MAX_RCS_DBSM`; anything beyond is a
:class:`~radarcli.errors.ScenarioError` when the scene is built.

A vehicle with ``min_gap_m`` that closes in on the host (slower than the host, ahead of it)
does not come nearer than that: it speeds up at :data:`GAP_ACCEL_MPS2` so that it reaches the
host's speed exactly ``min_gap_m`` ahead, and keeps that gap (as if it, or the host's cruise
control, kept a safe distance; the host and the rest of the scene are unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from radarcli.checks import invalid
from radarcli.errors import ScenarioError
from radarcli.products import TruthObject

AmplitudeModel = Literal["constant", "per-chirp", "per-cycle"]
"""Echo amplitude model of a scatterer.

``constant``: fixed amplitude, phase set by the range only.
``per-chirp``: multiplied by an independent unit-power complex Gaussian on every chirp
(uncorrelated waves across snapshots).
``per-cycle``: Swerling 1, one unit-power complex Gaussian per cycle, constant over its
chirps (echoes of different scatterers are coherent within a cycle).
"""

AMPLITUDE_CODES: dict[str, int] = {name: i for i, name in enumerate(get_args(AmplitudeModel))}

GAP_ACCEL_MPS2 = 1.0
"""Acceleration (m/s^2) with which a vehicle with ``min_gap_m`` matches the host's speed."""

# Bounds of a scene's values: generous for any road scene, far from where the radar equation
# (rcs / range**4) or the Doppler phases overflow float64.
MAX_POSITION_M = 100_000.0
"""Largest abs() of a position, offset, extent or gap (m): 100 km, beyond any radar's range."""
MAX_SPEED_MPS = 1000.0
"""Largest abs() of a speed, host or object, and of a lane change's peak lateral speed (m/s)."""
MAX_RCS_DBSM = 100.0
"""Largest abs() of a radar cross-section (dBsm): 1e10 m^2 (a large ship is about 1e6 m^2)."""
MIN_RANGE_M = 0.01
"""Scatterers nearer than this (m) are silent: inside any antenna's near field, and it keeps
the echo amplitude (``1 / range**2``) finite."""


def _check_finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value)):
            raise invalid(ScenarioError, owner, name, value, "must be a finite number")


#: The bound and unit of each bounded field (scene dataclasses and scenario keys alike).
BOUNDS: dict[str, tuple[float, str]] = {
    **{
        key: (MAX_POSITION_M, "m")
        for key in ("x_m", "y_m", "dx_m", "dy_m", "to_y_m", "x_start_m", "x_end_m", "min_gap_m")
    },
    **{key: (MAX_SPEED_MPS, "m/s") for key in ("vx_mps", "vy_mps", "speed_mps")},
    "rcs_dbsm": (MAX_RCS_DBSM, "dBsm"),
}


def in_bounds(key: str, value: float) -> bool:
    """``abs(value) <= bound`` of ``key`` in :data:`BOUNDS` (False for NaN)."""
    return abs(value) <= BOUNDS[key][0]


def bound_limit(key: str) -> str:
    """How ``key`` is bounded: ``must be a number in -1000..1000 m/s``."""
    bound, unit = BOUNDS[key]
    return f"must be a number in {-bound:g}..{bound:g} {unit}"


def _check_bounded(owner: str, **values: float) -> None:
    """Each value is finite and within its bound of :data:`BOUNDS`."""
    _check_finite(owner, **values)
    for name, value in values.items():
        if not in_bounds(name, value):
            raise invalid(ScenarioError, owner, name, value, bound_limit(name))


def _check_amplitude(owner: str, amplitude: str) -> None:
    if amplitude not in AMPLITUDE_CODES:
        limit = f"must be one of {', '.join(AMPLITUDE_CODES)}"
        raise invalid(ScenarioError, owner, "amplitude", amplitude, limit)


@dataclass(frozen=True)
class ConstantVelocity:
    """Straight-line motion: position ``(x_m, y_m)`` at time 0, velocity ``(vx_mps, vy_mps)``."""

    x_m: float
    y_m: float
    vx_mps: float = 0.0
    vy_mps: float = 0.0

    def __post_init__(self) -> None:
        values = {"x_m": self.x_m, "y_m": self.y_m, "vx_mps": self.vx_mps, "vy_mps": self.vy_mps}
        _check_bounded("trajectory", **values)

    def state(self, time_s: float) -> tuple[float, float, float, float]:
        """Return ``(x_m, y_m, vx_mps, vy_mps)`` in the world frame at ``time_s``."""
        return (
            self.x_m + self.vx_mps * time_s,
            self.y_m + self.vy_mps * time_s,
            self.vx_mps,
            self.vy_mps,
        )


@dataclass(frozen=True)
class LaneChange:
    """Constant forward speed with a smooth lateral move from ``y_m`` to ``to_y_m``.

    The lateral offset follows a raised cosine over ``[start_s, start_s + duration_s]``:
    ``y(t) = y_m + (to_y_m - y_m) (1 - cos(pi tau)) / 2``, ``tau`` clipped to 0..1.
    """

    x_m: float
    y_m: float
    vx_mps: float
    to_y_m: float
    start_s: float
    duration_s: float

    def __post_init__(self) -> None:
        _check_bounded(
            "lane change", x_m=self.x_m, y_m=self.y_m, vx_mps=self.vx_mps, to_y_m=self.to_y_m
        )
        _check_finite("lane change", start_s=self.start_s, duration_s=self.duration_s)
        if not self.duration_s > 0:
            raise invalid(
                ScenarioError, "lane change", "duration_s", self.duration_s, "must be > 0"
            )
        peak_mps = math.pi * abs(self.to_y_m - self.y_m) / (2.0 * self.duration_s)
        if not peak_mps <= MAX_SPEED_MPS:
            limit = (
                f"gives a peak lateral speed pi * |to_y_m - y_m| / (2 duration_s) = "
                f"{peak_mps:.3g} m/s above {MAX_SPEED_MPS:g} m/s"
            )
            raise invalid(ScenarioError, "lane change", "duration_s", self.duration_s, limit)

    def state(self, time_s: float) -> tuple[float, float, float, float]:
        """Return ``(x_m, y_m, vx_mps, vy_mps)`` in the world frame at ``time_s``."""
        tau = min(max((time_s - self.start_s) / self.duration_s, 0.0), 1.0)
        dy = self.to_y_m - self.y_m
        y = self.y_m + dy * (1.0 - math.cos(math.pi * tau)) / 2.0
        vy = (
            dy * math.pi / (2.0 * self.duration_s) * math.sin(math.pi * tau) if 0 < tau < 1 else 0.0
        )
        return self.x_m + self.vx_mps * time_s, y, self.vx_mps, vy


Trajectory = ConstantVelocity | LaneChange


@dataclass(frozen=True)
class ScatterPoint:
    """One scattering point of a vehicle: offset (m) from its reference point, RCS (dBsm)."""

    dx_m: float = 0.0
    dy_m: float = 0.0
    rcs_dbsm: float = 10.0

    def __post_init__(self) -> None:
        _check_bounded("vehicle point", dx_m=self.dx_m, dy_m=self.dy_m, rcs_dbsm=self.rcs_dbsm)


@dataclass(frozen=True)
class Target:
    """A tracked object: a point scatterer (one point) or a vehicle (one or more points).

    Parameters
    ----------
    object_id : str
        Name in the ground truth.
    trajectory : ConstantVelocity or LaneChange
        Motion of the reference point (world frame, absolute).
    points : tuple of ScatterPoint
        Scattering points relative to the reference point (default: one, at it, 10 dBsm).
    amplitude : {"constant", "per-chirp", "per-cycle"}
        Amplitude model of every point (independent draws per point).
    min_gap_m : float, optional
        Closest approach (m, along x) to the host from ahead; see the module docstring.
        None: no limit (an object the host catches up with is driven past).
    """

    object_id: str
    trajectory: Trajectory
    points: tuple[ScatterPoint, ...] = (ScatterPoint(),)
    amplitude: AmplitudeModel = "constant"
    min_gap_m: float | None = None

    def __post_init__(self) -> None:
        owner = f"object {self.object_id!r}"
        if not self.object_id:
            raise invalid(ScenarioError, "object", "id", "", "must be a non-empty string")
        _check_amplitude(owner, self.amplitude)
        if not self.points:
            raise invalid(ScenarioError, owner, "points", [], "needs at least one point")
        if self.min_gap_m is not None:
            self._check_min_gap(owner, self.min_gap_m)

    def _check_min_gap(self, owner: str, gap: float) -> None:
        _check_bounded(owner, min_gap_m=gap)
        if not gap > 0:
            raise invalid(ScenarioError, owner, "min_gap_m", gap, "must be > 0")
        x0 = self.trajectory.state(0.0)[0]  # the host is at the origin at t = 0
        if not x0 > gap:
            limit = f"must be less than its distance ahead of the host at t = 0 (x_m = {x0!r})"
            raise invalid(ScenarioError, owner, "min_gap_m", gap, limit)


@dataclass(frozen=True)
class GuardRail:
    """A static continuous structure parallel to the road: scatterers every ``spacing_m``.

    Points lie at ``y_m`` from ``x_start_m`` to ``x_end_m`` (world frame), each with
    ``rcs_dbsm``. Guard rails are not in the ground truth.
    """

    structure_id: str
    y_m: float
    x_start_m: float
    x_end_m: float
    spacing_m: float = 0.5
    rcs_dbsm: float = -10.0
    amplitude: AmplitudeModel = "constant"

    def __post_init__(self) -> None:
        owner = f"guard rail {self.structure_id!r}"
        _check_bounded(
            owner, y_m=self.y_m, x_start_m=self.x_start_m, x_end_m=self.x_end_m,
            rcs_dbsm=self.rcs_dbsm,
        )  # fmt: skip
        if not self.x_end_m > self.x_start_m:
            limit = f"must be > x_start_m ({self.x_start_m})"
            raise invalid(ScenarioError, owner, "x_end_m", self.x_end_m, limit)
        if not self.spacing_m > 0:
            raise invalid(ScenarioError, owner, "spacing_m", self.spacing_m, "must be > 0")
        if (self.x_end_m - self.x_start_m) / self.spacing_m > 200_000:
            limit = "gives more than 200000 points"
            raise invalid(ScenarioError, owner, "spacing_m", self.spacing_m, limit)
        _check_amplitude(owner, self.amplitude)

    def x_points_m(self) -> NDArray[np.float64]:
        """World x (m) of every point, shape (P,)."""
        n = math.floor((self.x_end_m - self.x_start_m) / self.spacing_m + 1e-9) + 1
        return self.x_start_m + self.spacing_m * np.arange(n, dtype=np.float64)


@dataclass(frozen=True)
class ScattererSet:
    """Every scatterer of a scene at one time, as arrays of shape (P,).

    ``range_m`` (m), ``azimuth_rad`` (rad, positive left), ``radial_velocity_mps`` (m/s,
    > 0 receding), ``rcs_dbsm`` (dBsm), ``amplitude_code`` (int, index into
    ``AmplitudeModel``), ``owner`` (index of the target, or -1 for structures).
    """

    range_m: NDArray[np.float64]
    azimuth_rad: NDArray[np.float64]
    radial_velocity_mps: NDArray[np.float64]
    rcs_dbsm: NDArray[np.float64]
    amplitude_code: NDArray[np.int64]
    owner: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.range_m.shape[0])


def _polar(
    dx: NDArray[np.float64],
    dy: NDArray[np.float64],
    dvx: NDArray[np.float64],
    dvy: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    rng = np.hypot(dx, dy)
    az = np.arctan2(dy, dx)
    safe = np.where(rng > 0, rng, 1.0)
    vr = np.where(rng > 0, (dx * dvx + dy * dvy) / safe, 0.0)
    return rng, az, vr


@dataclass(frozen=True)
class Scene:
    """Host motion, tracked targets and static structures.

    ``fov_deg``: the half-angle (deg) of the field of view; echoes come only from scatterers
    ahead with ``|azimuth| <= fov_deg`` (the antenna pattern). Targets outside it, behind the
    radar or beyond the maximum range are not visible: silent and not in the truth (see the
    module docstring).
    """

    host_speed_mps: float = 0.0
    targets: tuple[Target, ...] = ()
    rails: tuple[GuardRail, ...] = ()
    fov_deg: float = 60.0
    _rail_x: tuple[NDArray[np.float64], ...] = field(
        default=(), init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        _check_bounded("host", speed_mps=self.host_speed_mps)
        if not 0 < self.fov_deg <= 90:
            raise invalid(ScenarioError, "scene", "fov_deg", self.fov_deg, "must be in (0, 90]")
        ids = [t.object_id for t in self.targets]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ScenarioError(f"scene: object id {dup[0]!r} is used more than once")
        object.__setattr__(self, "_rail_x", tuple(r.x_points_m() for r in self.rails))

    def target_state(self, target: Target, time_s: float) -> tuple[float, float, float, float]:
        """``(x_m, y_m, vx_mps, vy_mps)`` of ``target`` in the world frame at ``time_s`` (s).

        Its trajectory's state, except that a vehicle with ``min_gap_m`` closing in on the
        host from ahead speeds up at ``GAP_ACCEL_MPS2`` to the host's speed and then stays
        ``min_gap_m`` ahead (the trajectories' forward speed is constant, so the relative
        motion is: closing at ``c`` m/s, a constant-acceleration ramp of ``c / a`` s that
        covers ``c**2 / (2 a)`` m, then at rest relative to the host).
        """
        x, y, vx, vy = target.trajectory.state(time_s)
        gap = target.min_gap_m
        closing = self.host_speed_mps - vx  # m/s, > 0 when the host catches up
        if gap is None or not closing > 0:
            return x, y, vx, vy
        x0 = target.trajectory.state(0.0)[0]  # the host is at the origin at t = 0
        brake_m = closing**2 / (2.0 * GAP_ACCEL_MPS2)
        if x0 - gap >= brake_m:
            accel, start_s = GAP_ACCEL_MPS2, (x0 - gap - brake_m) / closing
        else:  # too close already at t = 0: a harder ramp from t = 0 that ends at the gap
            accel, start_s = closing**2 / (2.0 * (x0 - gap)), 0.0
        tau = time_s - start_s
        if not tau > 0:
            return x, y, vx, vy
        if tau >= closing / accel:
            dx, dvx = gap, 0.0
        else:
            dx = x0 - closing * start_s - closing * tau + accel * tau**2 / 2.0
            dvx = -closing + accel * tau
        host_x = self.host_speed_mps * time_s
        return host_x + dx, y, self.host_speed_mps + dvx, vy

    def _reference(self, time_s: float) -> list[tuple[TruthObject, float]]:
        """Every target's reference point in the radar frame, with its azimuth in rad."""
        out = []
        for t in self.targets:
            x, y, vx, vy = self.target_state(t, time_s)
            dx, dy = x - self.host_speed_mps * time_s, y
            r, az, vr = _polar(
                np.array([dx]), np.array([dy]), np.array([vx - self.host_speed_mps]), np.array([vy])
            )
            obj = TruthObject(t.object_id, dx, dy, float(r[0]), math.degrees(az[0]), float(vr[0]))
            out.append((obj, float(az[0])))
        return out

    def _visible(self, obj: TruthObject, azimuth_rad: float, max_range_m: float) -> bool:
        return (
            obj.x_m > 0
            and abs(azimuth_rad) <= math.radians(self.fov_deg)
            and MIN_RANGE_M <= obj.range_m < max_range_m
        )

    def states(self, time_s: float) -> tuple[TruthObject, ...]:
        """Every target at ``time_s`` (s) in the radar frame, visible or not."""
        return tuple(obj for obj, _ in self._reference(time_s))

    def truth(self, time_s: float, *, max_range_m: float = math.inf) -> tuple[TruthObject, ...]:
        """Ground truth at ``time_s`` (s): the visible targets, in the radar frame.

        A target is visible when its reference point is ahead (``x_m > 0``), inside the field
        of view and nearer than ``max_range_m`` (m); the others are left out.
        """
        return tuple(
            obj for obj, az in self._reference(time_s) if self._visible(obj, az, max_range_m)
        )

    def scatterers(self, time_s: float, *, max_range_m: float = math.inf) -> ScattererSet:
        """Every scatterer that echoes at ``time_s`` (s).

        Points behind the radar, outside the field of view or beyond ``max_range_m`` (m) are
        dropped (beyond it the receiver's anti-alias filter removes them), and so are all the
        points of a target that is not visible (see :meth:`truth`).
        """
        host_x = self.host_speed_mps * time_s
        cols: dict[str, list[NDArray[np.float64]]] = {k: [] for k in ("dx", "dy", "dvx", "dvy")}
        rcs: list[NDArray[np.float64]] = []
        code: list[NDArray[np.int64]] = []
        owner: list[NDArray[np.int64]] = []
        live: list[NDArray[np.bool_]] = []  # the owner is visible (rails: always)
        ref = self._reference(time_s) if self.targets else []
        for i, t in enumerate(self.targets):
            x, y, vx, vy = self.target_state(t, time_s)
            n = len(t.points)
            cols["dx"].append(np.array([x - host_x + p.dx_m for p in t.points]))
            cols["dy"].append(np.array([y + p.dy_m for p in t.points]))
            cols["dvx"].append(np.full(n, vx - self.host_speed_mps))
            cols["dvy"].append(np.full(n, vy))
            rcs.append(np.array([p.rcs_dbsm for p in t.points]))
            code.append(np.full(n, AMPLITUDE_CODES[t.amplitude], dtype=np.int64))
            owner.append(np.full(n, i, dtype=np.int64))
            live.append(np.full(n, self._visible(*ref[i], max_range_m), dtype=bool))
        for rail, xs in zip(self.rails, self._rail_x, strict=True):
            n = xs.shape[0]
            cols["dx"].append(xs - host_x)
            cols["dy"].append(np.full(n, rail.y_m))
            cols["dvx"].append(np.full(n, -self.host_speed_mps))
            cols["dvy"].append(np.zeros(n))
            rcs.append(np.full(n, rail.rcs_dbsm))
            code.append(np.full(n, AMPLITUDE_CODES[rail.amplitude], dtype=np.int64))
            owner.append(np.full(n, -1, dtype=np.int64))
            live.append(np.ones(n, dtype=bool))
        if not rcs:
            empty = np.zeros(0)
            return ScattererSet(
                empty, empty, empty, empty, empty.astype(np.int64), empty.astype(np.int64)
            )
        dx, dy, dvx, dvy = (np.concatenate(cols[k]) for k in ("dx", "dy", "dvx", "dvy"))
        r, az, vr = _polar(dx, dy, dvx, dvy)
        keep = (dx > 0) & (np.abs(az) <= math.radians(self.fov_deg))
        keep &= (r >= MIN_RANGE_M) & (r < max_range_m)
        keep &= np.concatenate(live)
        return ScattererSet(
            range_m=r[keep],
            azimuth_rad=az[keep],
            radial_velocity_mps=vr[keep],
            rcs_dbsm=np.concatenate(rcs)[keep],
            amplitude_code=np.concatenate(code)[keep],
            owner=np.concatenate(owner)[keep],
        )
