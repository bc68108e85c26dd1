"""Abstract bases of the simulated Robotarium, one per API generation.

- :class:`RobotariumABC` is the v1 base (``rps.robotarium_abc.RobotariumABC``):
  physical constants as instance attributes, ``r.poses``, ``r.axes``,
  ``r.figure``, axle length 0.105 m, abstract ``get_poses`` and ``step``.
- :class:`ARobotarium` is the v2 base (``rps.robotarium_abc.ARobotarium``):
  constants as class attributes (``TIME_STEP`` ...), private state
  (``_poses``, ``_axes_handle``, ``_fig`` ...), axle length 0.11 m, the
  sensor models, abstract ``get_poses``, ``initialize``, ``step``, ``debug``.

Concrete simulators live in :mod:`rps_compat.robotarium`.

The axle length follows the generation a script asked for: a v1 script
thresholds and integrates with L = 0.105 m, a v2 script with L = 0.11 m, so each
sees the wheel saturation its own server applied (e.g. (0.1, 5.0) becomes
(0.01875, 3.4524) in v1 and (0.0125, 3.409) in v2).

Differences from the originals (none observable by a working script):

- v1: the error dictionary belongs to the instance (the original's mutable
  default argument shared it between every Robotarium in the process);
  ``initial_conditions`` is copied (as float) instead of aliased, so stepping
  never changes the caller's array and an integer array no longer truncates
  the simulation; ``get_poses()`` returns a copy (the original returned its
  internal array, which a script could corrupt by writing into it).
- v1: the figure is created as in the original (always, so ``r.axes`` exists),
  but with ``show_figure=False`` it is never drawn, and on a non-interactive
  backend (Agg) ``step()`` only moves the artists; the canvas renders when the
  figure is saved.
- v2: the per-step sensor models draw from :func:`rps_compat.api.rng`.
- Both: the per-step check the originals call ``_validate(errors)`` is
  ``_count_violations(errors)`` here, since it rejects nothing and returns the
  counts (one meaning per name: a ``validate`` in this project raises on bad
  input); it is private in both, so no script calls it.
"""

from __future__ import annotations

import os
import time
from abc import ABC, abstractmethod

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patches as mpatches
from matplotlib.transforms import Affine2D

from rps_compat import _kinematics as kin
from rps_compat import _star
from rps_compat.api import rng
from rps_compat.utilities import sensors as _sensors


def _canvas_is_interactive(fig) -> bool:
    """True for GUI canvases; Agg/PDF/SVG canvases declare no interactive framework."""
    return getattr(fig.canvas, "required_interactive_framework", None) is not None


def _wait_for_real_time(previous: float, dt: float) -> float:
    """Sleep until ``previous + dt`` (s, perf_counter clock); return the new sync time.

    ``RPS_COMPAT_REAL_TIME=0`` turns pacing off for the whole process (verification
    runs, CI) without editing a script that asks for ``sim_in_real_time=True``.
    """
    if os.environ.get("RPS_COMPAT_REAL_TIME", "1").strip().lower() in ("0", "false", "no"):
        return time.perf_counter()
    target = previous + dt
    now = time.perf_counter()
    if now < target:
        time.sleep(target - now)
        now = time.perf_counter()
    return now


# ---------------------------------------------------------------------------
# v1
# ---------------------------------------------------------------------------


class RobotariumABC(ABC):
    """v1 base: state, constants, kinematics helpers, validation and the figure.

    Parameters
    ----------
    number_of_robots : int
        1 <= N <= 50.
    show_figure : bool
        Redraw the figure every step.
    sim_in_real_time : bool
        Pace steps at ``time_step`` = 0.033 s of wall-clock time.
    initial_conditions : numpy.ndarray
        3xN poses (m, m, rad); empty (default) draws random ones with
        ``generate_initial_conditions(N, spacing=0.2, width=2.5, height=1.5)``.
    """

    _api_generation = "v1"

    def __init__(
        self,
        number_of_robots: int = -1,
        show_figure: bool = True,
        sim_in_real_time: bool = True,
        initial_conditions: np.ndarray = np.array([]),  # noqa: B008 (never mutated)
    ):
        n = number_of_robots
        assert isinstance(n, int) and not isinstance(n, bool), (
            "The number of robots used argument (number_of_robots) provided to create the "
            f"Robotarium object must be an integer type. Received type {type(n).__name__}."
        )
        assert isinstance(initial_conditions, np.ndarray), (
            "The initial conditions array argument (initial_conditions) provided to create the "
            "Robotarium object must be a numpy ndarray. Received type "
            f"{type(initial_conditions).__name__}."
        )
        assert isinstance(show_figure, bool), (
            "The display figure window argument (show_figure) provided to create the Robotarium "
            f"object must be boolean type. Received type {type(show_figure).__name__}."
        )
        assert isinstance(sim_in_real_time, bool), (
            "The simulation running at 0.033s per loop (sim_real_time) provided to create the "
            "Robotarium object must be boolean type. Received type "
            f"{type(sim_in_real_time).__name__}."
        )
        assert 0 <= n <= 50, (
            f"Requested number of robots (number_of_robots) must be between 0 and 50. Received {n}."
        )
        if initial_conditions.size > 0:
            assert initial_conditions.shape == (3, n), (
                "Initial conditions provided when creating the Robotarium object must of size "
                f"3xN, where N is the number of robots used. Expected a 3 x {n} array but "
                f"received a {' x '.join(map(str, initial_conditions.shape))} array."
            )

        self.number_of_robots = n
        self.show_figure = show_figure
        self.sim_in_real_time = sim_in_real_time

        # Physical constants (v1 names, instance attributes).
        self.time_step = 0.033
        self.robot_diameter = 0.11
        self.wheel_radius = 0.016
        self.base_length = 0.105
        self.max_linear_velocity = 0.2
        self.max_angular_velocity = (
            2
            * (self.wheel_radius / self.robot_diameter)
            * (self.max_linear_velocity / self.wheel_radius)
        )
        self.max_wheel_velocity = self.max_linear_velocity / self.wheel_radius
        self.robot_radius = self.robot_diameter / 2
        self.robot_length = 0.095
        self.robot_width = 0.09
        self.collision_offset = 0.025
        self.collision_diameter = 0.135
        self.boundaries = [-1.6, -1, 3.2, 2]

        if initial_conditions.size == 0:
            from rps_compat.utilities.misc import generate_initial_conditions

            initial_conditions = generate_initial_conditions(n, spacing=0.2, width=2.5, height=1.5)
        self.initial_conditions = np.array(initial_conditions, dtype=float)
        self.poses = self.initial_conditions.copy()
        self.velocities = np.zeros((2, n))

        # Unused placeholders kept because scripts may read them.
        self.left_led_commands: list = []
        self.right_led_commands: list = []
        self.file_path = None
        self.current_file_size = 0
        self.base_patches: list = []

        self._errors: dict = {}
        self._iterations = 0
        self._called_step_already = True
        self._checked_poses_already = False
        self.previous_render_time = time.perf_counter()

        self._init_figure_v1()

    # -- kinematics ---------------------------------------------------------

    def _uni_to_diff(self, dxu: np.ndarray) -> np.ndarray:
        """(v, ω) -> wheel speeds (rad/s), L = 0.105 m."""
        return kin.uni_to_diff(dxu, self.wheel_radius, self.base_length)

    def _diff_to_uni(self, dxdd: np.ndarray) -> np.ndarray:
        """Wheel speeds (rad/s) -> (v, ω), L = 0.105 m."""
        return kin.diff_to_uni(dxdd, self.wheel_radius, self.base_length)

    def _threshold(self, dxu: np.ndarray, wheels: np.ndarray | None = None) -> np.ndarray:
        """Per-wheel clip to ±12.5 rad/s, returned as (v, ω).

        ``wheels``: ``dxu``'s wheel speeds when the caller has them (step() computes
        them once for this and the actuator count); they are clipped in place.
        """
        if wheels is None:
            wheels = self._uni_to_diff(dxu)
        return kin.threshold_wheels(
            wheels, self.wheel_radius, self.base_length, self.max_wheel_velocity
        )

    def _count_violations(
        self, errors: dict | None = None, wheels: np.ndarray | None = None
    ) -> dict:
        """Count this step's violations into ``errors`` (default: this instance's dict).

        Boundary and collision counts are per robot (``errors["boundary"][i]``,
        ``errors["collision"][i]``; a colliding pair counts for both robots);
        ``errors["actuator"]`` counts steps with any wheel over the limit.
        ``wheels``: the command's wheel speeds if the caller has them (not modified).
        """
        if errors is None:
            errors = self._errors
        p, dxu = self.poses, self.velocities
        if kin.any_outside(p):
            outside = kin.outside_boundaries(p)
            counts = errors.setdefault("boundary", {})
            for i in np.flatnonzero(outside).tolist():
                counts[i] = counts.get(i, 0) + 1
            errors["boundary_string"] = "iteration(s) robots were outside the boundaries."
        per_robot = kin.collisions_per_robot(p, self.collision_offset, self.collision_diameter)
        if per_robot is not None:
            counts = errors.setdefault("collision", {})
            for i in np.flatnonzero(per_robot).tolist():
                counts[i] = counts.get(i, 0) + int(per_robot[i])
            errors["collision_string"] = "iteration(s) where robots collided."
        if wheels is None:
            wheels = self._uni_to_diff(dxu)
        if np.count_nonzero(np.abs(wheels) > self.max_wheel_velocity):
            errors["actuator"] = errors.get("actuator", 0) + 1
            errors["actuator_string"] = (
                "iteration(s) where the actuator limits of at least one robot were exceeded "
                "and thresholded to their maximum rotational velocity."
            )
        return errors

    # -- figure -------------------------------------------------------------

    def _init_figure_v1(self) -> None:
        # The original always builds the figure (scripts draw on r.axes even with
        # show_figure=False); building it is a one-off cost, drawing is per step.
        self.figure, self.axes = plt.subplots()
        self.axes.set_axis_off()
        self.axes.set_xlim(-1.7, 1.7)
        self.axes.set_ylim(-1.1, 1.1)
        self.figure.subplots_adjust(left=-0.03, right=1.03, bottom=-0.03, top=1.03)
        b = self.boundaries
        self.axes.add_patch(mpatches.Rectangle((b[0], b[1]), b[2], b[3], fill=False))

        self.chassis_patches: list[mpatches.Patch] = []
        self.left_wheel_patches: list[mpatches.Patch] = []
        self.right_wheel_patches: list[mpatches.Patch] = []
        self.left_led_patches: list[mpatches.Patch] = []
        self.right_led_patches: list[mpatches.Patch] = []
        self._robot_transforms = []
        L, W = self.robot_length, self.robot_width
        for _ in range(self.number_of_robots):
            tf = Affine2D()
            full = tf + self.axes.transData
            parts = (
                (
                    self.chassis_patches,
                    mpatches.Rectangle((-L / 2, -W / 2), L, W, facecolor="#FFD700", edgecolor="k"),
                ),
                (self.left_wheel_patches, mpatches.Circle((0.0, W / 2), 0.02, facecolor="k")),
                (self.right_wheel_patches, mpatches.Circle((0.0, -W / 2), 0.02, facecolor="k")),
                (self.left_led_patches, mpatches.Circle((L / 3, W / 4), 0.0095, fill=False)),
                (self.right_led_patches, mpatches.Circle((L / 3, -W / 4), 0.0095, fill=False)),
            )
            for store, patch in parts:
                patch.set_transform(full)
                self.axes.add_patch(patch)
                store.append(patch)
            self._robot_transforms.append(tf)
        self._move_robot_artists()
        if self.show_figure and _canvas_is_interactive(self.figure):
            plt.ion()
            plt.show()

    def _move_robot_artists(self) -> None:
        for tf, (x, y, th) in zip(self._robot_transforms, self.poses.T.tolist()):
            tf.clear().rotate(th).translate(x, y)

    def _redraw_v1(self) -> None:
        self._move_robot_artists()
        if _canvas_is_interactive(self.figure):
            self.figure.canvas.draw_idle()
            self.figure.canvas.flush_events()

    @abstractmethod
    def get_poses(self) -> np.ndarray:
        """3xN poses (m, m, rad)."""

    @abstractmethod
    def step(self) -> None:
        """Advance the simulation one time step."""


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


class ARobotarium(ABC):
    """v2 base: class constants, state, sensors, validation and the figure.

    Parameters
    ----------
    number_of_robots : int
    show_figure, sim_in_real_time, use_distance_sensors : bool
    initial_conditions : numpy.ndarray
        3xN staging poses the simulation starts from (m, m, rad).
    obstacles : (M, 2, 2) array or None
        Line segments seen by the distance sensors and drawn (m).
    show_arena_boundaries, show_robot_patches, show_distance_endpoints,
    show_distance_rays, show_obstacles : bool
        What the figure draws.
    """

    _api_generation = "v2"
    #: this run's violation counts (_count_violations); the v2 simulator's __init__ sets it
    _errors: dict

    TIME_STEP = 0.033
    MAX_LINEAR_VELOCITY = 0.2
    ROBOT_DIAMETER = 0.11
    WHEEL_RADIUS = 0.016
    BASE_LENGTH = 0.11
    COLLISION_DIAMETER = 0.135
    COLLISION_OFFSET = 0.025
    BOUNDARIES = np.array([-1.6, 1.6, -1.0, 1.0])
    CENTER_OFFSET = 0.01
    MAX_WHEEL_VELOCITY = MAX_LINEAR_VELOCITY / WHEEL_RADIUS
    MAX_ANGULAR_VELOCITY = (
        2 * (WHEEL_RADIUS / ROBOT_DIAMETER) * (MAX_LINEAR_VELOCITY / WHEEL_RADIUS)
    )
    DISTANCE_SENSOR_RANGE = 1.2
    DISTANCE_SENSOR_ERROR = 0.03
    DISTANCE_SENSOR_DROPOUT_PROB = 0.035
    DISTANCE_SENSOR_OUTLIER_PROB = 0.014
    DISTANCE_SENSORS_ORIENTATION = np.array(
        [
            [-0.04, 0.0, 0.04, 0.05, 0.04, 0.0, -0.04],
            [0.04, 0.06, 0.05, 0.0, -0.05, -0.06, -0.04],
            [np.pi, np.pi / 2, np.pi / 4, 0.0, -np.pi / 4, -np.pi / 2, -np.pi],
        ]
    )
    ENCODER_COUNTS_PER_REVOLUTION = 28
    MOTOR_GEAR_RATIO = 100.37
    ENCODER_NOISE_STD = 0.25
    IMU_ORIENTATION = np.array([0.0594 - 0.00319, 0.0344628 - 0.0475, 0.0])
    ACCELEROMETER_NOISE_STDS = np.array([0.012929, 0.012127, 0.052979])
    GYRO_NOISE_STDS = np.array([0.001663, 0.001216, 0.002372])
    MAGNETOMETER_NOISE_STDS = np.array([3.275843, 2.365798, 5.232685])
    MAGNETOMETER_Z_AVG = -39.8594
    MAGNETOMETER_XY_AVG = 6.0712
    ORIENTATION_NOISE_STD = 0.310830
    GRAVITY = 9.81

    def __init__(
        self,
        number_of_robots: int = -1,
        show_figure: bool = True,
        sim_in_real_time: bool = True,
        initial_conditions: np.ndarray = np.array([]),  # noqa: B008 (never mutated)
        use_distance_sensors: bool = False,
        obstacles: np.ndarray | None = None,
        show_arena_boundaries: bool = True,
        show_robot_patches: bool = True,
        show_distance_endpoints: bool = True,
        show_distance_rays: bool = False,
        show_obstacles: bool = True,
    ):
        n = number_of_robots
        assert 0 <= n <= 50, f"Number of robots must be >= 0 and <= 50. Got {n}."
        self.number_of_robots = n
        self.show_figure = show_figure
        self._sim_in_real_time = sim_in_real_time
        self.use_distance_sensors = use_distance_sensors
        self.obstacles = obstacles
        self.show_arena_boundaries = show_arena_boundaries
        self.show_robot_patches = show_robot_patches
        self.show_distance_endpoints = show_distance_endpoints
        self.show_distance_rays = show_distance_rays
        self.show_obstacles = show_obstacles

        self._poses = np.array(initial_conditions, dtype=float).copy()
        self._velocities = np.zeros((2, n))
        self._velocities_old = np.zeros((2, n))
        self._distances = np.full((7, n), np.nan)
        self._accelerations = np.zeros((3, n))
        self._orientations = np.zeros(n)
        self._magnetic_fields = np.zeros((3, n))
        self._gyros = np.zeros((3, n))
        self._encoders = np.zeros((2, n))
        self._initial_encoders = np.zeros((2, n))
        self._leds = np.zeros((3, n))
        if use_distance_sensors:
            self._distance_endpoints = np.full((2, 7, n), np.nan)
        self._colormap = matplotlib.colormaps["tab20"]
        self._robot_handle: list = []
        if show_figure:
            self._initialize_visualization()
        self.initializing = True

    # -- kinematics ---------------------------------------------------------

    def _uni_to_diff(self, dxu: np.ndarray) -> np.ndarray:
        """(v, ω) -> wheel speeds (rad/s), L = 0.11 m."""
        return kin.uni_to_diff(dxu, self.WHEEL_RADIUS, self.BASE_LENGTH)

    def _diff_to_uni(self, dxdd: np.ndarray) -> np.ndarray:
        """Wheel speeds (rad/s) -> (v, ω), L = 0.11 m."""
        return kin.diff_to_uni(dxdd, self.WHEEL_RADIUS, self.BASE_LENGTH)

    def _threshold(self, dxu: np.ndarray) -> np.ndarray:
        """Per-wheel clip to ±12.5 rad/s, returned as (v, ω)."""
        return kin.threshold(dxu, self.WHEEL_RADIUS, self.BASE_LENGTH, self.MAX_WHEEL_VELOCITY)

    def _count_violations(self, errors: dict | None = None) -> dict:
        """Count this step's violations (v2 counting).

        ``robots_outside_boundaries``: steps with any centre outside the arena;
        ``robots_too_close``: colliding pairs summed over steps (pair-steps);
        ``exceeded_actuator_limits``: steps with any wheel over the limit.
        """
        if errors is None:
            errors = self._errors
        if kin.outside_boundaries(self._poses).any():
            errors["robots_outside_boundaries"] = errors.get("robots_outside_boundaries", 0) + 1
        n_pairs = int(
            kin.close_pairs(self._poses, self.COLLISION_OFFSET, self.COLLISION_DIAMETER).sum()
        )
        if n_pairs:
            errors["robots_too_close"] = errors.get("robots_too_close", 0) + n_pairs
        if kin.exceeds_actuators(
            self._velocities, self.WHEEL_RADIUS, self.BASE_LENGTH, self.MAX_WHEEL_VELOCITY
        ):
            errors["exceeded_actuator_limits"] = errors.get("exceeded_actuator_limits", 0) + 1
        return errors

    # -- sensors (public but internal, called by step) -----------------------

    def simulate_encoder_readings(self) -> None:
        """Accumulate noisy wheel-encoder counts for the thresholded commands."""
        phi = self._uni_to_diff(self._velocities)
        delta = (
            phi
            * self.TIME_STEP
            * self.ENCODER_COUNTS_PER_REVOLUTION
            * self.MOTOR_GEAR_RATIO
            / (2 * np.pi)
        )
        std = self.ENCODER_NOISE_STD * np.sqrt(np.maximum(np.abs(delta), 1.0))
        self._encoders += np.round(delta + std * rng().standard_normal(delta.shape))

    def simulate_accelerations(self) -> None:
        """Body-frame acceleration of the IMU (m/s²), x forward, y left, z up.

        As on the v2 server, the linear and angular accelerations are taken as zero
        (its "previous velocity" buffer is overwritten before the difference), so
        the reading is the centripetal term at the IMU offset, gravity and noise.
        """
        w2 = self._velocities[1] ** 2
        n = self.number_of_robots
        acc = self.ACCELEROMETER_NOISE_STDS[:, None] * rng().standard_normal((3, n))
        acc[0] -= w2 * self.IMU_ORIENTATION[0]
        acc[1] -= w2 * self.IMU_ORIENTATION[1]
        acc[2] -= self.GRAVITY
        self._accelerations = acc

    def simulate_gyros(self) -> None:
        """Angular rates (0, 0, ω) + noise, rad/s."""
        gyro = self.GYRO_NOISE_STDS[:, None] * rng().standard_normal((3, self.number_of_robots))
        gyro[2] += self._velocities[1]
        self._gyros = gyro

    def simulate_magnetometers(self) -> None:
        """Magnetic field (µT): (B cos θ, -B sin θ, Bz) + noise."""
        th = self._poses[2]
        mag = self.MAGNETOMETER_NOISE_STDS[:, None] * rng().standard_normal(
            (3, self.number_of_robots)
        )
        mag[0] += self.MAGNETOMETER_XY_AVG * np.cos(th)
        mag[1] -= self.MAGNETOMETER_XY_AVG * np.sin(th)
        mag[2] += self.MAGNETOMETER_Z_AVG
        self._magnetic_fields = mag

    def simulate_orientations(self) -> None:
        """Fused yaw in degrees, [0, 360), with Gaussian noise."""
        deg = np.degrees(self._poses[2]) + self.ORIENTATION_NOISE_STD * rng().standard_normal(
            self.number_of_robots
        )
        self._orientations = np.mod(deg, 360.0)

    def _simulate_distance_sensors(self) -> None:
        self._distances = _sensors.simulate_distance_sensors(
            self._poses,
            self.obstacles,
            self.DISTANCE_SENSORS_ORIENTATION,
            self.ROBOT_DIAMETER,
            self.CENTER_OFFSET,
            self.DISTANCE_SENSOR_RANGE,
            self.DISTANCE_SENSOR_ERROR,
            self.DISTANCE_SENSOR_DROPOUT_PROB,
            self.DISTANCE_SENSOR_OUTLIER_PROB,
            rng=rng(),
        )
        self._calculate_endpoints()

    def _calculate_endpoints(self) -> None:
        """World-frame ray endpoints (2x7xN) from the unshifted pose; NaN without a reading."""
        origins, directions = _sensors.ray_geometry(self._poses, self.DISTANCE_SENSORS_ORIENTATION)
        d = self._distances  # (7, N)
        ends = origins + np.where(d >= 0, d, np.nan)[..., None] * directions  # (7, N, 2)
        self._distance_endpoints = np.moveaxis(ends, -1, 0)

    # -- getters -------------------------------------------------------------

    def get_distances(self) -> np.ndarray:
        """7xN distance readings (m): -1 no detection; NaN before the first step or if off."""
        return self._distances.copy()

    def get_distance_endpoints(self) -> np.ndarray:
        """2x7xN world-frame endpoints (m), NaN where there is no reading.

        Raises AttributeError when ``use_distance_sensors`` is False (as in v2).
        """
        return self._distance_endpoints.copy()

    def get_accelerations(self) -> np.ndarray:
        """3xN body-frame accelerations, m/s²."""
        return self._accelerations.copy()

    def get_gyros(self) -> np.ndarray:
        """3xN angular rates, rad/s."""
        return self._gyros.copy()

    def get_magnetic_fields(self) -> np.ndarray:
        """3xN magnetic field, µT."""
        return self._magnetic_fields.copy()

    def get_orientations(self) -> np.ndarray:
        """(N,) yaw in degrees, [0, 360)."""
        return self._orientations.copy()

    def get_encoders(self) -> np.ndarray:
        """2xN int32 cumulative encoder counts (left row, right row), since construction."""
        return (self._encoders - self._initial_encoders).astype(np.int32)

    def robot_colormap(self):
        """The matplotlib "tab20" colormap used for per-robot colours."""
        return self._colormap

    # -- figure -------------------------------------------------------------

    def _initialize_visualization(self) -> None:
        from rps_compat.patch_creation.gternal_patch import GTERNALRobotPatch, gternal_patch

        pad = 0.05
        b = self.BOUNDARIES
        w, h = b[1] - b[0] + 2 * pad, b[3] - b[2] + 2 * pad
        self._fig, self._axes_handle = plt.subplots(figsize=(w * 2.5, h * 2.5))
        ax = self._axes_handle
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_xlim(b[0] - pad, b[1] + pad)
        ax.set_ylim(b[2] - pad, b[3] + pad)
        self._fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.99)
        if self.show_arena_boundaries:
            ax.add_patch(
                mpatches.Rectangle(
                    (b[0], b[2]), b[1] - b[0], b[3] - b[2], fill=False, edgecolor="k", linewidth=2
                )
            )
        if self.show_obstacles and self.obstacles is not None and np.size(self.obstacles):
            from matplotlib.collections import LineCollection

            segs = np.asarray(self.obstacles, dtype=float).reshape(-1, 2, 2)
            # one (2, 2) array per segment: the list the stubs ask for
            ax.add_collection(LineCollection(list(segs), colors="0.5", linewidths=4))
        if self.show_robot_patches:
            template = gternal_patch()
            self._robot_handle = [
                GTERNALRobotPatch(ax, self._poses[:, i], template)
                for i in range(self.number_of_robots)
            ]
        self._endpoint_handle = None
        self._ray_handle = None
        if self.use_distance_sensors:
            colours = (
                np.repeat([self._colormap(i % 20) for i in range(self.number_of_robots)], 7, axis=0)
                if self.number_of_robots
                else np.zeros((0, 4))
            )
            if self.show_distance_endpoints:
                self._endpoint_handle = ax.scatter(
                    np.full(7 * self.number_of_robots, np.nan),
                    np.full(7 * self.number_of_robots, np.nan),
                    s=50,
                    c=colours,
                    zorder=4,
                )
            if self.show_distance_rays:
                from matplotlib.collections import LineCollection

                self._ray_handle = LineCollection([], linewidths=0.5, colors=colours, zorder=1)
                ax.add_collection(self._ray_handle)
        if _canvas_is_interactive(self._fig):
            plt.ion()
            plt.show()

    def _draw_robots(self) -> None:
        for i, patch in enumerate(self._robot_handle):
            patch.set_pose(self._poses[:, i])
            patch.set_led(self._leds[:, i])

    def _draw_distance_endpoints(self) -> None:
        if self._endpoint_handle is not None:
            ends = np.moveaxis(self._distance_endpoints, 0, -1).transpose(1, 0, 2).reshape(-1, 2)
            self._endpoint_handle.set_offsets(ends)

    def _draw_distance_rays(self) -> None:
        if self._ray_handle is not None:
            origins, _ = _sensors.ray_geometry(self._poses, self.DISTANCE_SENSORS_ORIENTATION)
            ends = np.moveaxis(self._distance_endpoints, 0, -1)
            segs = np.stack((origins, ends), axis=2).transpose(1, 0, 2, 3).reshape(-1, 2, 2)
            self._ray_handle.set_segments(list(segs))

    def _redraw_v2(self) -> None:
        self._draw_robots()
        if self.use_distance_sensors and not self.initializing:
            self._draw_distance_endpoints()
            self._draw_distance_rays()
        if _canvas_is_interactive(self._fig):
            self._fig.canvas.draw_idle()
            self._fig.canvas.flush_events()

    @abstractmethod
    def get_poses(self) -> np.ndarray:
        """A copy of the 3xN poses (m, m, rad)."""

    @abstractmethod
    def initialize(self, initial_conditions: np.ndarray) -> None:
        """Drive the robots from the chargers to ``initial_conditions``."""

    @abstractmethod
    def step(self) -> None:
        """Advance the simulation one time step."""

    @abstractmethod
    def debug(self) -> None:
        """Print the end-of-script report."""


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
