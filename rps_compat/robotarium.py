"""The simulated Robotarium (``rps.robotarium.Robotarium``), v1 and v2 in one name.

``Robotarium(...)`` returns a v1 or a v2 simulator, decided in ``__new__``
before either constructor has any effect:

- positional arguments (v2 is keyword-only) -> v1;
- a v2-only keyword (``skip_initialization``, ``use_distance_sensors``,
  ``obstacles``, ``show_arena_boundaries``, ``show_robot_patches``,
  ``show_distance_endpoints``, ``show_distance_rays``, ``show_obstacles``) -> v2;
- otherwise (only keywords both generations accept)
  :func:`rps_compat.api.generation`: ``set_generation``, ``RPS_COMPAT_API``, else
  what the calling script shows (``call_at_scripts_end()`` / ``debug()``,
  ``r.axes`` / ``r._axes_handle``, generation-only names; see
  :mod:`rps_compat._detect`), else v2 with a one-time warning.

The generation of every Robotarium created is remembered: library code calling
the factories that exist in both generations follows it. Each object offers
exactly its generation's surface: a v2 object has ``debug()`` and no
``call_at_scripts_end()``, as on the v2 server; using the other generation's
name raises AttributeError with a hint.

v1 (:class:`RobotariumV1`): ``Robotarium(number_of_robots=-1, show_figure=True,
sim_in_real_time=True, initial_conditions=np.array([]))``; ``get_poses()``,
``set_velocities(ids, velocities)`` (replaces all commands, ``ids`` ignored),
``step()``, ``call_at_scripts_end()``; attributes ``poses``, ``velocities``,
``axes``, ``figure``, ``boundaries``, ``time_step`` ...

v2 (:class:`RobotariumV2`): ``Robotarium(**kwargs)``; ``get_poses()`` (copy),
``set_velocities(ids, velocities)`` (assigns the addressed columns),
``step()``, ``debug()``, ``initialize()``, the sensor getters; class constants
``TIME_STEP`` ..., ``_poses``, ``_axes_handle``, ``_fig`` (with a figure).

Both end-of-script reports keep the originals' phrases (users grep for them)
and add one line, only when nonzero, with the barrier QP failures counted by
:mod:`rps_compat.diagnostics` (the originals failed silently).

Differences from the originals are listed in :mod:`rps_compat.robotarium_abc`
and here:

- v2 initialization drive: random choices are seedable (``rps_compat.seed``);
  it gives up with RuntimeError "could not reach initial conditions" after
  :attr:`RobotariumV2.INITIALIZATION_MAX_ITERATIONS` steps instead of looping
  forever (the server always runs the drive, so such a script would not run
  there either); commands are zeroed when it ends. Two livelocks of the
  original drive can occur: a robot parked on a deadlock waypoint drawn within
  0.1 m of where it was stuck never leaves waypoint mode, and a robot the
  controller considers done but that is not within 0.05 m / 0.2 rad (the
  barrier nudged it after its rotation phase) never moves again; the original
  then loops forever. Two modes:

  * robust (default, local runs): the server's drive unchanged until it would
    loop forever (robots off their poses and every command zero for
    :attr:`RobotariumV2.INITIALIZATION_STALL_STEPS` steps); there it re-arms the
    stopped robots' approach and ends their waypoint mode. Every such fix-up is
    counted (``r.initialization_interventions``, by kind in
    ``r.initialization_intervention_counts``); when nonzero the end of the drive
    prints "WARNING: the initialization drive needed N interventions the real
    Robotarium does not make ..." and ``debug()`` reports "Errors detected, your
    script will NOT run on the Robotarium!" with that line: the start would
    hang on the testbed.
  * faithful (``RPS_COMPAT_FAITHFUL_INIT=1``; ``python -m submission`` verifies
    with it): no fix-ups, as on the server; where the server would loop forever
    (robots off their poses and every robot's command zero for
    :attr:`RobotariumV2.INITIALIZATION_STALL_STEPS` steps: nothing can move
    any more) it raises RuntimeError "initialization drive stalled" instead.
- A subclass of ``Robotarium`` (a script's own, as on the server) gets the
  generation the call would give ``Robotarium``; the object's class is the
  subclass on top of that generation's class, so its overrides apply and
  ``super()`` reaches the simulator's methods.
- v2 ``initial_conditions`` of the wrong shape raise AssertionError naming it
  (the original failed later with an indexing error).
- ``sim_in_real_time=True`` sleeps until 0.033 s have passed since the previous
  step's sync instead of busy-waiting (same pacing, no spinning CPU core);
  ``False`` runs as fast as possible.
- ``set_velocities``: v1 stores a float copy of a 2xN command (the original
  kept the caller's object and failed inside ``step()`` on a bad shape); both
  generations reject malformed commands with an AssertionError.
- Opt-in faults (not in the originals, off by default): ``r.fault_injector`` is
  None unless :func:`rps_compat.faults.attach` or ``RPS_COMPAT_FAULTS`` (attached
  when the constructor ends) set one; then ``step()`` integrates what the faulty
  robots really do and ``get_poses()`` returns what the tracking measures, and the
  end-of-script report adds one line saying what was injected
  (:mod:`rps_compat.faults`).
"""

from __future__ import annotations

import math
import os
import time
from typing import TYPE_CHECKING

import numpy as np

from rps_compat import _kinematics as kin
from rps_compat import _star, api, diagnostics
from rps_compat._detect import V2_ONLY_KEYWORDS
from rps_compat.robotarium_abc import ARobotarium, RobotariumABC, _wait_for_real_time

if TYPE_CHECKING:  # faults is imported only when a script uses it
    from rps_compat.faults import FaultInjector

#: Environment variable selecting the faithful v2 initialization drive (``1``).
FAITHFUL_INIT_ENV = "RPS_COMPAT_FAITHFUL_INIT"

#: The fix-ups the robust initialization drive may apply, counted per robot and step.
INTERVENTION_KINDS = ("re-armed approach", "waypoint reached")


def faithful_initialization() -> bool:
    """Whether ``RPS_COMPAT_FAITHFUL_INIT`` selects the faithful v2 initialization drive.

    ``1``/``true``/``yes`` (case-insensitive) select it; unset, empty, ``0``,
    ``false`` or ``no`` keep the robust default.

    Raises
    ------
    ValueError
        For any other value (a typo must not silently pick the lenient drive).
    """
    raw = os.environ.get(FAITHFUL_INIT_ENV, "").strip().lower()
    if raw in ("1", "true", "yes"):
        return True
    if raw in ("", "0", "false", "no"):
        return False
    raise ValueError(f"{FAITHFUL_INIT_ENV} must be 0 or 1, got {raw!r}")


def _attach_faults_from_environment(robotarium) -> None:
    """``RPS_COMPAT_FAULTS`` set: attach its injector (called when a constructor ends)."""
    if os.environ.get("RPS_COMPAT_FAULTS", "").strip():
        from rps_compat import faults

        faults.attach_from_environment(robotarium)


def _print_fault_summary(robotarium) -> None:
    if robotarium.fault_injector is not None:
        print(robotarium.fault_injector.summary())


def _interventions_warning(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    detail = ", ".join(f"{kind}: {k}" for kind, k in counts.items() if k)
    return (
        f"WARNING: the initialization drive needed {total} interventions the real "
        f"Robotarium does not make ({detail}): its drive would never reach these initial "
        f"conditions, the script would hang on the testbed (check with {FAITHFUL_INIT_ENV}=1)."
    )


_V1_NAMES = {
    "call_at_scripts_end": "debug()",
    "poses": "get_poses() / _poses",
    "velocities": "_velocities",
    "axes": "_axes_handle",
    "figure": "_fig",
    "boundaries": "BOUNDARIES (layout [x_min, x_max, y_min, y_max])",
    "time_step": "TIME_STEP",
    "base_length": "BASE_LENGTH",
    "max_linear_velocity": "MAX_LINEAR_VELOCITY",
    "max_angular_velocity": "MAX_ANGULAR_VELOCITY",
    "max_wheel_velocity": "MAX_WHEEL_VELOCITY",
    "robot_diameter": "ROBOT_DIAMETER",
    "wheel_radius": "WHEEL_RADIUS",
    "collision_diameter": "COLLISION_DIAMETER",
    "collision_offset": "COLLISION_OFFSET",
}
_V2_NAMES = {
    "debug": "call_at_scripts_end()",
    "initialize": None,
    "_axes_handle": "axes",
    "_fig": "figure",
    "_poses": "poses",
    "TIME_STEP": "time_step",
    "BOUNDARIES": "boundaries (layout [x, y, width, height])",
    "BASE_LENGTH": "base_length",
    "get_distances": None,
    "get_encoders": None,
    "get_accelerations": None,
    "get_gyros": None,
    "get_magnetic_fields": None,
    "get_orientations": None,
}


class Robotarium:
    """Simulated Robotarium; the call decides v1 or v2 (see the module docstring)."""

    def __new__(cls, *args, **kwargs):
        if issubclass(cls, (RobotariumV1, RobotariumV2)):  # a concrete class chosen explicitly
            return super().__new__(cls)
        if cls is not Robotarium:
            # A script's subclass of Robotarium (as it would subclass rps.robotarium.Robotarium
            # on the server): the generation is chosen as for Robotarium itself, and the
            # object is of the subclass mixed with that generation's class, so its
            # overrides (e.g. initialize) apply and super() reaches the simulator's.
            gen = _generation_of_call(args, kwargs)
            api._note_constructor_generation(gen)
            return super().__new__(_mixed(cls, gen))
        gen = _generation_of_call(args, kwargs)
        api._note_constructor_generation(gen)
        return super().__new__(RobotariumV1 if gen == "v1" else RobotariumV2)

    def _other_generation_hint(self, name: str) -> str | None:
        table = _V2_NAMES if self._api_generation == "v1" else _V1_NAMES
        if name not in table:
            return None
        other = "v2" if self._api_generation == "v1" else "v1"
        alt = table[name]
        hint = f"; the {self._api_generation} name is {alt}" if alt else ""
        return (
            f"'{name}' belongs to the {other} Robotarium API but this Robotarium is "
            f"{self._api_generation}{hint}. rps_compat reads the generation from the script "
            "(docs/rps_compat.md); choose it with RPS_COMPAT_API=v1|v2 or "
            "rps_compat.set_generation()."
        )

    def __getattr__(self, name: str):
        # Only called for missing attributes: name the other generation's
        # equivalent instead of raising a bare AttributeError.
        if not name.startswith("__") and hasattr(type(self), "_api_generation"):
            hint = self._other_generation_hint(name)
            if hint:
                raise AttributeError(hint)
        raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")


def _generation_of_call(args: tuple, kwargs: dict) -> str:
    """The generation a ``Robotarium(...)`` call gets (module docstring), before any effect."""
    v2_keys = V2_ONLY_KEYWORDS.intersection(kwargs)
    if args:
        if v2_keys:
            raise TypeError(
                "Robotarium(): positional arguments are the v1 API, but "
                f"{sorted(v2_keys)} are v2-only keywords (v2 takes keywords only)."
            )
        return "v1"  # v2 is keyword-only: no setting could make this call work there
    if v2_keys:
        return "v2"  # v1 rejects these keywords
    # Decided here, before any effect of either constructor (see rps_compat.api).
    return api.generation()


_MIXED: dict[tuple[type, str], type] = {}


def _mixed(cls: type, gen: str) -> type:
    """``cls`` (a subclass of :class:`Robotarium`) on top of generation ``gen``'s class."""
    key = (cls, gen)
    if key not in _MIXED:
        concrete = RobotariumV1 if gen == "v1" else RobotariumV2
        _MIXED[key] = type(
            cls.__name__,
            (cls, concrete),
            {"__module__": cls.__module__, "__qualname__": cls.__qualname__},
        )
    return _MIXED[key]


# ---------------------------------------------------------------------------
# v1
# ---------------------------------------------------------------------------


class RobotariumV1(Robotarium, RobotariumABC):
    """The v1 simulator (2019-2025 API). Construct through :class:`Robotarium`."""

    #: The :class:`rps_compat.faults.FaultInjector` in force, None (default) for none.
    fault_injector: FaultInjector | None = None

    def __init__(
        self,
        number_of_robots: int = -1,
        show_figure: bool = True,
        sim_in_real_time: bool = True,
        initial_conditions: np.ndarray = np.array([]),  # noqa: B008 (never mutated)
    ):
        RobotariumABC.__init__(
            self, number_of_robots, show_figure, sim_in_real_time, initial_conditions
        )
        _attach_faults_from_environment(self)

    def get_poses(self) -> np.ndarray:
        """3xN poses (m, m, rad): a copy; once per call of ``step()``."""
        assert not self._checked_poses_already, "Can only call get_poses() once per call of step()."
        self._called_step_already = False
        self._checked_poses_already = True
        if self.fault_injector is not None:
            return self.fault_injector.measure(self.poses)
        return self.poses.copy()

    def set_velocities(self, ids, velocities: np.ndarray) -> None:
        """Replace the 2xN command (v m/s, ω rad/s); ``ids`` is ignored (v1).

        The original stored any object and failed later inside ``step()``; a
        command that is not 2xN is rejected here, naming the argument.
        """
        v = np.array(velocities, dtype=float)  # a copy: the caller's array stays theirs
        assert v.shape == (2, self.number_of_robots), (
            f"set_velocities: velocities must be a 2xN array with N = number_of_robots = "
            f"{self.number_of_robots}. Got shape {v.shape}."
        )
        self.velocities = v

    def step(self) -> None:
        """Validate, threshold per wheel, integrate one 0.033 s Euler step, draw, pace."""
        assert not self._called_step_already, (
            "Make sure to call get_poses before calling step() again."
        )
        self._called_step_already = True
        self._checked_poses_already = False

        # the wheel speeds once, for the actuator count and the thresholding
        wheels = self._uni_to_diff(self.velocities)
        self._errors = self._count_violations(wheels=wheels)
        self._iterations += 1
        self.velocities = self._threshold(self.velocities, wheels)
        applied = self.velocities
        if self.fault_injector is not None:  # what faulty robots really do
            applied = self.fault_injector.actuate(applied)
        kin.integrate(self.poses, applied, self.time_step)

        if self.show_figure:
            self._redraw_v1()
        if self.sim_in_real_time:
            self.previous_render_time = _wait_for_real_time(
                self.previous_render_time, self.time_step
            )

    def call_at_scripts_end(self) -> None:
        """Print the v1 debug report. Calling it enables execution on the Robotarium testbed."""
        print("##### DEBUG OUTPUT #####")
        print(
            "Your simulation will take approximately "
            f"{math.ceil(self._iterations * self.time_step)} real seconds when deployed on the "
            "Robotarium. \n"
        )
        if self._errors:
            if "boundary" in self._errors:
                print(
                    f"\t Simulation had {max(self._errors['boundary'].values())} "
                    f"{self._errors['boundary_string']}\n"
                )
            if "collision" in self._errors:
                print(
                    f"\t Simulation had {max(self._errors['collision'].values())} "
                    f"{self._errors['collision_string']}\n"
                )
            if "actuator" in self._errors:
                print(
                    f"\t Simulation had {self._errors['actuator']} "
                    f"{self._errors['actuator_string']}"
                )
        else:
            print("No errors in your simulation! Acceptance of your experiment is likely!")
        _print_barrier_failures()
        _print_fault_summary(self)


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


class RobotariumV2(Robotarium, ARobotarium):
    """The v2 simulator (2026 API). Construct through :class:`Robotarium`.

    Keywords (all optional): ``number_of_robots`` (int, 1..22 in practice),
    ``show_figure`` (False), ``sim_in_real_time`` (True), ``initial_conditions``
    (3xN; empty draws random poses), ``use_distance_sensors`` (False),
    ``obstacles`` (Mx2x2 segments, m), ``skip_initialization`` (False),
    ``show_arena_boundaries``, ``show_robot_patches``, ``show_distance_endpoints``,
    ``show_obstacles`` (True), ``show_distance_rays`` (False). Unknown keywords
    are ignored, as in v2.
    """

    #: The :class:`rps_compat.faults.FaultInjector` in force, None (default) for none.
    fault_injector: FaultInjector | None = None

    #: Steps after which the initialization drive gives up (about 5.5 min of
    #: robot time; a reachable start normally takes a few hundred steps).
    INITIALIZATION_MAX_ITERATIONS = 10_000

    #: Faithful drive: steps (5 s of robot time) during which robots are off their
    #: poses while every robot's nominal command is zero before the drive is declared
    #: stalled. Such a state is a fixed point of the original drive: a zero command
    #: keeps the poses, idle robots' deadlock timers reset every step (no waypoint
    #: is drawn), so it repeats forever. (While some robot still moves, its barrier
    #: can still nudge a stopped one back into its approach, so that is not a stall.)
    INITIALIZATION_STALL_STEPS = 150

    def __init__(self, *args, **kwargs):
        if args:
            raise TypeError("the v2 Robotarium takes keyword arguments only")
        n = kwargs.get("number_of_robots", -1)
        show_figure = kwargs.get("show_figure", False)
        sim_in_real_time = kwargs.get("sim_in_real_time", True)
        initial_conditions = kwargs.get("initial_conditions", np.array([]))
        use_distance_sensors = kwargs.get("use_distance_sensors", False)
        skip_initialization = kwargs.get("skip_initialization", False)

        assert isinstance(n, int) and not isinstance(n, bool), (
            f"NumberOfRobots must be an integer. Got {type(n).__name__}."
        )
        assert isinstance(show_figure, bool), (
            f"ShowFigure must be a boolean. Got {type(show_figure).__name__}."
        )
        assert isinstance(sim_in_real_time, bool), (
            f"SimInRealTime must be a boolean. Got {type(sim_in_real_time).__name__}."
        )
        assert isinstance(initial_conditions, np.ndarray), (
            f"InitialConditions must be a numpy ndarray. Got {type(initial_conditions).__name__}."
        )
        assert isinstance(use_distance_sensors, bool), (
            f"UseDistanceSensors must be a boolean. Got {type(use_distance_sensors).__name__}."
        )
        if initial_conditions.size > 0:
            assert initial_conditions.ndim == 2 and initial_conditions.shape == (3, n), (
                f"InitialConditions must be 3xN with N = number_of_robots = {n}. Got shape "
                f"{initial_conditions.shape}."
            )
        obstacles = kwargs.get("obstacles")
        if obstacles is not None:
            obstacles = np.asarray(obstacles, dtype=float)
            assert obstacles.size == 0 or (obstacles.ndim == 3 and obstacles.shape[1:] == (2, 2)), (
                f"obstacles must be an Mx2x2 array of line segments. Got shape {obstacles.shape}."
            )

        from rps_compat.utilities.misc import generate_initial_poses, generate_random_poses

        b = ARobotarium.BOUNDARIES
        staging = generate_initial_poses(
            n,
            width=float(b[1] - b[0]) - ARobotarium.ROBOT_DIAMETER,
            height=float(b[3] - b[2]) - ARobotarium.ROBOT_DIAMETER,
        )
        if initial_conditions.size == 0:
            initial_conditions = generate_random_poses(n, spacing=0.5, width=2.75, height=1.75)
        initial_conditions = np.array(initial_conditions, dtype=float)

        ARobotarium.__init__(
            self,
            number_of_robots=n,
            show_figure=show_figure,
            sim_in_real_time=sim_in_real_time,
            initial_conditions=staging,
            use_distance_sensors=use_distance_sensors,
            obstacles=obstacles,
            show_arena_boundaries=kwargs.get("show_arena_boundaries", True),
            show_robot_patches=kwargs.get("show_robot_patches", True),
            show_distance_endpoints=kwargs.get("show_distance_endpoints", True),
            show_distance_rays=kwargs.get("show_distance_rays", False),
            show_obstacles=kwargs.get("show_obstacles", True),
        )
        self.skip_initialization = skip_initialization
        self._previous_render_time = time.perf_counter()
        self._errors = {}
        self._iteration = 0
        self._called_step_already = True
        self._checked_poses_already = False
        #: Fix-ups the robust initialization drive applied (0 when faithful or skipped).
        self.initialization_interventions = 0
        self.initialization_intervention_counts = dict.fromkeys(INTERVENTION_KINDS, 0)
        self.initialization_faithful = False
        #: Deadlock escape waypoints the drive drew, over every call (not in the original).
        self.initialization_escapes = 0

        if skip_initialization:
            self._poses = initial_conditions.copy()
            if show_figure:
                self._draw_robots()
        else:
            self.initialize(initial_conditions)
        self.initializing = False
        # After the drive: the faults' clock starts with the mission.
        _attach_faults_from_environment(self)

    def get_poses(self) -> np.ndarray:
        """A copy of the 3xN poses (m, m, rad); once per call of ``step()``."""
        assert not self._checked_poses_already, "Can only call get_poses() once per call of step()!"
        self._called_step_already = False
        self._checked_poses_already = True
        if self.fault_injector is not None:
            return self.fault_injector.measure(self._poses)
        return self._poses.copy()

    def set_velocities(self, ids, velocities: np.ndarray) -> None:
        """Set the commands of robots ``ids`` (columns of a 2xK array; v m/s, ω rad/s).

        Robots not addressed keep their previous commands; commands persist.
        """
        velocities = np.asarray(velocities, dtype=float)
        assert velocities.ndim == 2 and velocities.shape[0] == 2, (
            f"velocities must be 2xN. Got shape {velocities.shape}."
        )
        assert velocities.shape[1] <= self.number_of_robots, (
            f"Column count of velocities ({velocities.shape[1]}) must be <= number_of_robots "
            f"({self.number_of_robots})"
        )
        try:
            self._velocities[:, ids] = velocities
        except (IndexError, ValueError) as exc:
            raise AssertionError(
                f"set_velocities: ids {ids!r} do not address the {velocities.shape[1]} columns "
                f"of velocities for {self.number_of_robots} robots ({exc})."
            ) from None

    def step(self) -> None:
        """Validate (not while initializing), threshold, integrate, sense, draw, pace."""
        assert not self._called_step_already, "Make sure you call get_poses before calling step()!"
        self._called_step_already = True
        self._checked_poses_already = False

        if not self.initializing:
            self._errors = self._count_violations()
        self._iteration += 1
        self._velocities = self._threshold(self._velocities)
        self._velocities_old = self._velocities.copy()
        commanded = self._velocities
        if self.fault_injector is not None:
            # The robots (and so the encoders, gyros, accelerometers) do what the faulty
            # wheels do; the command the script gave is restored after the sensors ran.
            self._velocities = self.fault_injector.actuate(commanded)
        kin.integrate(self._poses, self._velocities, self.TIME_STEP)

        if self.use_distance_sensors:
            self._simulate_distance_sensors()
        self.simulate_encoder_readings()
        self.simulate_accelerations()
        self.simulate_gyros()
        self.simulate_magnetometers()
        self.simulate_orientations()
        self._velocities = commanded

        if self.show_figure:
            self._redraw_v2()
        if self._sim_in_real_time:
            self._previous_render_time = _wait_for_real_time(
                self._previous_render_time, self.TIME_STEP
            )

    def initialize(self, initial_conditions: np.ndarray) -> None:
        """Drive the robots from their charger slots to ``initial_conditions`` (3xN).

        Hybrid pose controller (ω limit π/3, position error 0.05 m, rotation
        error 0.1 rad) behind ``create_uni_barrier_certificate()``; a robot that has
        not moved 0.1 m for 150 steps is sent to a random waypoint within 0.25 m
        (deadlock escape). Ends when every robot is within 0.05 m and 0.2 rad.
        These steps count as iterations but are not validated.

        Both modes run the server's drive unchanged until it would loop forever
        (robots off their poses and every command zero for
        :attr:`INITIALIZATION_STALL_STEPS` steps). There faithful mode
        (``RPS_COMPAT_FAITHFUL_INIT=1``) stops with RuntimeError; robust mode (the
        default) re-arms the stopped robots' approach and ends their waypoint mode,
        counts each fix-up in :attr:`initialization_interventions` (by kind in
        ``initialization_intervention_counts``) and goes on; :meth:`debug` then
        reports that the script will NOT run on the Robotarium.

        Raises
        ------
        RuntimeError
            "could not reach initial conditions" after
            :attr:`INITIALIZATION_MAX_ITERATIONS` steps; faithful mode:
            "initialization drive stalled" when robots are off their poses and no
            robot has been commanded for :attr:`INITIALIZATION_STALL_STEPS` steps.
        """
        from rps_compat.utilities.barrier_certificates import create_uni_barrier_certificate
        from rps_compat.utilities.controllers import create_pose_controller_hybrid
        from rps_compat.utilities.misc import (
            create_at_pose,
            determine_font_size,
            generate_random_poses,
        )

        n = self.number_of_robots
        targets = np.array(initial_conditions, dtype=float)
        print(f"Initializing {n} robots to initial conditions...")
        label = None
        if self.show_figure:
            label = self._axes_handle.text(
                0,
                -0.5,
                "...INITIALIZING...",
                fontsize=determine_font_size(self, 0.1),
                fontweight="bold",
                color="blue",
                ha="center",
                va="center",
                zorder=10,
            )

        barrier = create_uni_barrier_certificate()
        controller = create_pose_controller_hybrid(
            angular_velocity_limit=np.pi / 3,
            position_epsilon=0.03,
            position_error=0.05,
            rotation_error=0.1,
        )
        at_pose = create_at_pose(position_error=0.05, rotation_error=0.2)
        g = api.rng()
        waypoints = generate_random_poses(n, spacing=0.4, width=2.75, height=1.75)

        window, eps, reach = 150, 0.1, 0.25
        b = self.BOUNDARIES
        timers = np.zeros(n, dtype=int)
        flags = np.ones(n)  # the hybrid controller's approach flags, kept here
        on_waypoint = np.zeros(n, dtype=bool)
        faithful = faithful_initialization()
        frozen = 0  # consecutive steps with robots off their poses and no command at all
        # Counted over every call: a script's subclass may run the drive several times.
        counts = self.initialization_intervention_counts
        before = sum(counts.values())
        self.initialization_faithful = faithful

        x = self.get_poses()
        self.step()
        x = self.get_poses()
        reference = x[:2].copy()
        ids = np.arange(n)
        start = self._iteration
        while True:
            done, at = at_pose(x, targets)
            if done:
                break
            if self._iteration - start >= self.INITIALIZATION_MAX_ITERATIONS:
                raise RuntimeError(
                    f"could not reach initial conditions: after "
                    f"{self.INITIALIZATION_MAX_ITERATIONS} initialization steps robots "
                    f"{np.flatnonzero(~at).tolist()} are not within 0.05 m / 0.2 rad of their "
                    "initial conditions. The Robotarium always runs this drive, so an "
                    "experiment with these initial conditions would be rejected."
                )
            goals = np.where(on_waypoint, waypoints, targets)
            dxu, _ = controller(x, goals, flags)
            # The hybrid controller stops a robot whose rotation phase ended, even
            # if the barrier has since nudged it out of the 0.05 m tolerance; the
            # original then loops forever (an idle robot never gets a waypoint).
            stalled = ~at & ~np.any(dxu, axis=0)
            frozen = frozen + 1 if stalled.any() and not dxu.any() else 0
            if frozen > self.INITIALIZATION_STALL_STEPS:
                if faithful:
                    self._raise_stall(np.flatnonzero(stalled), x, goals, on_waypoint)
                # Robust mode, at the point where the server would loop forever (and
                # only there, so both modes run identically until then): re-arm the
                # approach of the stopped robots and end their waypoint mode (counted).
                counts["re-armed approach"] += int(np.count_nonzero(stalled & ~on_waypoint))
                counts["waypoint reached"] += int(np.count_nonzero(stalled & on_waypoint))
                flags[stalled] = 1.0
                on_waypoint[stalled] = False
                frozen = 0
                goals = np.where(on_waypoint, waypoints, targets)
                dxu, _ = controller(x, goals, flags)

            # Deadlock escape, per robot not yet at its pose.
            moved = np.linalg.norm(x[:2] - reference, axis=0) > eps
            idle = np.linalg.norm(dxu, axis=0) <= eps
            active = ~at
            reset = active & (moved | idle)
            reference[:, reset] = x[:2, reset]
            timers[reset] = 0
            leave = active & moved
            on_waypoint[leave] = False
            ticking = active & ~reset
            timers[ticking] += 1
            stuck = np.flatnonzero(ticking & (timers > window))
            for i in stuck.tolist():
                xi, yi = x[0, i], x[1, i]
                waypoints[:, i] = (
                    g.uniform(max(xi - reach, b[0]), min(xi + reach, b[1])),
                    g.uniform(max(yi - reach, b[2]), min(yi + reach, b[3])),
                    g.uniform(-np.pi, np.pi),
                )
                on_waypoint[i] = True
                timers[i] = 0
                self.initialization_escapes += 1
            if stuck.size:
                goals = np.where(on_waypoint, waypoints, targets)
                dxu, _ = controller(x, goals, flags)

            dxu = barrier(dxu, x)
            self.set_velocities(ids, dxu)
            self.step()
            x = self.get_poses()

        self.initialization_interventions = sum(counts.values())
        # Leave the guard as a fresh object has it: the script's first call is get_poses().
        self._called_step_already = True
        self._checked_poses_already = False
        self._velocities[:] = 0.0
        print("At initial conditions... Starting Experiment")
        if self.initialization_interventions > before:
            print(_interventions_warning(counts))
        if label is not None:
            label.remove()

    def _raise_stall(self, robots, x, goals, on_waypoint) -> None:
        """Faithful mode: the drive would loop forever on the server; say so and stop."""
        where = ", ".join(
            f"{i} ({np.hypot(*(x[:2, i] - goals[:2, i])):.3f} m from its "
            f"{'deadlock waypoint' if on_waypoint[i] else 'initial condition'})"
            for i in robots.tolist()
        )
        raise RuntimeError(
            f"initialization drive stalled: robots {where} are not at their poses and no "
            f"robot has been commanded for {self.INITIALIZATION_STALL_STEPS} steps. The "
            "Robotarium's drive (no iteration cap, no fix-ups) would loop forever here, so "
            "the experiment could hang on the testbed: space the initial conditions further "
            f"apart ({FAITHFUL_INIT_ENV}=1 selects this faithful drive)."
        )

    def debug(self) -> None:
        """Print the v2 end-of-script report (pass/fail against the Robotarium's rules)."""
        iters = self._iteration
        print(
            f"Your simulation took approximately {iters * self.TIME_STEP:.2f} real seconds "
            "to execute."
        )
        too_close = self._errors.get("robots_too_close", 0)
        outside = self._errors.get("robots_outside_boundaries", 0)
        actuator = self._errors.get("exceeded_actuator_limits", 0)
        if self.initialization_interventions and too_close + outside == 0:
            # The server's drive would have looped forever before the script began.
            print("Errors detected, your script will NOT run on the Robotarium!")
            print(_interventions_warning(self.initialization_intervention_counts))
        elif too_close + outside == 0:
            if actuator == 0:
                print(
                    "No errors or warnings in your simulation!  "
                    "Your script will run on the Robotarium!"
                )
            else:
                pct = round(100 * actuator / max(iters, 1))
                print("No hard errors detected, your script will run on the Robotarium!")
                print(
                    f"WARNING: {actuator} out of {iters} (~{pct}%) timesteps had velocity "
                    "command(s) exceed actuator limits."
                )
                print(
                    "A large percentage of timesteps exceeding the actuator limits will make "
                    "the simulation"
                )
                print("differ from what happens on the physical Robotarium.")
        else:
            print("Errors detected, your script will NOT run on the Robotarium!")
            print("Errors:")
            if too_close > 0:
                print(
                    f"Simulation had {too_close} time steps where robots were too close "
                    "(potential collision)."
                )
            if outside > 0:
                print(f"Simulation had {outside} time steps where robots were outside boundaries.")
            print(
                "Please fix the noted errors in your simulation; otherwise, your experiment "
                "will be rejected."
            )
            if self.initialization_interventions:
                print(_interventions_warning(self.initialization_intervention_counts))
        _print_barrier_failures()
        _print_fault_summary(self)


def _print_barrier_failures() -> None:
    failures = diagnostics.barrier_failures()
    if failures:
        detail = ", ".join(f"{name}: {count}" for name, count in sorted(failures.items()))
        print(
            f"Barrier certificate QP failures (not reported by the original simulator): "
            f"{sum(failures.values())} ({detail})."
        )


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
