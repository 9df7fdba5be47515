"""An equivariant team policy for ``formation_v1``: one graph network shared by every robot, any ``N``.

:class:`~rantzer_envs.sb3.team_policy.TeamSetPolicy` reads every row through an MLP and lets the actor's MLP
turn the pooled features into a velocity in the world frame: it must learn, separately for every direction,
that a robot moves *towards* its neighbours' error and *away* from a robot in contact. This policy builds that
symmetry in. Its mean action is a sum of messages, one per sensed row (a graph neighbour's edge error, a sensed
robot, obstacle or wall) and two for the robot's own aggregates, each message a learned pair of scalars times
the row's direction and that direction turned by 90 degrees::

    mu_i = squash( sum_rows [ w_par(row, ctx) dir(v_row) + w_perp(row, ctx) R90 dir(v_row) ]
                   + b_a(ctx) dir(A) + b_a'(ctx) R90 dir(A) + b_g(ctx) dir(G) + b_g'(ctx) R90 dir(G) )

with ``A = -sum_j e_ij`` (the direction of controller (8)'s attraction, docs/theory.md, "Formations"), ``G`` the
goal offset (zeros in the shape task), ``dir(v) = v / sqrt(|v|^2 + eps^2)`` and ``squash(m) = m tanh(|m|)/|m|``
(the unit disc of the action space). The scalars come from MLPs of rotation-invariant features only: each row's
length (fine, squashed and log scales) and its cosine and sine to ``A`` and to ``G``, and a context ``ctx`` of
the robot's own invariants and of every set's rows pooled by a masked sum and max (deep sets, as
:class:`TeamSetPolicy`'s). So the policy is:

* invariant under any permutation of the neighbour slots, the sensed robots and the sensed obstacles, and of
  the padding, hence defined for every ``N`` (it is trained on ``N`` from 3 to 8 and run on 16 and 32);
* equivariant under rotations of the world: rotating every offset of an observation rotates the action. (Not
  under reflections: the ``R90`` terms may learn a handedness, a rule such as "pass on the right", which is
  how two robots that must swap places avoid the head-on deadlock of a potential field.)

Controller (8) is one member of this family (``w_par`` of a neighbour ``-k_f |e|``, of a sensed robot the
repulsion's derivative); nothing of it is in the initial weights, which are SB3's and PyTorch's (training from
scratch). The critic is SB3's MLP on the invariant context.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from rantzer_envs.sb3.team_policy import ROBOT_SCALE, layout_of, masked_pool, team_parameters, team_setup

#: ``eps`` of ``dir(v)`` (in ``L``): below it a direction fades out linearly, so that messages are smooth at 0.
DIRECTION_EPS = 0.01
#: Orthogonal-init gain of the last layer of every message MLP (SB3's actor head uses 0.01).
MESSAGE_GAIN = 0.1
#: Width of :func:`length_features`.
LENGTH_FEATURES = 4
#: Width of a row's invariant features: its length features, the cosine and sine to ``A`` and to ``G``.
ROW_FEATURES = LENGTH_FEATURES + 4
#: Width of the robot's own invariants: the length features of ``A`` and ``G``, the cosine and sine between them,
#: the goal flag and the counts of valid neighbours, sensed robots and sensed obstacles.
OWN_FEATURES = 2 * LENGTH_FEATURES + 2 + 1 + 3


def length_features(n: torch.Tensor) -> torch.Tensor:
    """Features of lengths ``(..., 1)`` -> ``(..., 4)``: ``clip(10 n, 0, 1)``, ``clip(n, 0, 2)``, ``n / (1 + n)``
    and ``log(1 + 10 n)``."""
    return torch.cat(
        [torch.clamp(10.0 * n, 0.0, 1.0), torch.clamp(n, 0.0, 2.0), n / (1.0 + n), torch.log1p(10.0 * n)], dim=-1
    )


def direction(v: torch.Tensor) -> torch.Tensor:
    """``v / sqrt(|v|^2 + eps^2)`` of 2-vectors ``(..., 2)``: the unit vector of ``v``, fading to 0 below ``eps``."""
    return v * torch.rsqrt((v * v).sum(dim=-1, keepdim=True) + DIRECTION_EPS**2)


def turn(v: torch.Tensor) -> torch.Tensor:
    """``v`` turned by +90 degrees: ``(x, y) -> (-y, x)``."""
    return torch.stack([-v[..., 1], v[..., 0]], dim=-1)


def cos_sin(d: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
    """``(d . ref, d x ref)`` of directions ``(B, S, 2)`` and references ``(B, 2)`` -> ``(B, S, 2)``."""
    r = ref.unsqueeze(1)
    return torch.stack([(d * r).sum(dim=-1), d[..., 0] * r[..., 1] - d[..., 1] * r[..., 0]], dim=-1)


def squash(m: torch.Tensor) -> torch.Tensor:
    """``m tanh(|m|) / |m|`` of 2-vectors: the plane onto the open unit disc, the identity to first order at 0."""
    n = torch.linalg.vector_norm(m, dim=-1, keepdim=True)
    return m * torch.where(n > 1e-6, torch.tanh(n) / torch.clamp(n, min=1e-6), 1.0 - n * n / 3.0)


def _mlp(n_in: int, hidden: int, n_out: int, last_relu: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = [nn.Linear(n_in, hidden), nn.Tanh(), nn.Linear(hidden, n_out)]
    if last_relu:
        layers.append(nn.ReLU())
    return nn.Sequential(*layers)


#: The sets of rows, in the order of the rows and of the context's pooled features.
SETS = ("neighbour", "robot", "obstacle", "wall")
#: Columns of a row's features: :data:`ROW_FEATURES`, an obstacle's (inflated) radius and the distance from the
#: robot's centre to its surface (0 in the other sets), and the one-hot of its set.
ROW_COLUMNS = ROW_FEATURES + 2 + len(SETS)
#: Divisor of a set's masked sum in the context.
SUM_SCALE = {"neighbour": 4.0, "robot": 4.0, "obstacle": 2.0, "wall": 2.0}


class TeamEquivariantExtractor(BaseFeaturesExtractor):
    """The invariant context of one robot's ``formation_v1`` table observation and its equivariant mean action.

    ``forward`` returns ``(B, F + 2)``: the context (``F = features_dim`` columns, the critic's features)
    followed by the messages' sum (module docstring), which :class:`TeamEquivariantPolicy` takes off and makes
    its Gaussian's mean. All rows of all sets go through one embedding MLP and one message MLP, told apart by
    the one-hot of their set; the message MLP's first layer is split into the row's part and the context's part
    (computed once per robot: the same map as one layer on the concatenation).

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        ``(size,)``, the size of ``layout``'s table observation.
    layout : mapping
        ``max_degree``, ``max_sensed``, ``max_obstacles``, ``goal_flag`` (see
        :data:`~rantzer_envs.sb3.team_policy.LAYOUT_KEYS`).
    hidden, width : int
        Hidden width of every MLP, and width of a row's pooled embedding.
    """

    def __init__(
        self, observation_space: spaces.Box, layout: Mapping[str, Any] | None = None, hidden: int = 64, width: int = 32
    ) -> None:
        lay = layout_of(layout or {})
        size = int(observation_space.shape[0])
        if size != lay.size:
            raise ValueError(
                f"observation_space: size {size}, but layout {dict(layout or {})} gives table observations of "
                f"size {lay.size}; pass the formation_v1 max_degree, max_sensed, max_obstacles and goal_flag"
            )
        context = OWN_FEATURES + 2 * width * len(SETS)
        super().__init__(observation_space, context)  # forward also returns the mean: 2 columns beyond these
        self.layout = lay
        self._slices = {k: (v.start, v.stop) for k, v in lay.slices.items()}
        counts = (lay.max_degree, lay.max_sensed, lay.max_obstacles, 4)
        bounds = [0]
        for c in counts:
            bounds.append(bounds[-1] + c)
        self._bounds = tuple(itertools.pairwise(bounds))
        onehot = torch.zeros(bounds[-1], len(SETS))
        for k, (a, b) in enumerate(self._bounds):
            onehot[a:b, k] = 1.0
        self.onehot: torch.Tensor
        self.register_buffer("onehot", onehot, persistent=False)
        self.embed = _mlp(ROW_COLUMNS, hidden, width)
        self.message_rows = nn.Linear(ROW_COLUMNS, hidden)
        self.message_context = nn.Linear(context, hidden, bias=False)
        self.message = nn.Sequential(nn.Tanh(), nn.Linear(hidden, 2))
        self.own_message = _mlp(context, hidden, 4, last_relu=False)

    def _field(self, obs: torch.Tensor, name: str, width: int) -> torch.Tensor:
        a, b = self._slices[name]
        return obs[:, a:b].reshape(obs.shape[0], -1, width)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        obs = observations.float()
        n = obs.shape[0]
        errors = self._field(obs, "errors", 2)
        nvalid = self._field(obs, "neighbour_valid", 1)[..., 0]
        robots = self._field(obs, "robots", 3)
        obst = self._field(obs, "obstacles", 4)
        walls = self._field(obs, "walls", 3)
        # every row: its vector (in L; a sensed robot's times ROBOT_SCALE), its two extra columns, its flag
        vec = torch.cat([errors, robots[..., 0:2] * ROBOT_SCALE, obst[..., 0:2], walls[..., 0:2]], dim=1)
        length = torch.linalg.vector_norm(vec, dim=-1, keepdim=True)
        radius = obst[..., 2:3]
        pad = vec.new_zeros(n, errors.shape[1] + robots.shape[1], 2)
        extra = torch.cat(
            [
                pad,
                torch.cat([radius, length[:, self._bounds[2][0] : self._bounds[2][1]] - radius], -1),
                vec.new_zeros(n, 4, 2),
            ],
            dim=1,
        )
        mask = torch.cat([nvalid, robots[..., 2], obst[..., 3], walls[..., 2]], dim=1) > 0.5
        attraction = -(errors * nvalid.unsqueeze(-1)).sum(dim=1)
        if self.layout.goal_flag:
            a, b = self._slices["goal"]
            goal = obs[:, a:b]
            flag = obs[:, self._slices["goal_flag"][0]].unsqueeze(-1)
        else:
            goal = torch.zeros_like(attraction)
            flag = torch.zeros_like(attraction[:, :1])
        dir_a, dir_g = direction(attraction), direction(goal)
        d = direction(vec)
        f = torch.cat(
            [length_features(length), cos_sin(d, dir_a), cos_sin(d, dir_g), extra, self.onehot.expand(n, -1, -1)],
            dim=-1,
        )
        h = self.embed(f)
        pooled = [masked_pool(h[:, a:b], mask[:, a:b], SUM_SCALE[k]) for k, (a, b) in zip(SETS, self._bounds)]
        counts = torch.stack([mask[:, a:b].float().sum(1) for a, b in self._bounds[:3]], dim=-1)
        counts = counts / counts.new_tensor([self.layout.max_degree, 4.0, 2.0])
        own = torch.cat(
            [
                length_features(torch.linalg.vector_norm(attraction, dim=-1, keepdim=True)),
                length_features(torch.linalg.vector_norm(goal, dim=-1, keepdim=True)),
                cos_sin(dir_a.unsqueeze(1), dir_g)[:, 0],
                flag,
                counts,
            ],
            dim=-1,
        )
        context = torch.cat([own, *pooled], dim=-1)
        w = self.message(self.message_rows(f) + self.message_context(context).unsqueeze(1))
        w = w * mask.unsqueeze(-1)
        total = (w[..., 0:1] * d + w[..., 1:2] * turn(d)).sum(dim=1)
        b = self.own_message(context)
        total = total + b[:, 0:1] * dir_a + b[:, 1:2] * turn(dir_a) + b[:, 2:3] * dir_g + b[:, 3:4] * turn(dir_g)
        return torch.cat([context, total], dim=-1)


class TeamEquivariantPolicy(ActorCriticPolicy):
    """SB3's actor-critic policy whose Gaussian mean is :class:`TeamEquivariantExtractor`'s equivariant action.

    The critic is SB3's value MLP (``net_arch["vf"]``) on the invariant context; the actor has no MLP of its
    own (``net_arch["pi"]`` must be empty), and its log standard deviation is SB3's state-independent one.

    Parameters
    ----------
    layout : mapping
        The ``formation_v1`` observation arguments (:data:`~rantzer_envs.sb3.team_policy.LAYOUT_KEYS`).
    set_hidden, set_width : int
        Hidden width of the extractor's MLPs and width of a row's pooled embedding.
    mean_scale : float
        The summed messages are multiplied by ``mean_scale`` before the squash onto the unit disc.
    **kwargs
        ``ActorCriticPolicy``'s (``net_arch``, ``activation_fn``, ``log_std_init``, ...).
    """

    #: The options of :func:`~rantzer_envs.sb3.team_policy.team_setup`.
    mean_scale: float
    team_layout: dict[str, Any]
    set_hidden: int
    set_width: int

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Any,
        layout: Mapping[str, Any] | None = None,
        set_hidden: int = 64,
        set_width: int = 32,
        mean_scale: float = 1.0,
        **kwargs: Any,
    ) -> None:
        if not isinstance(action_space, spaces.Box) or action_space.shape != (2,):
            raise ValueError(f"action_space={action_space!r}: must be formation_v1's Box of shape (2,) (holonomic)")
        net_arch = kwargs.get("net_arch")
        if isinstance(net_arch, Mapping) and net_arch.get("pi"):
            raise ValueError(f"net_arch.pi={net_arch['pi']!r}: must be empty (the actor's mean is the extractor's)")
        if net_arch is None or isinstance(net_arch, list):
            kwargs["net_arch"] = {"pi": [], "vf": list(net_arch or [64, 64])}
        team_setup(self, TeamEquivariantExtractor, layout, set_hidden, set_width, mean_scale, kwargs)
        self._mean: torch.Tensor | None = None
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
        extractors = {id(e): e for e in (self.pi_features_extractor, self.vf_features_extractor)}
        for extractor in extractors.values():
            assert isinstance(extractor, TeamEquivariantExtractor)
            for mlp in (extractor.message, extractor.own_message):
                last = mlp[-1]
                assert isinstance(last, nn.Linear)
                nn.init.orthogonal_(last.weight, gain=MESSAGE_GAIN)
                nn.init.zeros_(last.bias)

    def extract_features(self, obs: Any, features_extractor: Any = None) -> Any:
        """The context (for SB3's heads); the mean action is kept for :meth:`_get_action_dist_from_latent`."""
        features = super().extract_features(obs, features_extractor)
        if isinstance(features, tuple):
            pi, vf = features
            self._mean = pi[..., -2:]
            return pi[..., :-2], vf[..., :-2]
        self._mean = features[..., -2:]
        return features[..., :-2]

    def get_distribution(self, obs: Any) -> Any:
        """SB3's (``predict`` takes this path), through :meth:`extract_features` so that the mean is this
        observation's (SB3's calls the extractor directly)."""
        features = self.extract_features(obs, self.pi_features_extractor)
        return self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(features))

    def predict_values(self, obs: Any) -> torch.Tensor:
        """SB3's, through :meth:`extract_features` (the context without the mean columns)."""
        features = self.extract_features(obs, self.vf_features_extractor)
        return self.value_net(self.mlp_extractor.forward_critic(features))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(team_parameters(self))
        return data

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor) -> Any:
        """SB3's diagonal Gaussian around ``squash(mean_scale * messages)``."""
        m = self._mean
        assert m is not None and m.shape[0] == latent_pi.shape[0]
        return self.action_dist.proba_distribution(squash(self.mean_scale * m), self.log_std)
