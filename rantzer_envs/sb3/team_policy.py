"""A permutation-invariant team policy for ``formation_v1``: one deep-sets network shared by every robot, any ``N``.

Each robot reads its own ``formation_v1`` table observation (its size fixed by ``max_degree`` ``D``,
``max_sensed`` ``K`` and ``max_obstacles`` ``K_o``, independent of ``N``). :class:`FormationSetExtractor` splits it
into sets of rows (:class:`~rantzer_envs.envs.formation.v1.layout.FormationV1Layout`):

* the graph neighbours, one row per slot: the edge error ``q_i - q_j - c_ij``;
* the sensed robots, one row each: the offset ``q_j - q_i``;
* the sensed obstacles: the offset to the centre and the (inflated) radius;
* the four walls: the offset to each wall in range;

and the goal columns (``goal_flag=True``: the offset to the goal slot and the flag, zeros in the shape task).
Every row of a set goes through the same small MLP (``phi`` of the set); the rows that the observation marks
valid are pooled by a masked sum and a masked max, so the features do not depend on the order of the rows (nor
on the padding): the policy is invariant under any permutation of the neighbour slots, of the sensed robots and
of the sensed obstacles. The pooled features, the goal embedding, the valid counts and the features of the sum
of the edge errors (the direction of controller (8)'s attraction, see docs/theory.md, "Formations") feed SB3's
actor and critic heads. Lengths are read through :func:`vector_features` (fine, clipped, squashed and log
scales), so that errors of ``0.01 L`` and of ``10 L`` both stay in the range of the network.

:class:`TeamSetPolicy` is SB3's ``ActorCriticPolicy`` with this extractor; ``layout`` (the ``formation_v1``
keyword arguments that fix the observation) is part of its saved arguments, so a checkpoint loads with
``PPO.load`` alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from rantzer_envs.envs.formation.v1.layout import FormationV1Layout

#: ``formation_v1`` keyword arguments a layout needs, and their defaults here.
LAYOUT_KEYS: dict[str, Any] = {"max_degree": 8, "max_sensed": 8, "max_obstacles": 4, "goal_flag": True}
#: Width of :func:`vector_features` for one 2-vector.
VECTOR_FEATURES = 7
#: The last features: the sum of the edge errors and the goal offset, each clipped to norm 1 (zeros without a goal).
SKIP_FEATURES = 4
#: Scale of a sensed robot's offset (in ``L``): the sensing range is about ``0.4 L``.
ROBOT_SCALE = 3.0


def vector_features(v: torch.Tensor) -> torch.Tensor:
    """Features of 2-vectors ``(..., 2)`` -> ``(..., 7)``: ``clip(10 v, -1, 1)``, ``clip(v, -2, 2)``,
    ``v / (1 + |v|)`` and ``log(1 + |v|)`` (fine near 0, bounded far away, rotation-covariant in the last two)."""
    norm = torch.linalg.vector_norm(v, dim=-1, keepdim=True)
    return torch.cat(
        [torch.clamp(10.0 * v, -1.0, 1.0), torch.clamp(v, -2.0, 2.0), v / (1.0 + norm), torch.log1p(norm)], dim=-1
    )


def layout_of(layout: Mapping[str, Any]) -> FormationV1Layout:
    """The table layout of the ``formation_v1`` keyword arguments ``layout`` (keys of :data:`LAYOUT_KEYS`)."""
    unknown = sorted(set(layout) - set(LAYOUT_KEYS))
    if unknown:
        raise ValueError(f"layout: unknown key(s) {unknown}; allowed are {sorted(LAYOUT_KEYS)}")
    kw = {**LAYOUT_KEYS, **dict(layout)}
    for key in ("max_degree", "max_sensed", "max_obstacles"):
        value = kw[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"layout.{key}={value!r}: must be an integer >= 1")
    if not isinstance(kw["goal_flag"], bool):
        raise ValueError(f"layout.goal_flag={kw['goal_flag']!r}: must be True or False")
    return FormationV1Layout(
        "table", kw["max_degree"], kw["max_sensed"], kw["max_obstacles"], 1, False, 1.0, goal_flag=kw["goal_flag"]
    )


class _RowMLP(nn.Module):
    """The same MLP on every row: ``(..., in) -> (..., out)``."""

    def __init__(self, n_in: int, hidden: int, n_out: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(), nn.Linear(hidden, n_out), nn.ReLU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def masked_pool(h: torch.Tensor, mask: torch.Tensor, sum_scale: float) -> torch.Tensor:
    """``(B, S, F)`` rows and ``(B, S)`` mask -> ``(B, 2F)``: masked sum / ``sum_scale`` and masked max (0 for no
    valid row); both symmetric functions of the valid rows."""
    m = mask.unsqueeze(-1)
    total = (h * m).sum(dim=1) / sum_scale
    neg = torch.finfo(h.dtype).min
    peak = torch.where(m, h, torch.full_like(h, neg)).amax(dim=1)
    peak = torch.where(mask.any(dim=1, keepdim=True), peak, torch.zeros_like(peak))
    return torch.cat([total, peak], dim=-1)


class FormationSetExtractor(BaseFeaturesExtractor):
    """Deep-sets features of one robot's ``formation_v1`` table observation (module docstring).

    Parameters
    ----------
    observation_space : gymnasium.spaces.Box
        ``(size,)``, the size of ``layout``'s table observation.
    layout : mapping
        ``max_degree``, ``max_sensed``, ``max_obstacles``, ``goal_flag`` (see :data:`LAYOUT_KEYS`): the
        ``formation_v1`` arguments of the observation. Without ``goal_flag`` the observation has no goal columns
        (the shape task).
    hidden, width : int
        Hidden and output width of each row MLP.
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
        n_goal = VECTOR_FEATURES + 1 if lay.goal_flag else 0
        features = 8 * width + (width if n_goal else 0) + 2 + VECTOR_FEATURES + SKIP_FEATURES
        super().__init__(observation_space, features)
        self.layout = lay
        self.layout_kwargs = {**LAYOUT_KEYS, **dict(layout or {})}
        s = lay.slices
        self._slices = {k: (v.start, v.stop) for k, v in s.items()}
        self.phi_neighbour = _RowMLP(VECTOR_FEATURES, hidden, width)
        self.phi_robot = _RowMLP(3, hidden, width)
        self.phi_obstacle = _RowMLP(VECTOR_FEATURES + 2, hidden, width)
        self.phi_wall = _RowMLP(VECTOR_FEATURES, hidden, width)
        self.phi_goal = _RowMLP(n_goal, hidden, width) if n_goal else None

    def _field(self, obs: torch.Tensor, name: str, width: int) -> torch.Tensor:
        a, b = self._slices[name]
        return obs[:, a:b].reshape(obs.shape[0], -1, width)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        obs = observations.float()
        lay = self.layout
        errors = self._field(obs, "errors", 2)
        nvalid = self._field(obs, "neighbour_valid", 1)[..., 0] > 0.5
        robots = self._field(obs, "robots", 3)
        rvalid = robots[..., 2] > 0.5
        obst = self._field(obs, "obstacles", 4)
        ovalid = obst[..., 3] > 0.5
        walls = self._field(obs, "walls", 3)
        wvalid = walls[..., 2] > 0.5
        r = robots[..., 0:2] * ROBOT_SCALE
        r_feat = torch.cat([r, torch.linalg.vector_norm(r, dim=-1, keepdim=True)], dim=-1)
        o_dist = torch.linalg.vector_norm(obst[..., 0:2], dim=-1, keepdim=True)
        o_feat = torch.cat([vector_features(obst[..., 0:2]), obst[..., 2:3], o_dist - obst[..., 2:3]], dim=-1)
        edge_sum = (errors * nvalid.unsqueeze(-1)).sum(dim=1)
        parts = [
            masked_pool(self.phi_neighbour(vector_features(errors)), nvalid, 4.0),
            masked_pool(self.phi_robot(r_feat), rvalid, 4.0),
            masked_pool(self.phi_obstacle(o_feat), ovalid, 2.0),
            masked_pool(self.phi_wall(vector_features(walls[..., 0:2])), wvalid, 2.0),
            nvalid.float().sum(dim=1, keepdim=True) / lay.max_degree,
            rvalid.float().sum(dim=1, keepdim=True) / lay.max_sensed,
            vector_features(edge_sum),
        ]
        goal = torch.zeros_like(edge_sum)
        if self.phi_goal is not None:
            a, b = self._slices["goal"]
            f = self._slices["goal_flag"][0]
            goal = obs[:, a:b]
            parts.append(self.phi_goal(torch.cat([vector_features(goal), obs[:, f : f + 1]], dim=-1)))
        parts += [clip_norm(edge_sum), clip_norm(goal)]
        return torch.cat(parts, dim=-1)


def clip_norm(v: torch.Tensor) -> torch.Tensor:
    """``v / max(1, |v|)`` of 2-vectors ``(..., 2)``."""
    return v / torch.clamp(torch.linalg.vector_norm(v, dim=-1, keepdim=True), min=1.0)


def team_setup(
    policy: Any,
    extractor: type[BaseFeaturesExtractor],
    layout: Mapping[str, Any] | None,
    set_hidden: int,
    set_width: int,
    mean_scale: float,
    kwargs: dict[str, Any],
) -> None:
    """The options a team policy shares (``layout``, ``set_hidden``, ``set_width``, ``mean_scale``): checked and
    set on ``policy`` before SB3's ``__init__``, and ``extractor`` with them put in SB3's ``kwargs``."""
    if not (isinstance(mean_scale, (int, float)) and not isinstance(mean_scale, bool) and mean_scale > 0):
        raise ValueError(f"mean_scale={mean_scale!r}: must be a number > 0")
    unknown = sorted(set(layout or {}) - set(LAYOUT_KEYS))
    if unknown:
        raise ValueError(f"layout: unknown key(s) {unknown}; allowed are {sorted(LAYOUT_KEYS)}")
    policy.mean_scale = float(mean_scale)
    policy.team_layout = dict(layout or {})
    policy.set_hidden, policy.set_width = int(set_hidden), int(set_width)
    kwargs.setdefault("features_extractor_class", extractor)
    kwargs.setdefault(
        "features_extractor_kwargs",
        {"layout": policy.team_layout, "hidden": policy.set_hidden, "width": policy.set_width},
    )


def team_parameters(policy: Any) -> dict[str, Any]:
    """The shared options of :func:`team_setup`, as a checkpoint saves them."""
    return {
        "layout": policy.team_layout,
        "set_hidden": policy.set_hidden,
        "set_width": policy.set_width,
        "mean_scale": policy.mean_scale,
    }


class TeamSetPolicy(ActorCriticPolicy):
    """SB3's actor-critic policy on :class:`FormationSetExtractor` features (shared by actor and critic).

    Parameters
    ----------
    layout : mapping
        The ``formation_v1`` observation arguments (:data:`LAYOUT_KEYS`).
    set_hidden, set_width : int
        Hidden and output width of the row MLPs.
    skip : bool
        Add to the actor's mean two learned scalar gains (initialised to 0) times the last features: the sum of
        the edge errors and the goal offset, clipped to norm 1 (a linear path beside the MLP, the form of
        controller (8)'s attraction; its gains are learned from scratch like every other weight).
    mean_scale : float
        The actor's mean action is ``mean_scale`` times the output of its last layer (SB3 initialises that layer
        with gain 0.01, and Adam moves a weight by about the learning rate per update: without a scale the mean
        speed grows by about ``1e-3 v_max`` per update, far too slowly for the updates of one hour of training).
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
        skip: bool = False,
        **kwargs: Any,
    ) -> None:
        team_setup(self, FormationSetExtractor, layout, set_hidden, set_width, mean_scale, kwargs)
        self.skip = bool(skip)
        self._skip_features: torch.Tensor | None = None
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
        if self.skip:
            self.skip_gains = nn.Parameter(torch.zeros(2))
            self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
                self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
            )

    def extract_features(self, obs: Any, features_extractor: Any = None) -> Any:
        """SB3's, keeping the last features (the skip path's inputs) for the action distribution."""
        features = super().extract_features(obs, features_extractor)
        feats = features[0] if isinstance(features, tuple) else features
        self._skip_features = feats[..., -SKIP_FEATURES:]
        return features

    def get_distribution(self, obs: Any) -> Any:
        """SB3's (``predict`` takes this path), through :meth:`extract_features` so that the skip path sees the
        features of these observations (SB3's calls the base class's extractor directly)."""
        features = self.extract_features(obs, self.pi_features_extractor)
        return self._get_action_dist_from_latent(self.mlp_extractor.forward_actor(features))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(team_parameters(self), skip=self.skip)
        return data

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor) -> Any:
        """SB3's Gaussian with the mean scaled by ``mean_scale``."""
        mean_actions = self.action_net(latent_pi)
        if self.skip:
            f = self._skip_features
            assert f is not None and f.shape[0] == latent_pi.shape[0]
            mean_actions = mean_actions + self.skip_gains[0] * f[..., 0:2] + self.skip_gains[1] * f[..., 2:4]
        mean_actions = mean_actions * self.mean_scale
        return self.action_dist.proba_distribution(mean_actions, self.log_std)
