"""The paper's analytic navigation controller ``u = -grad phi`` as an SB3-style policy for RantzerNav.

The gradient is computed from the observation alone (see docs/theory.md, "The model"): the layout decodes
the goal-relative vector ``q* - q`` and the sensed obstacle table (centres relative to the robot, radii
already inflated by the robot radius), and the core's robot-centred
:func:`rantzer_envs.core.navigation.local_grad_phi` evaluates it at the robot. The wall rows of
``RantzerNav-v1`` are not part of ``phi`` and are ignored. The sensing range of RantzerNav covers every active
repulsion zone, and ``RantzerNav-v1`` keeps every obstacle with active repulsion in its table of the ``K``
nearest, so this equals ``-grad phi`` of the full scene on both versions. The env holds each action for
``dt`` (zero-order hold); the ``integrator`` decides which action represents the continuous-time controller
over that period (:class:`AnalyticNavPolicy`). A lidar observation has no obstacle table: the policy refuses
a layout in ``"lidar"`` mode.

Gains (chosen by :func:`rantzer_envs.policies.gains.scene_gain`): an explicit ``k_a``; ``"paper"`` =
``factor * M m1`` of the scene (bound (6), see docs/theory.md, "The gain bounds"); ``"safe"`` =
:func:`rantzer_envs.policies.gains.safe_policy_gain` ``(scene, margin=0.1)``.
``M m1`` depends on the scene, so a policy is bound to one scene (:meth:`AnalyticNavPolicy.for_scene`,
:meth:`AnalyticNavPolicy.for_env`), or to one scene per batch row (:meth:`AnalyticNavPolicy.bind_rows`,
:meth:`AnalyticNavPolicy.for_vector_env`). An env made with ``report_gains=("paper",)`` reports the paper
gain (``1.1 M m1``) in the infos of each (auto-)reset, and :meth:`AnalyticNavPolicy.update_gains` takes it
from there: no rebinding from the env's scenes. The env does not compute the auditor's safe gain: bind it
from the scenes (:meth:`AnalyticNavPolicy.bind_rows` with ``rows``, the env's ``scene_at``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rantzer_envs.core.bounds import PAPER_GAIN_FACTOR
from rantzer_envs.core.flow import sampled_flow_displacement, speed_rescaling
from rantzer_envs.core.navigation import local_grad_phi
from rantzer_envs.core.profile import RepulsiveProfile
from rantzer_envs.envs.nav.layout import NavObservationLayout
from rantzer_envs.policies.gains import Gain, scene_gain
from rantzer_envs.scenes.model import NavScene
from rantzer_envs.validation import as_int, as_real

__all__ = ["AnalyticNavPolicy", "Gain", "scene_gain"]
Integrator = Literal["flow", "euler"]
INTEGRATORS: tuple[str, ...] = get_args(Integrator)
Speed = Literal["gradient", "rescaled"]
SPEEDS: tuple[str, ...] = get_args(Speed)
#: The env's default control period (``NavConfig.dt``), used when a policy is not built from an env.
DEFAULT_DT = 0.1
#: Flow substeps per control period of the ``"flow"`` integrator.
DEFAULT_SUBSTEPS = 8
#: Distance the ``"flow"`` integrator keeps from the arena walls, in units of one period's travel
#: ``v_max dt``: far above the float32 rounding of the observation and of the action (``2^-24`` of a
#: step), so a robot that slides along a wall never touches it.
WALL_MARGIN_STEPS = 1e-5


def check_policy_inputs(layout: object, repulsion: object, need: str) -> None:
    """The analytic policies' ``layout`` (a :class:`NavObservationLayout` in table mode; ``need`` names who needs
    the table in the error) and ``repulsion`` (a :class:`RepulsiveProfile`)."""
    if not isinstance(layout, NavObservationLayout):
        raise ValueError(f"layout={layout!r}: must be a NavObservationLayout")
    layout.require("table", need)
    if not isinstance(repulsion, RepulsiveProfile):
        raise ValueError(f"repulsion={repulsion!r}: must be a RepulsiveProfile")


def checked_gain(k_a: float | ArrayLike) -> float | NDArray[np.float64]:
    """``k_a`` as one gain or one per batch row ``(B,)`` (a copy); every gain must be finite and > 0."""
    arr = np.asarray(k_a, dtype=np.float64)
    if arr.ndim > 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"k_a={k_a!r}: must be a finite number > 0 or a 1-d array of them")
    return float(arr) if arr.ndim == 0 else arr.copy()


def decode_rows(layout: NavObservationLayout, obs: ArrayLike) -> tuple[dict[str, NDArray[Any]], int, bool]:
    """Decoded fields of observations ``(obs_dim,)`` or ``(B, obs_dim)``, the number of rows and whether ``obs``
    was 1-d."""
    o = np.asarray(obs, dtype=np.float64)
    if not np.all(np.isfinite(o)):
        raise ValueError("obs: must be finite (no NaN or inf)")
    single = o.ndim == 1
    rows = o.reshape(1, -1) if single else o
    if rows.ndim != 2:
        raise ValueError(f"obs: must have shape (obs_dim,) or (B, obs_dim), got {o.shape}")
    return layout.decode(rows), rows.shape[0], single


def table_args(
    fields: dict[str, NDArray[Any]], offset: float | None = None
) -> tuple[NDArray[Any], NDArray[Any], NDArray[Any], NDArray[Any]]:
    """``(goal offset, obstacle offsets, inflated radii, valid)`` of decoded fields, the first arguments of
    :func:`~rantzer_envs.core.navigation.local_grad_phi` and
    :func:`~rantzer_envs.core.flow.sampled_flow_displacement`; with ``offset`` ``l``, seen from the point
    ``p = (l, 0)`` of the robot frame with the radii inflated by ``l``."""
    if offset is None:
        return fields["goal"], fields["obstacle_offset"], fields["obstacle_radius"], fields["obstacle_valid"]
    shift = np.array([offset, 0.0])
    return (
        fields["goal"] - shift,
        fields["obstacle_offset"] - shift,
        fields["obstacle_radius"] + offset,
        fields["obstacle_valid"],
    )


class AnalyticNavPolicy:
    """``u = -grad phi`` from RantzerNav observations, with the SB3 ``predict`` interface.

    The paper's controller is continuous in time; the env samples an action once per ``dt`` and holds it
    (zero-order hold, at most ``v_max dt`` long). ``integrator`` selects how one action stands for the
    controller over that period:

    * ``"flow"`` (default): the action whose held displacement equals the displacement over ``dt`` of the
      saturated flow ``q' = sat_{v_max}(-grad phi)`` started at the robot, integrated from the observation
      alone (:func:`rantzer_envs.core.flow.sampled_flow_displacement`: ``substeps`` linearly implicit steps
      in the robot-centred frame, each capped at ``v_max h`` and kept out of the obstacles). This is the
      faithful sampled-data implementation of the paper's controller: it fails only where the flow fails
      (it stalls in traps) and never crosses a narrow gap that the flow does not cross. ``phi`` has no
      walls, and its flow leaves the arena where an obstacle near a wall deflects it outwards (e.g. a goal
      and start near one wall): with wall rows in the observation (``RantzerNav-v1``), the flow is projected
      onto the arena shrunk by ``robot_radius`` (it slides along a wall, :data:`WALL_MARGIN_STEPS` off it),
      so the robot never touches a wall either. ``RantzerNav-v0`` observations have no walls.
    * ``"euler"``: ``u = -grad phi`` sampled at the start of the period, ``a = sat(u / v_max)`` (one explicit
      Euler step of length up to ``v_max dt``; the behaviour before ``integrator`` existed). In gaps
      narrower than the step it overshoots into obstacles or chatters across the gap. Kept available for
      comparison, e.g. with learned policies, which act the same way.

    Measured on ``RantzerNav-v0`` (``dt = 0.1``, ``v_max = 1``, 200 random scenes seeded 1_000_000 + i,
    1000 steps; success / collision / no outcome):

    ==============  ================  ================
    gain            ``"euler"``       ``"flow"``
    ==============  ================  ================
    ``"paper"``     170 / 27 / 3      199 / 0 / 1
    ``"safe"``      125 / 14 / 61     140 / 0 / 60
    ==============  ================  ================

    With ``"flow"`` every episode ends as the continuous flow (``rantzer_envs.audit.flows.navigation_flow``,
    ``dt = 0.02``, 100 s) ends: the ``"paper"`` failure is a stall at a spurious minimum (see
    docs/theory.md, "The gap trap"), and the ``"safe"`` gains (often ``< 0.01``) leave 60 robots still
    crawling towards the goal after 100 s. On
    Figure 1 at ``dt = 0.1``, ``k_a = 0.2`` reaches the goal in 128 steps with ``"flow"`` and collides
    after 58 with ``"euler"``; ``k_a = 0.02`` stalls with both.

    ``speed`` selects how fast the curves are travelled:

    * ``"gradient"`` (default): the paper's ``u = -grad phi``, whose speed scales with the gain (with the
      auditor's safe gains, often ``< 0.01``, the robot crawls; see the table above).
    * ``"rescaled"``: ``u = -s(q) grad phi`` with the positive scalar
      ``s = v_max min(1, |q* - q| / slow_radius) / |grad phi|``
      (:func:`rantzer_envs.core.flow.speed_rescaling`, from the observation alone): speed ``v_max`` farther
      than ``slow_radius`` from the goal, slowing down linearly nearer, whatever the gain, and ``u = 0``
      where ``grad phi = 0``. A positive rescaling of the field has the same integral curves, hence the
      same reached and trapped sets (docs/theory.md, "What is true"): only the time along them changes.
      ``"flow"`` integrates the rescaled field (each substep the linearly implicit step of
      ``-s grad phi``, ``s`` frozen over it), so a trapped robot settles at the spurious minimum as with
      ``"gradient"``; ``"euler"`` holds ``u`` and chatters around it.

    Cost of one batched ``predict`` (``substeps = 8``, 8 obstacle rows): about 1.1 ms at ``B = 1`` and 7 ms at
    ``B = 1024`` for ``"flow"`` (roughly linear in ``substeps``), 0.06 ms and 0.3 ms for ``"euler"``. A row's
    action does not depend on the other rows of the batch, to the bit.

    Parameters
    ----------
    layout : NavObservationLayout
        The env's observation layout (table mode).
    repulsion : RepulsiveProfile
        ``k_r, c, d`` of the scene(s).
    k_a : float or array of shape (B,)
        Attractive gain; an array binds one gain per batch row.
    v_max : float
        The env's speed limit (the action is a velocity in units of ``v_max``).
    dt : float
        The env's control period (``env.unwrapped.config.dt``; :meth:`for_env` reads it). Only the
        ``"flow"`` integrator uses it.
    integrator : {"flow", "euler"}
        See above.
    substeps : int
        Flow steps per period (``"flow"``), ``>= 1``.
    speed : {"gradient", "rescaled"}
        See above.
    slow_radius : float or None
        ``"rescaled"``: the distance to the goal below which the robot slows down, ``> 0``; None:
        ``v_max * dt`` (one period's travel: an ``"euler"`` step from within it lands on the goal when no
        obstacle repels).
    robot_radius : float
        The robot's radius (the wall rows are offsets of the robot centre; obstacle radii are already
        inflated). :meth:`for_scene`, :meth:`for_env` and :meth:`for_vector_env` take it from the scene.

    Examples
    --------
    One policy for a batch of ``B`` rows with a gain per row (the benchmark's use)::

        policy = AnalyticNavPolicy(layout, repulsion, k_a=gains, v_max=cfg.v_max, dt=cfg.dt)
        actions, _ = policy.predict(obs)  # obs (B, obs_dim) -> actions (B, 2) float32

    The gains from the env's infos (an env made with ``report_gains=("paper",)``)::

        obs, infos = env.reset(seed=0)
        policy.update_gains(infos, "paper")
        obs, reward, terminated, truncated, infos = env.step(policy.predict(obs)[0])
        policy.update_gains(infos, "paper")  # the rows auto-reset by this step
    """

    def __init__(
        self,
        layout: NavObservationLayout,
        repulsion: RepulsiveProfile,
        k_a: float | ArrayLike,
        v_max: float,
        *,
        dt: float = DEFAULT_DT,
        integrator: Integrator = "flow",
        substeps: int = DEFAULT_SUBSTEPS,
        speed: Speed = "gradient",
        slow_radius: float | None = None,
        robot_radius: float = 0.0,
    ) -> None:
        check_policy_inputs(layout, repulsion, "layout (AnalyticNavPolicy: u = -grad phi needs the obstacle table)")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator={integrator!r}: must be one of {INTEGRATORS}")
        as_int(substeps, "substeps", minimum=1)
        if speed not in SPEEDS:
            raise ValueError(f"speed={speed!r}: must be one of {SPEEDS}")
        self.layout = layout
        self.repulsion = repulsion
        self.v_max = as_real(v_max, "v_max", minimum=0.0, strict=True)
        self.dt = as_real(dt, "dt", minimum=0.0, strict=True)
        self.integrator: Integrator = integrator
        self.substeps = int(substeps)
        self.speed: Speed = speed
        self.slow_radius = (
            self.v_max * self.dt
            if slow_radius is None
            else as_real(slow_radius, "slow_radius", minimum=0.0, strict=True)
        )
        self.robot_radius = as_real(robot_radius, "robot_radius", minimum=0.0)
        self.k_a: float | NDArray[np.float64] = 0.0
        self._gains_seen = False
        self.set_gain(k_a)

    def set_gain(self, k_a: float | ArrayLike) -> None:
        """Set one gain, or one per batch row ``(B,)``; every gain must be finite and > 0."""
        self.k_a = checked_gain(k_a)

    # -- construction from scenes and envs -------------------------------------------------------------------
    @classmethod
    def for_scene(
        cls,
        scene: NavScene,
        layout: NavObservationLayout,
        gain: Gain = "paper",
        *,
        factor: float = PAPER_GAIN_FACTOR,
        v_max: float = 1.0,
        dt: float = DEFAULT_DT,
        integrator: Integrator = "flow",
        substeps: int = DEFAULT_SUBSTEPS,
        speed: Speed = "gradient",
        slow_radius: float | None = None,
    ) -> AnalyticNavPolicy:
        """A policy for ``scene`` with gain mode ``gain`` (see :func:`scene_gain`)."""
        k_a = scene_gain(scene, gain, factor)
        return cls(
            layout,
            scene.repulsion,
            k_a,
            v_max,
            dt=dt,
            integrator=integrator,
            substeps=substeps,
            speed=speed,
            slow_radius=slow_radius,
            robot_radius=scene.robot_radius,
        )

    @classmethod
    def for_env(
        cls,
        env: Any,
        gain: Gain = "paper",
        *,
        factor: float = PAPER_GAIN_FACTOR,
        integrator: Integrator = "flow",
        substeps: int = DEFAULT_SUBSTEPS,
        speed: Speed = "gradient",
        slow_radius: float | None = None,
    ) -> AnalyticNavPolicy:
        """A policy for a single RantzerNav env's current scene (after ``reset``), its layout, ``v_max``
        and ``dt``.

        With random scenes and a scene-dependent gain, take the gain from each reset info (:meth:`update_gains`,
        the env made with ``report_gains``) or rebind (:meth:`bind_scene`).
        """
        base = env.unwrapped
        if base.scene is None:
            raise ValueError("env: reset the env first; the policy binds to its current scene")
        cfg = base.config
        return cls.for_scene(
            base.scene,
            base.layout,
            gain,
            factor=factor,
            v_max=cfg.v_max,
            dt=cfg.dt,
            integrator=integrator,
            substeps=substeps,
            speed=speed,
            slow_radius=slow_radius,
        )

    @classmethod
    def for_vector_env(
        cls,
        env: Any,
        gain: Gain = "paper",
        *,
        factor: float = PAPER_GAIN_FACTOR,
        integrator: Integrator = "flow",
        substeps: int = DEFAULT_SUBSTEPS,
        speed: Speed = "gradient",
        slow_radius: float | None = None,
    ) -> AnalyticNavPolicy:
        """A policy with one gain per row of a batched RantzerNav env (call after ``reset``).

        With random scenes and a scene-dependent gain, take the gains of the rows that were auto-reset from
        the step's infos (:meth:`update_gains`, the env made with ``report_gains``).
        """
        base = env.unwrapped
        cfg = base.config
        scenes = [base.scene_at(i) for i in range(base.num_envs)]
        policy = cls(
            base.layout,
            scenes[0].repulsion,
            1.0,
            cfg.v_max,
            dt=cfg.dt,
            integrator=integrator,
            substeps=substeps,
            speed=speed,
            slow_radius=slow_radius,
            robot_radius=scenes[0].robot_radius,
        )
        policy.bind_rows(scenes, gain, factor=factor)
        return policy

    def bind_scene(self, scene: NavScene, gain: Gain, *, factor: float = PAPER_GAIN_FACTOR) -> None:
        """Bind a single scene's gain (its repulsion must be the policy's)."""
        self._check_repulsion(scene)
        self.set_gain(scene_gain(scene, gain, factor))

    def bind_rows(
        self,
        scenes: Sequence[NavScene],
        gain: Gain,
        *,
        factor: float = PAPER_GAIN_FACTOR,
        rows: ArrayLike | None = None,
    ) -> None:
        """One gain per batch row from one scene per row; with ``rows``, only those rows are updated."""
        for scene in scenes:
            self._check_repulsion(scene)
        memo: dict[int, float] = {}  # rows sharing a scene (a fixed scene) share its gain: computed once
        for s in scenes:
            if id(s) not in memo:
                memo[id(s)] = scene_gain(s, gain, factor)
        gains = np.array([memo[id(s)] for s in scenes], dtype=np.float64)
        if rows is None:
            self.set_gain(gains)
            return
        idx = np.asarray(rows, dtype=np.intp).reshape(-1)
        if not isinstance(self.k_a, np.ndarray):
            raise ValueError("rows: the policy has a single gain; bind every row first")
        if idx.shape != gains.shape:
            raise ValueError(f"rows: {idx.size} rows given for {gains.size} scenes")
        k_a = self.k_a.copy()
        k_a[idx] = gains
        self.set_gain(k_a)

    def update_gains(self, infos: Mapping[str, Any], gain: str = "paper") -> None:
        """Take the ``"paper"`` gain from an env's ``infos["gains"]``.

        A single env's reset info binds the one gain; a batched env's infos (of a reset or of a step that
        auto-reset rows, ``infos["gains"]["_paper"]`` their mask) update the rows that started an episode,
        so each row acts with the gain of the scene it holds. The first call needs ``infos["gains"]`` (the
        env made with ``report_gains=("paper",)``); later infos without it (no row restarted) change
        nothing. The env reports no other gain: bind ``"safe"`` from the scenes (:meth:`bind_rows`).
        """
        if gain != "paper":
            raise ValueError(
                f"gain={gain!r}: the env reports only the 'paper' gain; bind {gain!r} from the scenes with "
                "bind_rows(scenes, gain, rows=...) (scene_at(i) of the rows that were reset)"
            )
        reported = infos.get("gains")
        if reported is None:
            if not self._gains_seen:
                raise ValueError(
                    "infos: no 'gains' entry; make the env with report_gains=(" + repr(gain) + ",) and pass "
                    "the infos of its reset first"
                )
            return
        if gain not in reported:
            raise ValueError(f"infos['gains']: no {gain!r} gain; make the env with report_gains including {gain!r}")
        value = np.asarray(reported[gain], dtype=np.float64)
        mask = reported.get(f"_{gain}")
        if value.ndim == 0:
            self.set_gain(float(value))
        else:
            rows = np.flatnonzero(np.ones(value.shape, dtype=bool) if mask is None else np.asarray(mask))
            if np.any(value[rows] <= 0):
                bad = rows[value[rows] <= 0][:10].tolist()
                raise ValueError(f"infos['gains'][{gain!r}]: rows {bad} have no positive gain (no obstacles?)")
            if rows.size == value.size:
                self.set_gain(value)
            elif not isinstance(self.k_a, np.ndarray) or self.k_a.shape != value.shape:
                raise ValueError(f"infos['gains']: only rows {rows[:10].tolist()} given; pass the reset infos first")
            else:
                k_a = self.k_a.copy()
                k_a[rows] = value[rows]
                self.set_gain(k_a)
        self._gains_seen = True

    def _check_repulsion(self, scene: NavScene) -> None:
        if scene.repulsion != self.repulsion:
            raise ValueError(
                f"scene {scene.name!r}: repulsion {scene.repulsion} differs from the policy's {self.repulsion}"
            )
        if scene.robot_radius != self.robot_radius:
            raise ValueError(
                f"scene {scene.name!r}: robot_radius {scene.robot_radius} differs from the policy's {self.robot_radius}"
            )

    # -- the controller --------------------------------------------------------------------------------------
    def _decode(self, obs: ArrayLike) -> tuple[dict[str, NDArray[Any]], NDArray[np.float64], bool]:
        """Decoded fields of ``(B, obs_dim)`` rows, the gain of each row ``(B,)``, and whether ``obs`` was 1-d."""
        fields, n, single = decode_rows(self.layout, obs)
        gains = np.asarray(self.k_a, dtype=np.float64)
        if gains.ndim == 0:
            gains = np.full(n, float(gains))
        if gains.shape != (n,):
            raise ValueError(f"obs: {n} rows for a policy bound to {gains.shape[0]} rows")
        return fields, gains, single

    def velocity(self, obs: ArrayLike) -> NDArray[np.float64]:
        """``u = -grad phi`` (``speed="rescaled"``: ``-s grad phi``) at the robot, from observations
        ``(obs_dim,)`` or ``(B, obs_dim)``.

        The controller's field at the sampling instant (what ``"euler"`` holds), for either integrator.
        """
        fields, gains, single = self._decode(obs)
        grad = local_grad_phi(
            *table_args(fields),
            gains,
            self.repulsion,
        )
        if self.speed == "rescaled":
            scale = speed_rescaling(fields["goal"], grad, speed=self.v_max, slow_radius=self.slow_radius)
            grad = grad * scale[:, None]
        u = -grad
        return u[0] if single else u

    def displacement(self, obs: ArrayLike) -> NDArray[np.float64]:
        """The displacement the action commands over one period ``dt``, ``(2,)`` or ``(B, 2)``.

        ``"flow"``: the saturated flow's displacement; ``"euler"``: ``dt sat_{v_max}(-grad phi)``.
        """
        return self._unit_action(obs) * (self.v_max * self.dt)

    def _wall_box(self, fields: dict[str, NDArray[Any]]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """The displacements ``(lo, hi)`` ``(B, 2)`` that keep the robot disc inside the sensed walls (the
        arena: the offsets to ``x_min, y_min`` and to ``x_max, y_max``, moved in by the robot radius;
        ``-inf`` / ``inf`` for an unsensed wall), or None without wall rows."""
        if "wall_offset" not in fields:
            return None
        w = fields["wall_offset"]
        valid = fields["wall_valid"]
        rho = self.robot_radius
        lo = np.stack([w[:, 0, 0], w[:, 2, 1]], axis=1) + rho
        hi = np.stack([w[:, 1, 0], w[:, 3, 1]], axis=1) - rho
        lo = np.where(np.stack([valid[:, 0], valid[:, 2]], axis=1), lo, -np.inf)
        hi = np.where(np.stack([valid[:, 1], valid[:, 3]], axis=1), hi, np.inf)
        return lo, hi

    def _unit_action(self, obs: ArrayLike) -> NDArray[np.float64]:
        if self.integrator == "euler":
            a = self.velocity(obs) / self.v_max
        else:
            fields, gains, single = self._decode(obs)
            s = sampled_flow_displacement(
                *table_args(fields),
                gains,
                self.repulsion,
                dt=self.dt,
                max_speed=self.v_max,
                substeps=self.substeps,
                slow_radius=self.slow_radius if self.speed == "rescaled" else None,
                box=self._wall_box(fields),
                box_margin=WALL_MARGIN_STEPS * self.v_max * self.dt,
            )
            a = s[0] / (self.v_max * self.dt) if single else s / (self.v_max * self.dt)
        # A robot touching an obstacle (e.g. a collided row's final observation, rounded to float32) has no
        # gradient: its action is zero.
        a = np.where(np.isfinite(a), a, 0.0)
        norm = np.linalg.norm(a, axis=-1, keepdims=True)
        return np.where(norm > 1.0, a / np.maximum(norm, 1e-300), a)

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """SB3-style: actions ``(2,)`` or ``(B, 2)`` ``float32`` in the unit disc, and ``state`` unchanged.

        A row whose robot touches or overlaps a sensed obstacle (``beta_o <= 0``: the potential is not
        defined there; a collided row's final observation can round to it) gets the zero action.
        """
        del episode_start, deterministic  # memoryless and deterministic
        return self._unit_action(observation).astype(np.float32), state
