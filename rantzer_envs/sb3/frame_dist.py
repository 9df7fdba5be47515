"""Action distributions of :class:`~rantzer_envs.sb3.goal_frame.GoalFramePolicy`, defined in the goal frame.

The policy's Gaussian lives in the goal frame (first axis ``u``, the unit goal direction; second axis ``u``
turned by +90 degrees, reflected by ``sign`` in the mirrored frame). Samples and the mode are rotated into the
world frame and world actions are rotated back for ``log_prob``; a rotation (or reflection) has unit Jacobian,
so the log-probabilities stay exact.

:class:`GoalFrameGaussian` leaves samples unbounded, so the env clips them to its action box component by
component, in the world frame: that clipping does not commute with rotations, and a large mean then moves the
robot in a direction that depends on how the goal lies in the world. :class:`RadialTanhGaussian` squashes the
goal-frame sample ``z`` radially, ``a = tanh(|z|) z / |z|``, into the open unit disk: the world action is inside
the box, the env never clips it, and the policy stays exactly rotation-equivariant at every speed.
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution

#: Squashed actions are kept this far inside the unit circle, so that ``atanh`` of their norm stays finite.
RADIUS_LIMIT = 1.0 - 1e-6


def to_world(u: th.Tensor, a: th.Tensor, sign: th.Tensor | None = None) -> th.Tensor:
    """Goal-frame vectors ``a`` ``(B, 2)`` in the world frame: ``a_0 u + sign a_1 u_perp``."""
    a1 = a[:, 1] if sign is None else sign * a[:, 1]
    return th.stack((a[:, 0] * u[:, 0] - a1 * u[:, 1], a[:, 0] * u[:, 1] + a1 * u[:, 0]), dim=1)


def to_goal(u: th.Tensor, a: th.Tensor, sign: th.Tensor | None = None) -> th.Tensor:
    """World vectors ``a`` ``(B, 2)`` in the goal frame (the inverse of :func:`to_world`)."""
    a1 = -a[:, 0] * u[:, 1] + a[:, 1] * u[:, 0]
    return th.stack((a[:, 0] * u[:, 0] + a[:, 1] * u[:, 1], a1 if sign is None else sign * a1), dim=1)


class GoalFrameGaussian(DiagGaussianDistribution):
    """A diagonal Gaussian in the goal frame, seen in the world frame (samples and mode rotated by ``u``)."""

    def __init__(self, action_dim: int) -> None:
        super().__init__(action_dim)
        self.axis: th.Tensor | None = None
        self.sign: th.Tensor | None = None

    def with_axis(self, axis: th.Tensor, sign: th.Tensor | None = None) -> GoalFrameGaussian:
        """Set the goal axis ``u`` ``(B, 2)`` and, for a mirrored frame, the lateral sign ``(B,)``."""
        self.axis = axis
        self.sign = sign
        return self

    def _u(self) -> th.Tensor:
        if self.axis is None:
            raise RuntimeError("GoalFrameGaussian: with_axis() was not called")
        return self.axis

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return super().log_prob(to_goal(self._u(), actions, self.sign))

    def sample(self) -> th.Tensor:
        return to_world(self._u(), super().sample(), self.sign)

    def mode(self) -> th.Tensor:
        return to_world(self._u(), super().mode(), self.sign)

    def actions_from_params(
        self,
        mean_actions: th.Tensor,
        log_std: th.Tensor,
        deterministic: bool = False,
        *,
        axis: th.Tensor | None = None,
        sign: th.Tensor | None = None,
    ) -> th.Tensor:
        """World actions from goal-frame parameters; ``axis`` (the goal axis ``u``) is required."""
        if axis is None:
            raise ValueError("axis: GoalFrameGaussian needs the goal axis u (B, 2) to produce world actions")
        self.proba_distribution(mean_actions, log_std)
        return self.with_axis(axis, sign).get_actions(deterministic=deterministic)

    def log_prob_from_params(
        self,
        mean_actions: th.Tensor,
        log_std: th.Tensor,
        *,
        axis: th.Tensor | None = None,
        sign: th.Tensor | None = None,
    ) -> tuple[th.Tensor, th.Tensor]:
        """World actions and their log-probabilities from goal-frame parameters (``axis`` required)."""
        actions = self.actions_from_params(mean_actions, log_std, axis=axis, sign=sign)
        return actions, self.log_prob(actions)


class RadialTanhGaussian(GoalFrameGaussian):
    """A goal-frame Gaussian ``z ~ N(mean, std)`` squashed radially into the unit disk, ``a = tanh(|z|) z / |z|``.

    The map keeps directions and is a bijection of the plane onto the open unit disk, so ``log_prob`` of a world
    action inverts it exactly: ``|z| = atanh(|a|)``, and the log-density is the Gaussian's at ``z`` minus
    ``log |det J|`` with ``det J = (1 - |a|^2) |a| / |z|`` (radial factor ``sech^2 |z|`` times tangential factor
    ``tanh |z| / |z|``). Norms are capped at :data:`RADIUS_LIMIT`. The entropy has no closed form: ``entropy``
    returns None and PPO then uses the sample estimate ``-log_prob``. The mode is the squashed mean.
    """

    @staticmethod
    def squash(z: th.Tensor) -> th.Tensor:
        """``tanh(|z|) z / |z|`` per row of ``z`` ``(B, 2)`` (the identity's slope at ``z = 0``)."""
        r = th.linalg.vector_norm(z, dim=1, keepdim=True)
        scale = th.where(r > 1e-6, th.tanh(r) / th.clamp(r, min=1e-6), th.ones_like(r))
        return z * scale

    @staticmethod
    def unsquash(a: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The preimage ``z`` of goal-frame actions ``a`` ``(B, 2)`` and ``log |det J|`` of the squash at ``z``."""
        r_a = th.clamp(th.linalg.vector_norm(a, dim=1, keepdim=True), max=RADIUS_LIMIT)
        r_z = th.atanh(r_a)
        small = r_a < 1e-6
        ratio = th.where(small, th.ones_like(r_a), r_z / th.clamp(r_a, min=1e-6))  # |z| / |a|
        z = a * ratio
        log_det = th.log1p(-r_a * r_a) - th.log(ratio)
        return z, log_det[:, 0]

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        z, log_det = self.unsquash(to_goal(self._u(), actions, self.sign))
        return DiagGaussianDistribution.log_prob(self, z) - log_det

    def entropy(self) -> th.Tensor | None:
        return None

    def sample(self) -> th.Tensor:
        return to_world(self._u(), self.squash(DiagGaussianDistribution.sample(self)), self.sign)

    def mode(self) -> th.Tensor:
        return to_world(self._u(), self.squash(DiagGaussianDistribution.mode(self)), self.sign)
