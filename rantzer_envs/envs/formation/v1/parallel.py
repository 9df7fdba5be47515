"""The ``formation_v1`` ParallelEnv (PettingZoo): the batched engine at ``B = 1`` with dict conversion."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from rantzer_envs.envs.formation.agents import agent_info, end_step
from rantzer_envs.envs.formation.v1.engine import FormationBatch

ObsType = NDArray[np.float32]
ActionType = NDArray[np.float32]


class FormationV1Env(ParallelEnv[str, ObsType, ActionType]):
    """N disc robots reach a formation's shape, anywhere or at a goal, in a world of obstacles and walls.

    ## Description

    ``N`` disc robots of radius ``r_a`` (single integrators ``q_i' = u_i``) must reach the shape of a connected
    formation graph, ``q_i - q_j = c_ij`` on every edge (the paper's section VI), inside an arena with walls
    and circular obstacles (section V). With ``task="shape"`` the shape may form anywhere (as ``formation_v0``);
    with ``task="goal"`` robot ``i`` must also reach its goal slot ``q* + c_i`` (``c_i`` the centred desired
    shape), so the team travels in formation through the obstacle field. Robot ``i`` communicates with its graph
    neighbours ``N_i`` and senses the robots, obstacles and walls within ``sensing_range``. The world
    (scene model, presets, files, random fields, spatial index, sensing, swept contacts, lidar) is
    ``RantzerNav-v1``'s. Contacts are exact: a robot never enters an obstacle, another robot or a wall.

    With ``kinematics="unicycle"`` or ``"diff_drive"`` each robot is a unicycle of state ``(x, y, theta)``
    that cannot move sideways (docs/theory.md, "Robots that cannot move sideways"), with the navigation env's
    options: the command ``(v, omega)`` is held over the step along the exact arc (not Euler), swept exactly
    against the obstacles and the walls up to the first contact; robot pairs are held back on the chords of
    their arcs (the holonomic rule) and the end points are checked exactly, so a robot never enters an
    obstacle or a wall and never ends a step overlapping another robot (two arcs are not swept against each
    other between their end points). Each robot's heading is drawn uniformly in ``[-pi, pi)`` at every reset
    from the reset's generator, after the whole episode (the positions, shapes and obstacles of a seed are
    the holonomic robots'), or given by ``reset(options={"heading": theta})``; ``env.headings``,
    ``infos[a]["heading"]`` (the batched engine's ``headings`` and ``infos["heading"]`` ``(B, N)``). These
    robots run the numpy kernels: the compiled step is the holonomic robot's.

    ## Action Space

    Per agent ``Box(-1, 1, (2,), float32)``: a velocity in units of ``v_max``, clipped to ``[-1, 1]`` per
    component, then scaled into the unit disc; robot ``i`` moves by ``dt * v_max * a_i`` unless it touches
    something. NaN/inf, mis-shaped or missing actions raise ``ValueError`` naming the agent.

    ``kinematics="unicycle"``: the action is ``(v, omega)`` in units of ``(v_max, omega_max)``, each clipped
    to ``[-1, 1]`` (``v`` to ``[0, 1]`` with ``forward_only=True``); ``kinematics="diff_drive"``: the wheel
    speeds ``(v_l, v_r)`` in units of ``v_max``, clipped to ``[-1, 1]``, i.e. ``v = (v_r + v_l) / 2``,
    ``omega = (v_r - v_l) / wheel_base`` (``v`` clipped to ``v >= 0`` with ``forward_only``). With
    ``accel_max`` (``alpha_max``) the change of ``v`` (``omega``) from the robot's last command is clipped
    to ``accel_max dt`` (``alpha_max dt``) per step; the last command is zero at a reset.

    ## Observation Space

    Per agent a float32 ``Box`` whose size does not depend on ``N`` or ``M``; lengths are divided by
    ``L`` (the median ``|c_ij|``). Decode with ``env.layout.decode(obs)``.

    | Field               | Shape    | Meaning                                                                       |
    |---------------------|----------|-------------------------------------------------------------------------------|
    | ``errors``          | (D, 2)   | ``q_i - q_j - c_ij`` for ``j in N_i`` (0 in padded slots)                     |
    | ``neighbour_valid`` | (D,)     | 1 where the slot holds a neighbour                                            |
    | ``robots``          | (K, 3)   | table mode: ``(q_j - q_i, valid)`` of the nearest robots in range             |
    | ``obstacles``       | (K_o, 4) | table mode: ``(q_o - q_i, R_o, valid)``, nearest first, ``R_o`` inflated        |
    | ``walls``           | (4, 3)   | table mode: offset to each wall within range, and its flag                    |
    | ``lidar``           | (R,)     | lidar mode (replaces the tables): ranges seeing robots, obstacles, walls      |
    | ``goal``            | (2,)     | ``task="goal"``: ``q* + c_i - q_i`` (``goal_flag=True``: also 0s for "shape") |
    | ``goal_flag``       | (1,)     | ``goal_flag=True`` only: 1 for ``task="goal"``, 0 for ``task="shape"``        |

    ``D = max_degree``, ``K = max_sensed`` (default ``min(N - 1, 8)``), ``K_o = max_obstacles``. Dropping
    robots or obstacles beyond the ``K`` (``K_o``) nearest is allowed only while none of them has active
    repulsion (``beta < d``); otherwise the step raises a ``ValueError`` naming ``max_sensed``
    (``max_obstacles``). ``state()`` is the global state ``[q / L (2N), c / L (2N), q* / L (2, goal task),
    obstacles (cx, cy, r) / L (3M)]`` for centralised critics (followed by the headings ``theta (N)`` in
    radians for a robot with a heading).

    The heading per mode. ``kinematics="holonomic"``: every offset is in the world frame (the robot has no
    heading). ``kinematics="unicycle"`` and ``"diff_drive"`` (table observations only: the lidar's rays are
    in the world frame, so ``observation="lidar"`` raises ``ValueError``): the layout and the bounds are the
    same, but every ``(dx, dy)`` pair is in robot ``i``'s frame, rotated by ``-theta_i`` (``x`` ahead, ``y``
    to its left), as a real robot senses them: the edge errors ``q_i - q_j - c_ij``, the sensed robots
    ``q_j - q_i``, the obstacle centres ``q_o - q_i``, the wall offsets and the goal offset. Radii, flags
    and lengths are unchanged; the heading itself is not observed (``infos[a]["heading"]``, ``state()``).

    ## Rewards

    A weighted sum of named terms, reported in ``infos[agent]["reward_terms"]``. ``reward="agent"``:
    ``formation`` = decrease of ``gamma_i / k_f`` (eq. (7)) in units of ``L^2``, ``goal`` = decrease of
    ``|q_i - q* - c_i|^2 / 2`` in units of ``L^2`` (goal task; 0 otherwise), ``collision`` =
    ``-collision_penalty`` while robot ``i`` touches a robot, an obstacle or a wall, ``success`` =
    ``success_bonus`` on success. ``reward="team"``: every agent gets the team's mean ``formation`` and
    ``goal`` terms and ``-collision_penalty`` if any robot touches something.

    ## Starting State

    Each reset draws an episode from the reset's generator (:mod:`~rantzer_envs.envs.formation.v1.episodes`):
    with ``shape="random"`` a new random connected shape, with ``obstacles=...`` a new random obstacle field,
    for ``task="goal"`` a random goal ``q*`` whose slots are clear of every repulsion zone, and random starts
    clear of the zones and at least ``sqrt(d + 4 r_a^2)`` apart (in the arena, or for the goal task near a
    start at least ``min_start_goal`` from ``q*``). The spec's start positions are used with
    ``start="spec"`` (``"auto"``: when it has some, for a fixed shape and ``task="shape"`` without a random
    field). ``reset(options={"start": q, "goal": g})`` overrides them.

    ## Episode End

    * Termination (all agents): success, every edge error ``|q_i - q_j - c_ij|`` below
      ``success_tolerance * L`` and (goal task) every ``|q_i - q* - c_i|`` too (``infos[a]["is_success"]``);
      with ``terminate_on_collision=True`` also any contact. Otherwise the robots in contact stop just before
      it (``infos[a]["agent_collided"]``) and the others move on.
    * Truncation (all agents): ``max_cycles`` steps.

    ## Arguments

    ``formation_v1.parallel_env(formation="square", num_robots=None, formation_seed=0, shape="fixed",
    max_degree=None, task="shape", goal=None, goal_gain=None, scene=None, obstacles=None, start="auto",
    max_sensed=None, max_obstacles=4, goal_flag=False, observation="table", num_rays=16, lidar_range=None,
    reward="agent", collision_penalty=1.0, success_bonus=10.0, terminate_on_collision=False, success_tolerance=0.02,
    max_cycles=None, dt=None, v_max=None, kinematics="holonomic", omega_max=1.0, forward_only=False,
    accel_max=None, alpha_max=None, wheel_base=None, render_mode=None)``. ``formation``: a formation preset, file or
    ``FormationSpec`` (robots and the fixed shape); ``shape="random"``: a new random shape of ``num_robots``
    robots each episode; ``scene``: a fixed world (a navigation preset or scene file with an arena, a
    ``NavScene``, or ``{"arena": [[x0, y0], [x1, y1]], "obstacles": [{"center": [x, y], "radius": r}]}``);
    ``obstacles``: a random field per episode (an obstacle count or a mapping of
    :class:`~rantzer_envs.envs.formation.v1.config.ObstacleField`); ``goal``: a fixed ``q*``;
    ``goal_gain``: ``k_g`` of the analytic policy's goal term (reported, not used by the env);
    ``goal_flag=True``: the shape and goal tasks share one observation size (the goal columns and a flag).
    ``kinematics``: ``"holonomic"`` (the paper's ``q_i' = u_i``), ``"unicycle"`` or ``"diff_drive"``
    (Description, Action Space); ``omega_max``: the unicycle's turn-rate limit (rad / time, ``> 0``);
    ``forward_only``: ``v >= 0``; ``accel_max``, ``alpha_max``: limits of ``|dv/dt|`` and ``|d omega/dt|``
    (``> 0``; None: none); ``wheel_base``: the differential drive's wheel base (``> 0``; None: the robot's
    diameter ``2 r_a``). Every bad value (an unknown kinematics, ``omega_max <= 0``, a wheel base or a limit
    ``<= 0``, ``forward_only`` not a bool) raises ``ValueError`` naming the field.
    ``formation_v1.batched_env(num_envs=B, ...)`` steps ``B`` copies at once.

    ## Version History

    * v1: obstacles and walls (the navigation world), local observations independent of ``N`` and ``M``,
      lidar, the goal task, a new shape per episode, contacts hold back the touching robots only, a batched
      engine; the unicycle and the differential drive (``kinematics``).
    * v0: initial release (``formation_v0``, frozen).
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "formation_v1",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 30,
        "is_parallelizable": True,
    }

    def __init__(self, **kwargs: Any) -> None:
        self.engine = FormationBatch(1, autoreset=False, **kwargs)
        eng = self.engine
        self.config = eng.config
        self.layout = eng.layout
        self.render_mode = self.config.render_mode
        self.possible_agents = list(eng.possible_agents)
        self.agents: list[str] = []
        self._live: frozenset[str] = frozenset()
        self.observation_spaces = {a: eng.single_observation_space for a in self.possible_agents}
        self.action_spaces = {a: eng.single_action_space for a in self.possible_agents}
        self.state_space = eng.state_space
        self._renderer: Any = None

    def observation_space(self, agent: str) -> Any:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> Any:
        return self.action_spaces[agent]

    @property
    def q(self) -> NDArray[np.float64]:
        """Robot positions ``(N, 2)`` (a copy)."""
        return self.engine.positions[0]

    @property
    def headings(self) -> NDArray[np.float64]:
        """Robot headings ``theta`` (rad, in ``[-pi, pi)``) ``(N,)`` (a copy; zeros for holonomic robots)."""
        return self.engine.headings[0]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, ObsType], dict[str, dict[str, Any]]]:
        obs, infos = self.engine.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        self._live = frozenset(self.agents)
        success = bool(infos["is_success"][0])
        out = {a: {"is_success": success, "collision": False, "agent_collided": False} for a in self.agents}
        if "heading" in infos:
            for a, theta in zip(self.agents, infos["heading"][0].tolist()):
                out[a]["heading"] = theta
        if self.render_mode == "human":
            self.render()
        return dict(zip(self.agents, obs[0])), out

    def _actions_array(self, actions: dict[str, Any]) -> NDArray[np.float64]:
        agents = self.agents
        if actions.keys() != self._live:
            missing = [a for a in agents if a not in actions]
            extra = [a for a in actions if a not in self._live]
            raise ValueError(f"actions: missing agent(s) {missing[:5]}, unexpected agent(s) {extra[:5]}")
        for a in agents:
            try:
                arr = np.asarray(actions[a], dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"actions[{a!r}]={actions[a]!r}: must be a numeric array of shape (2,)") from None
            if arr.shape != (2,):
                raise ValueError(f"actions[{a!r}]: shape {arr.shape}, must be (2,)")
            if not np.isfinite(arr).all():
                raise ValueError(f"actions[{a!r}]={actions[a]!r}: must be finite (no NaN or inf)")
        return np.array([actions[a] for a in agents], dtype=np.float64)[None]

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, ObsType], dict[str, float], dict[str, bool], dict[str, bool], dict[str, dict[str, Any]]]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        obs, reward, term, trunc, info = self.engine.step(self._actions_array(actions))
        agents = self.agents
        success = bool(info["is_success"][0])
        flags = info["collision"][0].tolist()
        any_hit = any(flags)
        terms = {k: v[0].tolist() for k, v in info["reward_terms"].items()}
        rewards = dict(zip(agents, reward[0].tolist()))
        infos = {
            a: agent_info({k: t[i] for k, t in terms.items()}, success, any_hit, flags[i]) for i, a in enumerate(agents)
        }
        if "heading" in info:
            for a, theta in zip(agents, info["heading"][0].tolist()):
                infos[a]["heading"] = theta
        observations, terminations, truncations = end_step(self, obs[0], bool(term[0]), bool(trunc[0]))
        return observations, rewards, terminations, truncations, infos

    def state(self) -> NDArray[np.float32]:
        """The global state ``(S,)`` (Observation Space above)."""
        return self.engine.state()[0]

    def render(self, trail: NDArray[np.float64] | None = None) -> NDArray[np.uint8] | None:
        """A frame (``rgb_array``: ``(640, 640, 3)`` uint8), with the robots' ``trail`` ``(T, N, 2)`` if given."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from rantzer_envs.envs.formation.v1.render import FormationV1Renderer

            self._renderer = FormationV1Renderer(
                self.config, human=self.render_mode == "human", fps=int(self.metadata["render_fps"])
            )
        eng = self.engine
        return self._renderer.draw(eng, 0, trail)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state
