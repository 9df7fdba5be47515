"""The compiled step of the batched formation_v1 (``kernels="numba"``): a base class of the engine.

:class:`FormationFastStep` runs the motion and the observation of
:class:`~rantzer_envs.envs.formation.v1.engine.FormationBatch` on the loops of
:mod:`~rantzer_envs.envs.formation.v1.fast_kernels` when they apply (table observations, at most
:data:`~rantzer_envs.envs.nav.single.SCAN_LIMIT` obstacles, at most
:data:`~rantzer_envs.envs.formation.v1.kernels.BRUTE_FORCE_MAX` robots per copy); the lidar mode, large scenes
and large teams keep the numpy path, and so do robots with a heading (``kinematics="unicycle"`` or
``"diff_drive"``): their arc motion and arc contact are the navigation env's numpy functions (one copy of each
equation), which these loops do not compile. The rules, their order and the results are the numpy engine's: the
resets, the reward terms and the endings stay in the engine. numba is optional (the ``fast`` extra); without it
``kernels="auto"`` picks numpy.
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rantzer_envs.envs.formation.v1 import kernels as K
from rantzer_envs.envs.formation.v1.compiled import compiled_kernels, resolve_kernels
from rantzer_envs.envs.formation.v1.layout import FormationV1Layout
from rantzer_envs.world.contact import _CANDIDATE_SLACK
from rantzer_envs.world.pymunk_world import CONTACT_SKIN

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class FormationFastStep:
    """The compiled motion and observation (see the module docstring); the engine's state is read, not copied."""

    kernels: str  #: "numba" or "numpy": what the step runs on where the compiled path applies
    _fast: ModuleType | None
    # the engine's state and constants (set by FormationBatch.__init__ and its resets)
    config: Any
    layout: FormationV1Layout
    num_envs: int
    num_agents: int
    _indexed: bool
    _kin: Any
    _q: FloatArray
    _obstacles: FloatArray
    _lo: FloatArray
    _hi: FloatArray
    _inner_lo: FloatArray
    _inner_hi: FloatArray
    _floor: float
    _pair_reach: float
    _contact: float
    _r_a: float
    _active: float
    _d: float
    _tol2: float
    _scale_vec: FloatArray
    _neighbours: NDArray[np.int64]
    _offset: FloatArray
    _nvalid: BoolArray
    _slot: FloatArray
    _gamma: FloatArray
    _goal_pot: FloatArray
    _obs: NDArray[np.float32]
    _started: bool

    if TYPE_CHECKING:

        def _observe_all(self, world: Any = None) -> tuple[NDArray[np.float32], BoolArray]: ...

    def _init_kernels(self, kernels: object) -> None:
        """Resolve ``kernels`` (``ValueError`` for a bad value, or ``"numba"`` without numba)."""
        self.kernels = resolve_kernels(kernels)
        self._fast = compiled_kernels() if self.kernels == "numba" else None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_fast"] = None  # compiled code (a module): found again on unpickling
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        # where numba cannot be imported the engine continues on numpy (the same results)
        self._fast = compiled_kernels() if self.kernels == "numba" else None
        if self._fast is None and self.kernels == "numba":
            self.kernels = "numpy"
            if self._started:  # the numpy step reads the world it cached at the last observation
                self._observe_all()

    def _compiled_step_applies(self) -> bool:
        """Whether the motion and the observation run on the compiled kernels."""
        return (
            self._fast is not None
            and self.layout.mode == "table"
            and not self._indexed
            and self.num_agents <= K.BRUTE_FORCE_MAX
            and self._kin is None
        )

    def _starts(self) -> NDArray[np.int64]:
        """The first observation column of each field the compiled observation writes (``goal``: -1 if none)."""
        s = self.layout.slices
        names = ("errors", "neighbour_valid", "robots", "obstacles", "walls", "goal")
        return np.array([s[k].start if k in s else -1 for k in names], dtype=np.int64)

    def _move_compiled(self, actions: FloatArray, resetting: BoolArray) -> tuple[FloatArray, BoolArray]:
        """New positions ``(R, 2)`` and the robots held back ``(R,)`` for finite ``actions`` ``(R, 2)``; the rows
        of ``resetting`` ``(B,)`` copies stay put."""
        fast = self._fast
        assert fast is not None
        rows = self._q.shape[0]
        new = np.empty((rows, 2))
        collided = np.zeros(rows, dtype=bool)
        fast.move_rows(
            self._q, np.ascontiguousarray(actions, dtype=np.float64), float(self.config.step_length), resetting,
            self.num_agents, self._obstacles, self._inner_lo, self._inner_hi, self._lo,
            self._hi, float(self._floor), _CANDIDATE_SLACK, CONTACT_SKIN, float(self._pair_reach),
            float(self._contact), K.HOLD_ROUNDS, float(self._r_a), new, collided,
        )  # fmt: skip
        return new, collided

    def _observe_compiled(self) -> tuple[NDArray[np.float32], BoolArray] | None:
        """The engine's ``_observe_all`` on the compiled kernels: observations ``(B, N, D)`` and the success of
        each copy ``(B,)``, caching the observations, ``gamma`` and the goal potential; None when a robot drops
        an active zone or lies outside its arena (the numpy path then raises the error or writes the rows)."""
        fast = self._fast
        assert fast is not None
        cfg = self.config
        rows = self._q.shape[0]
        obs = np.zeros((rows, self.layout.size), dtype=np.float32)
        gamma = np.empty(rows)
        goal_pot = np.empty(rows)
        success = np.empty(self.num_envs, dtype=bool)
        status = fast.observe_rows(
            self._q, self.num_agents, self._neighbours, self._offset, self._nvalid, self._slot, self._obstacles,
            self._lo, self._hi, float(self._pair_reach), int(cfg.max_sensed), int(cfg.max_obstacles),
            float(cfg.spec.sensing_range), float(self._active), float(self._d), float(self._r_a),
            cfg.task == "goal", float(self._tol2), self._starts(), self._scale_vec, obs, gamma, goal_pot, success,
        )  # fmt: skip
        if status != fast.OK:
            return None
        self._gamma = gamma
        self._goal_pot = goal_pot
        self._obs = obs.reshape(self.num_envs, self.num_agents, -1)
        return self._obs, success
