"""The StressBot Gymnasium environment: a MicroStressBot swarm steered by one global signal."""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stressbot_gym import validation
from stressbot_gym.batched import step_kernels
from stressbot_gym.envs.observation import OBS_FEATURES, ObservationEncoder
from stressbot_gym.envs.state import EnvState
from stressbot_gym.limits import short_repr
from stressbot_gym.scenarios import REWARD_PARTS, Scenario, ScenarioConfig, build_scenario
from stressbot_gym.sim import contact_kernels
from stressbot_gym.sim.geometry import CollisionWorld, Contact
from stressbot_gym.types import FloatArray

__all__ = ["OBS_FEATURES", "REWARD_INFO_KEYS", "StressBotEnv", "make_world"]

REWARD_INFO_KEYS = ("reward_progress", "reward_effort", "reward_collision", "reward_success")
"""``info`` keys of the weighted reward parts, ``"reward_" + part`` in the order of ``REWARD_PARTS``."""
_COUNTS = tuple(np.int64(k) for k in range(64))  # info["collisions"] without a numpy call per step


def make_world(scenario: Scenario) -> CollisionWorld:
    """The pymunk collision world of a scenario (arena walls, obstacles, footprint radius)."""
    return CollisionWorld(
        scenario.arena_size, scenario.robot_radius, obstacles=scenario.obstacles, polygons=scenario.polygons
    )


class StressBotEnv(gym.Env[np.ndarray, tuple[int, np.ndarray]]):
    r"""A swarm of MicroStressBots under group-based control (Li, Žefran, Paprotny).

    .. rubric:: Description

    ``n`` robots share one global control signal.  Each robot carries on-board
    physical finite-state machines that make it a member of a fixed subset of
    ``m`` groups (Table I of the paper: robot j gets the m-bit pattern of j).  At
    every step the controller activates one group with an input ``u >= 0``: the
    group's members drive forward by ``u`` along their headings, and every other
    robot turns in place (counter-clockwise) by ``u / r_j`` (eq. 2).  The robots
    cannot reverse or counter-turn.  The task is to bring every robot onto its
    own goal.  Footprints are discs; walls, obstacles and other robots are
    handled by a pymunk collision world with swept (continuous) detection, so a
    long step never tunnels through anything.

    .. rubric:: Action space

    ``Tuple(Discrete(m), Box(0, u_max, (1,), float64))``

    +-------+----------------------------------------------+-------------------+--------------+
    | Index | Action                                       | Range             | Unit         |
    +=======+==============================================+===================+==============+
    | 0     | group g (g selects G(g+1))                   | ``{0, ..., m-1}`` | -            |
    +-------+----------------------------------------------+-------------------+--------------+
    | 1     | input u (members drive u, others turn u / r) | ``[0, u_max]``    | length units |
    +-------+----------------------------------------------+-------------------+--------------+

    ``group`` is an integer (Python or numpy, not a bool); ``u`` is a real
    number (Python int/float or numpy integer/floating scalar) or a real array
    of shape ``()`` or ``(1,)``.  Anything else (a group outside ``[0, m)``, a
    bool, a float group; a string, bytes, bool, complex or object ``u``; a
    negative, NaN, infinite or too large ``u``; a wrong shape) raises
    ``ValueError`` saying what was expected, and leaves the state (positions,
    headings, step count, random generator, episode statistics) unchanged.

    .. rubric:: Observation space

    ``Box(-1, 1, (8 n,), float32)``, robot-major: entries ``8j .. 8j+7`` describe robot j.

    +--------+---------------------+----------------------------------+
    | Offset | Observation         | Normalisation                    |
    +========+=====================+==================================+
    | 0, 1   | pivot position x, y | ``2 x / w - 1``, ``2 y / h - 1`` |
    +--------+---------------------+----------------------------------+
    | 2, 3   | heading             | ``cos theta``, ``sin theta``     |
    +--------+---------------------+----------------------------------+
    | 4, 5   | goal position       | as the position                  |
    +--------+---------------------+----------------------------------+
    | 6, 7   | goal minus position | divided by ``(w, h)``            |
    +--------+---------------------+----------------------------------+

    Values are clipped to ``[-1, 1]`` (only relevant in ``"pass"`` mode, where
    robots may leave the arena).  The exact float64 state is in ``info`` and in
    ``env.unwrapped.positions / headings / goals``.

    .. rubric:: Rewards

    A sum of named parts, each multiplied by its weight from ``reward_weights``
    and reported as ``info["reward_<part>"]`` (and, with ``detailed_info=True``,
    also as the dict ``info["reward_parts"]``):

    +-----------+---------------------------------------------------------+----------------+
    | Part      | Value before weighting                                  | Default weight |
    +===========+=========================================================+================+
    | progress  | decrease this step of the summed robot-goal distances   | 1.0            |
    +-----------+---------------------------------------------------------+----------------+
    | effort    | minus the distance driven this step, summed over robots | 0.1            |
    +-----------+---------------------------------------------------------+----------------+
    | collision | minus the number of contact events this step            | 1.0            |
    +-----------+---------------------------------------------------------+----------------+
    | success   | 1 on the step that reaches every goal, else 0           | 10.0           |
    +-----------+---------------------------------------------------------+----------------+

    .. rubric:: Starting state

    Fixed or sampled from the env's seeded generator ``self.np_random`` (see
    ``starts``, ``goals``, ``headings`` below): sampled footprints keep
    ``sample_clearance`` from each other, from obstacles and from the walls.

    .. rubric:: Episode end

    * Terminated: every robot is within ``goal_tolerance`` of its goal, or
      (``collision="terminate"`` only) a collision happened.
    * Truncated: only by the time limit of the registered id
      (``register(max_episode_steps=...)``, i.e. gymnasium's ``TimeLimit``).
    * After ``terminated=True``, ``step`` raises ``RuntimeError`` until
      ``reset()`` is called (so the success reward is paid exactly once, on the
      step that reaches every goal).  Truncation belongs to ``TimeLimit``, which
      does not stop further steps; reset after ``terminated or truncated``, as
      SB3's vector envs and gymnasium's autoreset do.

    .. rubric:: Info

    At reset and every step: ``positions`` (n, 2), ``headings`` (n,), ``goals``
    (n, 2), all float64; ``collisions`` (int64, contact events this step);
    ``travel`` (float64, cumulative distance driven by all robots);
    ``step_travel`` (float64); ``distances`` to goals; ``at_goal`` (n,);
    ``is_success`` (0-d numpy bool array); ``reward_progress``, ``reward_effort``,
    ``reward_collision``, ``reward_success`` (float64, weighted); what the
    robots actually did this step: ``misfires`` (n,) bool (PFSM misreads),
    ``realised_drive`` (n,) distance each robot drove (after noise and collision
    stops) and ``realised_turn`` (n,) angle each turned [rad].

    Every value is a numpy scalar or an array whose shape depends only on the
    scenario, so gymnasium's vector envs, TorchRL (``default_info_dict_reader``)
    and RLlib can batch infos (none of them stacks a nested dict or a
    variable-length tuple).  With ``detailed_info=True`` the info also has
    ``reward_parts`` (dict part -> weighted value, the same numbers as the
    ``reward_<part>`` keys) and ``contacts``: a variable-length tuple of
    ``Contact(time, robot, other)`` records, one per contact event counted in
    ``collisions``.

    .. rubric:: Arguments

    Every option of :class:`stressbot_gym.scenarios.ScenarioConfig` is a keyword
    argument (unknown keywords raise ``TypeError`` worded as Python's "got an
    unexpected keyword argument 'k'", with a did-you-mean), plus ``render_mode``
    (``"rgb_array"`` or ``"human"``) and ``detailed_info`` (default ``False``;
    see Info)::

        gym.make("stressbot_gym:StressBot-v0", n_robots=14, collision="pass", turning_radius=1.0)

    Main options: ``n_robots``, ``n_groups``, ``groups``, ``arena_size``
    [length units], ``obstacles`` ((x, y, radius) circles), ``polygons``,
    ``robot_radius`` [length units], ``turning_radius`` (r, scalar or per robot),
    ``u_max``, ``goal_tolerance``, ``collision`` (``"stop"`` | ``"terminate"`` |
    ``"pass"``), ``starts`` / ``goals`` / ``headings`` (fixed, or ``None`` to
    sample), ``start_region`` / ``goal_region``, ``sample_clearance``,
    ``reward_weights``, ``trail_length``.

    Robot uncertainty (all off by default, so the paper scenarios stay exact;
    every draw comes from ``self.np_random``): ``control="pfsm"`` delivers each
    step as a voltage waveform decoded by the robots' on-board PFSMs
    (``stressbot_gym.sim.pfsm``), ``pfsm_error_rate`` (per robot and step chance
    of misreading the selection), ``drive_noise`` and ``turn_noise`` (relative
    std of driven distance and turned angle), ``turning_radius_spread``
    (relative std of the true radii, drawn per episode and hidden from the
    policy: ``env.unwrapped.true_turning_radius``).

    .. rubric:: Registered ids

    ``StressBot-v0`` (generic), ``StressBot-Paper6-v0`` (Sec. V-A),
    ``StressBot-Random5-v0`` (Sec. V-B, Table II), ``StressBot-ObstaclesA-v0``
    and ``StressBot-ObstaclesB-v0`` (Table III); the RL ladder
    ``StressBot-OneRobot-v0``, ``-TwoRobots-``, ``-ThreeRobots-``,
    ``-Random5Easy-``, ``-ObstaclesEasy-v0``; and for every native id the
    action-adapter variants ``-Discrete-v0``, ``-MultiDiscrete-v0`` and
    ``-Box-v0``.  The documentation's environment page (``docs/environment.md``) lists
    their parameters and episode limits.

    .. rubric:: Version history

    * v0: initial release.
    * v0 (issue 10, no change to any episode): ``step`` after termination raises
      ``RuntimeError`` instead of paying the success reward again; actions and
      options are checked strictly (no strings, bools or complex numbers as
      numbers); impossible layouts fail at construction with ``ValueError``.
    * v0 (issue 15, no change to any episode, observation or reward): info
      values are numpy scalars of fixed shape (``is_success`` a 0-d bool array,
      ``travel``/``step_travel`` ``np.float64``, ``collisions`` ``np.int64``);
      reward parts are flat ``reward_<part>`` keys; the nested ``reward_parts``
      dict and the variable-length ``contacts`` are only in
      ``detailed_info=True`` mode;
      unknown options raise Python's "unexpected keyword argument" wording;
      ``render_mode="rgb_array"`` draws with the fast numpy rasteriser of
      :mod:`stressbot_gym.render.raster` (``"human"`` stays matplotlib).
    * v0 (issue 25, no change to any episode, observation, reward or info, bit
      for bit): a step after the action check is one compiled call
      (:func:`stressbot_gym.batched.step_kernels.step_single`, the batched env's
      kernels on one swarm, whose obstacle queries transcribe pymunk's), several
      times faster; the first step of a process loads numba.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012

    def __init__(self, render_mode: str | None = None, detailed_info: bool = False, **kwargs: Any) -> None:
        if type(detailed_info) is not bool:
            raise TypeError(f"detailed_info must be True or False, got {validation.show(detailed_info)}")
        self.detailed_info = detailed_info
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.config = ScenarioConfig.from_kwargs(**kwargs)
        self.scenario: Scenario = build_scenario(self.config, world_factory=make_world)
        self.world = make_world(self.scenario)
        sc = self.scenario
        n = sc.n_robots
        robot = sc.robot
        self._members = robot.members
        # Exact eq. (2) per group, precomputed (bit for bit dynamics.actuation)
        self._drive_unit, self._turn_radius = step_kernels.actuation_tables(
            self._members, robot.turning_radius
        )
        # Positions stay in the arena except in "pass" mode, so only then can features leave [-1, 1].
        self._encoder = ObservationEncoder(sc.arena_size, clip=sc.collision == "pass")
        self._cos_sin = np.zeros((n, 2))
        # The step runs as one compiled call (step_kernels.step_single: the batched env's kernels on
        # one swarm), so everything it needs that cannot change during the env's life is prepared
        # once here.
        self._static = contact_kernels.static_world(self.world)
        self._stop = sc.collision != "pass"
        self._terminate_on_contact = sc.collision == "terminate"
        self._weight_arr = np.array([float(sc.reward_weights[p]) for p in REWARD_PARTS])  # REWARD_PARTS order
        self._order = np.arange(n, dtype=np.int64)  # the sweep's broad-phase order, kept between steps
        self._scratch = (np.empty(n), np.empty((n, 2)), np.empty(n))  # drive, displacements, fractions
        # Contacts are recorded (a row with room for every contact of a step, the batched env's
        # capacity) only for detailed_info; otherwise the kernel only counts them.
        rows, cap = (1, n * (n + self._static[3].shape[0] + 1) + n * n + 1) if detailed_info else (0, 0)
        shape = (rows, cap)
        self._record = (np.empty(shape), np.empty(shape, np.int64), np.empty(shape, np.int64))
        self._goal_obs = np.zeros((n, 2))
        self._contacts: tuple[Contact, ...] = ()
        # "pfsm" control always goes through the waveform path, even with every error off
        self._exact = sc.actuation.exact and sc.actuation.control == "abstract"
        self._no_misfire = np.zeros(n, dtype=bool)
        self._no_misfire.flags.writeable = False
        self._misfire = self._no_misfire
        self._realised = (np.zeros(n), np.zeros(n))
        self.true_turning_radius = robot.turning_radius
        self.action_space = spaces.Tuple(
            (spaces.Discrete(sc.n_groups), spaces.Box(0.0, sc.u_max, shape=(1,), dtype=np.float64))
        )
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(len(OBS_FEATURES) * n,), dtype=np.float32)

        self.positions: FloatArray | None = None
        self.headings: FloatArray | None = None
        self.goals: FloatArray | None = None
        self.travel = 0.0
        self.steps = 0
        self._terminated = False
        self._trail: deque[FloatArray] = deque(maxlen=max(sc.trail_length, 1))
        self._renderer: Any = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        # checked before seeding: a refused reset leaves the env as it was
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(f"reset options must be a dict or None, got {type(options).__name__}")
        if options:
            raise ValueError(f"reset takes no options, got {short_repr(sorted(options, key=str))}")
        super().reset(seed=seed)
        self.positions, headings, self.goals = self.scenario.sample(self.np_random, self.world)
        self.positions.flags.writeable = False
        self._set_headings(headings)
        n = self.scenario.n_robots
        self._goal_obs = np.empty((n, 2))  # kept for the episode's steps
        obs = np.empty(len(OBS_FEATURES) * n, dtype=np.float32)
        enc = self._encoder
        step_kernels.observe(
            self.positions[None], self._cos_sin[None], self.goals[None], enc.obs_scale, enc.scale, enc.clip,
            self._goal_obs[None], obs[None],
        )  # fmt: skip
        # True radii are drawn after the episode's layout so that the layout of a seed does not
        # depend on the uncertainty options.
        self.true_turning_radius = self.scenario.actuation.sample_radii(self.np_random, self.scenario.robot)
        self.travel = 0.0
        self.steps = 0
        self._terminated = False
        self._dist = self._distances()
        self._dist_sum = float(self._dist.sum())
        self._at_goal = self._dist <= self.scenario.goal_tolerance
        self._success = bool(self._at_goal.all())
        self._misfire = self._no_misfire
        self._realised = (np.zeros(self.scenario.n_robots), np.zeros(self.scenario.n_robots))
        self._contacts = ()
        self._trail.clear()
        self._trail.append(self.positions)
        info = self._info(0, (0.0,) * len(REWARD_PARTS))
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict]:
        if self._terminated:
            # Stepping on would pay the success reward (or the collision end) again every step.
            raise RuntimeError(
                "step() called after the episode terminated (terminated=True was returned); "
                "call reset() to start a new episode"
            )
        group, u = self.check_action(action)
        obs, collisions, step_travel, parts, reward, terminated = self._simulate(group, u)
        self._terminated = terminated
        info = self._info(collisions, parts, step_travel)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.positions is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            if self.render_mode == "rgb_array":  # video frames: the numpy rasteriser (benchmarks/render.py)
                from stressbot_gym.render.raster import RasterRenderer

                self._renderer = RasterRenderer(self.scenario)
            else:
                from stressbot_gym.render.figure import Renderer

                self._renderer = Renderer(self.scenario, self.render_mode)
        return self._renderer.draw(
            self.positions, self.headings, self.goals, self._trail, self.steps, self.travel
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    @property
    def static_world(self) -> contact_kernels.StaticWorld:
        """The compiled kernels' arrays of this env's static geometry (arena, footprint, obstacles):
        :func:`stressbot_gym.sim.contact_kernels.static_world` of :attr:`world`, made once."""
        return self._static

    # ------------------------------------------------------------------ public helpers
    def check_action(self, action: Any) -> tuple[int, float]:
        """Validate a native action and return ``(group, u)``.

        Raises ``ValueError`` saying what was expected; nothing is changed.
        """
        if self.positions is None:
            raise ValueError("step() called before reset(); call env.reset() first")
        m, u_max = self.scenario.n_groups, self.scenario.u_max
        if type(action) is tuple and len(action) == 2:
            g, u = action
            # fast path for what action_space.sample() and the adapters produce
            if (
                type(g) in (int, np.int64)
                and type(u) is np.ndarray
                and u.shape == (1,)
                and u.dtype.kind == "f"
            ):
                uf = float(u[0])
                if 0 <= g < m and 0.0 <= uf <= u_max:
                    return int(g), uf
        if not isinstance(action, tuple | list) or len(action) != 2:
            raise ValueError(
                f"action must be a (group, u) pair with group an integer in [0, {m}) "
                f"and u a real number or shape-(1,) real array in [0, {u_max}], got {validation.show(action)}"
            )
        return validation.action_group(action[0], m), validation.action_u(action[1], u_max)

    def snapshot(self) -> EnvState:
        """The current exact state as a frozen :class:`~stressbot_gym.envs.state.EnvState`.

        Raises ``ValueError`` before the first ``reset``.
        """
        if self.positions is None or self.headings is None or self.goals is None:
            raise ValueError("snapshot() called before reset(); call env.reset() first")
        goals = self.goals.view()
        goals.flags.writeable = False
        return EnvState(self.positions, self.headings, goals, self.steps, self.travel, self.scenario)

    @property
    def distances(self) -> FloatArray:
        """``(n,)`` current robot-goal distances [length units]."""
        return self._distances()

    # ------------------------------------------------------------------ step stages
    def _simulate(
        self, group: int, u: float
    ) -> tuple[np.ndarray, int, float, tuple[float, float, float, float], float, bool]:
        """Advance the state by one checked action.

        Returns the observation, the number of contact events, the distance driven, the weighted
        reward parts (order of ``REWARD_PARTS``), their ``sum`` and whether the episode terminated.
        """
        assert self.positions is not None and self.headings is not None and self.goals is not None
        sc = self.scenario
        n = sc.n_robots
        drive, disp, frac = self._scratch
        if self._exact:
            dtheta = np.empty(n)  # written by the kernel (eq. 2); new each step: it is info's realised_turn
            self._misfire = self._no_misfire
        else:
            # the uncertainty options draw from np_random in python (the kernel draws nothing)
            act = sc.actuation(
                self.np_random, self._members[group], u, self.true_turning_radius, group=group, robot=sc.robot
            )
            np.copyto(drive, act.drive)
            dtheta = np.ascontiguousarray(act.dtheta, dtype=np.float64)
            self._misfire = act.misfire
        # State arrays are replaced, never written in place, so info and the trail may share them.
        # A disc turning in place sweeps nothing, so turning robots always complete their turn.
        positions, headings, cos_sin = np.empty((n, 2)), np.empty(n), np.empty((n, 2))
        realised, dist = np.empty(n), np.empty(n)
        obs = np.empty(8 * n, dtype=np.float32)
        at_goal = np.empty(n, dtype=bool)
        rec_t, rec_a, rec_b = self._record
        kernel = step_kernels.step_single
        collisions, step_travel, dist_sum, p0, p1, p2, p3, reward, terminated, success = kernel(
            self._exact, group, u, self._drive_unit, self._turn_radius, drive, dtheta,
            self.positions, self.headings, self._cos_sin, self.goals, self._goal_obs, self._dist,
            self._dist_sum, self._stop, self._static, self._order, rec_t, rec_a, rec_b,
            self._encoder.obs_scale, self._encoder.scale, self._encoder.clip, sc.goal_tolerance,
            self._weight_arr, step_kernels.COMPENSATED_SUM, self._terminate_on_contact,
            disp, frac, positions, headings, cos_sin, realised, dist, obs, at_goal,
        )  # fmt: skip
        if self.detailed_info:  # the sweep's contacts in SweepResult's order: (time, robot, other)
            k = collisions
            rows = zip(rec_t[0, :k].tolist(), rec_a[0, :k].tolist(), rec_b[0, :k].tolist(), strict=True)
            self._contacts = tuple(Contact(t, a, b) for t, a, b in sorted(rows))
        positions.flags.writeable = False
        headings.flags.writeable = False
        self.positions, self.headings, self._cos_sin = positions, headings, cos_sin
        self._realised = (realised, dtheta)
        self._dist, self._dist_sum, self._at_goal, self._success = dist, dist_sum, at_goal, success
        self.travel += step_travel
        self.steps += 1
        self._trail.append(positions)
        return obs, collisions, step_travel, (p0, p1, p2, p3), reward, terminated

    def _set_headings(self, headings: FloatArray) -> None:
        headings.flags.writeable = False
        self.headings = headings
        self._cos_sin = step_kernels.heading_cos_sin(headings)

    def _info(self, c: int, parts: tuple[float, ...], step_travel: float = 0.0) -> dict[str, Any]:
        assert self.positions is not None and self.headings is not None and self.goals is not None
        at_goal = self._at_goal
        f64 = np.float64
        # Numpy values of fixed shape only, so vector envs and TorchRL/RLlib can stack infos; reward
        # parts are flat keys (as Gymnasium's own envs report reward terms): TorchRL stacks no nested dict.
        info = {
            "positions": self.positions,
            "headings": self.headings,
            "goals": self.goals.copy(),
            "collisions": _COUNTS[c] if c < len(_COUNTS) else np.int64(c),
            "travel": f64(self.travel),
            "step_travel": f64(step_travel),
            "distances": self._dist,
            "at_goal": at_goal,
            # A 0-d bool array, not np.bool_: gymnasium's vector envs batch it as bool (np.bool_ is
            # not a np.number, so they would make an object array); == the success part (SB3's Monitor)
            "is_success": np.array(self._success),
            "misfires": self._misfire.copy(),
            # every array below is new each step, so infos never share data
            "realised_drive": self._realised[0],
            "realised_turn": self._realised[1],
            "reward_progress": f64(parts[0]),
            "reward_effort": f64(parts[1]),
            "reward_collision": f64(parts[2]),
            "reward_success": f64(parts[3]),
        }
        if self.detailed_info:
            info["reward_parts"] = {p: info[k] for p, k in zip(REWARD_PARTS, REWARD_INFO_KEYS, strict=True)}
            # variable length: one Contact record per contact event, which no batcher can stack
            info["contacts"] = self._contacts
        return info

    def _distances(self) -> FloatArray:
        assert self.positions is not None and self.goals is not None
        return step_kernels.goal_distances(self.positions, self.goals)

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # matplotlib figures do not pickle; a new one is made on demand
        return state
