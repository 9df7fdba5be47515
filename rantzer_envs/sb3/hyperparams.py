"""RL-Zoo-style hyperparameter files: YAML keyed by env id, validated and typed (never ``eval``).

A file maps env ids (``RantzerNav-v0``, ``formation:square``) to one block each::

    RantzerNav-v0:
      n_timesteps: 300000        # int
      n_envs: 8                  # int
      policy: MlpPolicy
      normalize: {norm_obs: true, norm_reward: true}   # or true / false
      vec_env: auto              # auto | native | dummy | subproc
      env_kwargs: {}             # passed to the env constructor as is
      policy_kwargs: {net_arch: [64, 64], activation_fn: tanh}
      learning_rate: 3.0e-4      # a float, or "lin_3.0e-4" for a linear decay to 0
      pretrain: {iterations: 16} # optional DAgger warm start (rantzer_envs.sb3.imitation.PretrainConfig)
      log_std_floor: -2.0        # PPO: keep the policy's log_std parameter >= -2 (rantzer_envs.sb3.log_std_floor)
      ...                        # any algorithm argument listed in ALGO_KEYS

``policy`` is ``MlpPolicy``, ``GoalFramePolicy`` (:mod:`rantzer_envs.sb3.goal_frame`, PPO only; it reads the
``RantzerNav-v0`` table and the ``RantzerNav-v1`` table with its wall rows) or ``TeamSetPolicy``
(:mod:`rantzer_envs.sb3.team_policy`, PPO only: the permutation-invariant formation_v1 team policy; its
``policy_kwargs.layout`` names the observation's ``max_degree``, ``max_sensed``, ``max_obstacles``, ``goal_flag``).

Numbers must be YAML numbers: ``3e-4`` is a *string* in YAML 1.1 (write ``3.0e-4``) and is rejected with a
message saying so. Unknown keys are errors.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

#: Keys every block may have (not passed to the algorithm).
COMMON_KEYS: dict[str, type | tuple[type, ...]] = {
    "n_timesteps": int,
    "n_envs": int,
    "policy": str,
    "normalize": (bool, dict),
    "vec_env": str,
    "env_kwargs": dict,
    "policy_kwargs": dict,
    "pretrain": dict,
}

_FLOAT = (float, int)
#: Keys of the training run per algorithm (not passed to the algorithm): ``log_std_floor`` clamps the policy's
#: ``log_std`` parameter (:class:`rantzer_envs.sb3.log_std_floor.LogStdFloor`).
TRAIN_KEYS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "ppo": {"log_std_floor": _FLOAT},
    "ppo_lstm": {"log_std_floor": _FLOAT},
    "sac": {},
    "td3": {},
}
_SHARED: dict[str, type | tuple[type, ...]] = {
    "learning_rate": (float, int, str),
    "gamma": _FLOAT,
    "batch_size": int,
    "stats_window_size": int,
}
_SDE: dict[str, type | tuple[type, ...]] = {"use_sde": bool, "sde_sample_freq": int}
#: Algorithm arguments accepted per algorithm, with their YAML types.
ALGO_KEYS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "ppo": {
        **_SHARED,
        **_SDE,
        "n_steps": int,
        "n_epochs": int,
        "gae_lambda": _FLOAT,
        "clip_range": _FLOAT,
        "ent_coef": _FLOAT,
        "vf_coef": _FLOAT,
        "max_grad_norm": _FLOAT,
        "target_kl": _FLOAT,
        "normalize_advantage": bool,
    },
    "sac": {
        **_SHARED,
        **_SDE,
        "buffer_size": int,
        "learning_starts": int,
        "tau": _FLOAT,
        "train_freq": int,
        "gradient_steps": int,
        "ent_coef": (float, int, str),
        "target_update_interval": int,
        "target_entropy": (float, int, str),
        "use_sde_at_warmup": bool,
    },
    "td3": {
        **_SHARED,
        "buffer_size": int,
        "learning_starts": int,
        "tau": _FLOAT,
        "train_freq": int,
        "gradient_steps": int,
        "policy_delay": int,
        "target_policy_noise": _FLOAT,
        "target_noise_clip": _FLOAT,
        "action_noise_std": _FLOAT,
    },
}
#: sb3-contrib's RecurrentPPO (``--algo ppo_lstm``, the rl-zoo's name) takes PPO's arguments.
ALGO_KEYS["ppo_lstm"] = dict(ALGO_KEYS["ppo"])
#: The algorithm class of each ``algo`` (its name in a bench spec ``sb3:ALGO:PATH.zip``).
ALGO_CLASSES = {"ppo": "PPO", "ppo_lstm": "RecurrentPPO", "sac": "SAC", "td3": "TD3"}
VEC_ENV_KINDS = ("auto", "native", "dummy", "subproc")
NORMALIZE_KEYS: dict[str, type | tuple[type, ...]] = {
    "norm_obs": bool,
    "norm_reward": bool,
    "clip_obs": _FLOAT,
    "clip_reward": _FLOAT,
    "gamma": _FLOAT,
}
POLICY_KWARG_KEYS: dict[str, type | tuple[type, ...]] = {
    "net_arch": (list, dict),
    "activation_fn": str,
    "log_std_init": _FLOAT,
    "ortho_init": bool,
    "n_critics": int,
    "squash_output": bool,
    "mirror": bool,
    "squash": bool,
    "goal_range": _FLOAT,
    "log_std_min": _FLOAT,
    "layout": dict,
    "set_hidden": int,
    "set_width": int,
    "mean_scale": _FLOAT,
    "skip": bool,
    "turn_gain": _FLOAT,
    "mirror_by": str,
    "heading": bool,
    "row_set": int,
    "lstm_hidden_size": int,
    "n_lstm_layers": int,
    "enable_critic_lstm": bool,
}
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
#: Policy names a block may give: SB3's own, plus this package's (resolved by :func:`resolve_policy`).
POLICIES = (
    "MlpPolicy",
    "GoalFramePolicy",
    "RobotFramePolicy",
    "OffsetFramePolicy",
    "TeamSetPolicy",
    "TeamEquivariantPolicy",
    "RecurrentOffsetFramePolicy",
)


@dataclass(frozen=True)
class Hyperparams:
    """One validated block of a hyperparameter file.

    Attributes
    ----------
    env_id : str
        The key of the block.
    algo : str
        ``ppo``, ``sac`` or ``td3``.
    n_timesteps, n_envs : int
        Training length (env steps, all slots counted) and number of parallel envs (copies for formation).
    policy : str
        SB3 policy name.
    normalize : dict or None
        ``VecNormalize`` keyword arguments, or None for no normalisation.
    vec_env : str
        One of :data:`VEC_ENV_KINDS`.
    env_kwargs, policy_kwargs, algo_kwargs : dict
        Passed on (``policy_kwargs["activation_fn"]`` is still a name; see :func:`torch_policy_kwargs`).
    pretrain : dict or None
        A DAgger warm start from the analytic controller before training
        (:class:`rantzer_envs.sb3.imitation.PretrainConfig` keys; PPO with raw observations only).
    log_std_floor : float or None
        PPO: the floor kept under the policy's ``log_std`` parameter during training (None: no floor).
    """

    env_id: str
    algo: str
    n_timesteps: int = 100_000
    n_envs: int = 1
    policy: str = "MlpPolicy"
    normalize: dict[str, Any] | None = None
    vec_env: str = "auto"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    pretrain: dict[str, Any] | None = None
    log_std_floor: float | None = None


def _check_type(where: str, key: str, value: object, expected: type | tuple[type, ...]) -> None:
    types = expected if isinstance(expected, tuple) else (expected,)
    ok = isinstance(value, types) and not (isinstance(value, bool) and bool not in types)
    if ok:
        return
    names = "/".join(t.__name__ for t in types)
    hint = ""
    if isinstance(value, str) and (float in types or int in types) and _is_float_text(value):
        hint = " (YAML reads 3e-4 as a string: write 3.0e-4)"
    raise ValueError(f"{where}.{key}={value!r}: must be of type {names}{hint}")


def _check_keys(where: str, block: Mapping[str, Any], allowed: Mapping[str, type | tuple[type, ...]]) -> None:
    unknown = sorted(set(block) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed keys are {sorted(allowed)}")
    for key, value in block.items():
        _check_type(where, key, value, allowed[key])


def parse_block(env_id: str, algo: str, block: Mapping[str, Any]) -> Hyperparams:
    """Validate one block (see the module docstring); raises ``ValueError`` naming the bad key."""
    if algo not in ALGO_KEYS:
        raise ValueError(f"algo={algo!r}: must be one of {sorted(ALGO_KEYS)}")
    if not isinstance(block, Mapping):
        raise ValueError(f"{env_id}: must be a mapping of hyperparameters, got {block!r}")
    where = env_id
    _check_keys(where, block, {**COMMON_KEYS, **ALGO_KEYS[algo], **TRAIN_KEYS[algo]})
    for key in ("n_timesteps", "n_envs"):
        if key in block and block[key] < 1:
            raise ValueError(f"{where}.{key}={block[key]!r}: must be >= 1")
    vec_env = block.get("vec_env", "auto")
    if vec_env not in VEC_ENV_KINDS:
        raise ValueError(f"{where}.vec_env={vec_env!r}: must be one of {VEC_ENV_KINDS}")
    normalize_raw = block.get("normalize", False)
    normalize: dict[str, Any] | None
    if isinstance(normalize_raw, dict):
        _check_keys(f"{where}.normalize", normalize_raw, NORMALIZE_KEYS)
        normalize = dict(normalize_raw)
    else:
        normalize = {} if normalize_raw else None
    policy_kwargs = dict(block.get("policy_kwargs", {}))
    _check_keys(f"{where}.policy_kwargs", policy_kwargs, POLICY_KWARG_KEYS)
    if "activation_fn" in policy_kwargs and policy_kwargs["activation_fn"] not in ACTIVATIONS:
        name = policy_kwargs["activation_fn"]
        raise ValueError(f"{where}.policy_kwargs.activation_fn={name!r}: must be one of {ACTIVATIONS}")
    policy = block.get("policy", "MlpPolicy")
    if policy not in POLICIES:
        raise ValueError(f"{where}.policy={policy!r}: must be one of {POLICIES}")
    for key in ("mirror", "squash", "goal_range", "log_std_min"):
        framed = ("GoalFramePolicy", "RobotFramePolicy", "OffsetFramePolicy", "RecurrentOffsetFramePolicy")
        owners = framed if key in ("mirror", "goal_range") else ("GoalFramePolicy",)
        if key in policy_kwargs and policy not in owners:
            raise ValueError(f"{where}.policy_kwargs.{key}: is an option of {_names(owners)} only (policy={policy!r})")
    offset = ("OffsetFramePolicy", "RecurrentOffsetFramePolicy")
    for key in ("turn_gain", "mirror_by", "heading", "row_set"):
        if key in policy_kwargs and policy not in offset:
            raise ValueError(f"{where}.policy_kwargs.{key}: is an option of {_names(offset)} only (policy={policy!r})")
    for key in ("lstm_hidden_size", "n_lstm_layers", "enable_critic_lstm"):
        if key in policy_kwargs and policy != "RecurrentOffsetFramePolicy":
            raise ValueError(
                f"{where}.policy_kwargs.{key}: is an option of RecurrentOffsetFramePolicy only (policy={policy!r})"
            )
    if (policy == "RecurrentOffsetFramePolicy") != (algo == "ppo_lstm"):
        raise ValueError(
            f"{where}.policy={policy!r} with algo {algo!r}: RecurrentOffsetFramePolicy is the policy of algo ppo_lstm"
            " (sb3-contrib's RecurrentPPO), and the only one"
        )
    team = ("TeamSetPolicy", "TeamEquivariantPolicy")
    for key in ("layout", "set_hidden", "set_width", "mean_scale"):
        if key in policy_kwargs and policy not in team:
            raise ValueError(f"{where}.policy_kwargs.{key}: is an option of {_names(team)} only (policy={policy!r})")
    if "skip" in policy_kwargs and policy != "TeamSetPolicy":
        raise ValueError(f"{where}.policy_kwargs.skip: is an option of TeamSetPolicy only (policy={policy!r})")
    if policy in ("GoalFramePolicy", "RobotFramePolicy", "OffsetFramePolicy", *team) and algo != "ppo":
        raise ValueError(f"{where}.policy={policy!r}: is an actor-critic policy, for algo ppo only (got {algo!r})")
    pretrain = block.get("pretrain")
    if pretrain is not None:
        if algo != "ppo":
            raise ValueError(f"{where}.pretrain: the DAgger warm start is for algo ppo only (got {algo!r})")
        if normalize is not None and normalize.get("norm_obs", True):
            raise ValueError(f"{where}.pretrain: needs a policy on raw observations; set normalize.norm_obs: false")
        if env_id.startswith(("formation:", "formation_v1:")):
            raise ValueError(f"{where}.pretrain: is for RantzerNav only")
        _check_pretrain(where, pretrain)
    lr = block.get("learning_rate")
    if isinstance(lr, str) and _parse_linear(lr) is None:
        hint = " (YAML reads 3e-4 as a string: write 3.0e-4)" if _is_float_text(lr) else ""
        raise ValueError(f"{where}.learning_rate={lr!r}: a string must be 'lin_<float>' (lin_3.0e-4){hint}")
    floor = _check_log_std_floor(where, block.get("log_std_floor"), policy_kwargs)
    algo_kwargs = {k: v for k, v in block.items() if k in ALGO_KEYS[algo]}
    return Hyperparams(
        env_id=env_id,
        algo=algo,
        n_timesteps=int(block.get("n_timesteps", 100_000)),
        n_envs=int(block.get("n_envs", 1)),
        policy=str(policy),
        normalize=normalize,
        vec_env=vec_env,
        env_kwargs=dict(block.get("env_kwargs", {})),
        policy_kwargs=policy_kwargs,
        algo_kwargs=algo_kwargs,
        pretrain=None if pretrain is None else dict(pretrain),
        log_std_floor=floor,
    )


def _check_log_std_floor(where: str, floor: float | int | None, policy_kwargs: Mapping[str, Any]) -> float | None:
    """The validated ``log_std_floor`` (finite, not above ``policy_kwargs.log_std_init``), or None."""
    if floor is None:
        return None
    if not math.isfinite(floor):
        raise ValueError(f"{where}.log_std_floor={floor!r}: must be a finite number")
    init = policy_kwargs.get("log_std_init", 0.0)  # SB3's default initial log_std
    if init < floor:
        raise ValueError(
            f"{where}.log_std_floor={floor!r}: must be <= policy_kwargs.log_std_init={init!r} (training starts there)"
        )
    return float(floor)


def _check_pretrain(where: str, block: Mapping[str, Any]) -> None:
    """Validate a ``pretrain`` block (the package's imitation module needs torch; it is imported here)."""
    try:
        from rantzer_envs.sb3.imitation import PretrainConfig
    except ImportError as exc:  # pragma: no cover - the train extra is missing
        raise ValueError(f"{where}.pretrain: needs the 'train' extra ({exc})") from None
    try:
        PretrainConfig.coerce(dict(block))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}.{exc}") from None


def load_hyperparams(path: str | Path, env_id: str, algo: str) -> Hyperparams:
    """The block ``env_id`` of the YAML file ``path`` (safe loader), validated for ``algo``."""
    path = Path(path)
    with path.open(encoding="utf-8") as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f"hyperparams file {str(path)!r}: must be a mapping of env id -> hyperparameters")
    if env_id not in data:
        raise ValueError(f"env={env_id!r}: no block in {str(path)!r} (it has {sorted(data)})")
    return parse_block(env_id, algo, data[env_id])


def _is_float_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _parse_linear(text: str) -> float | None:
    if not text.startswith("lin_"):
        return None
    try:
        return float(text[4:])
    except ValueError:
        return None


def linear_schedule(initial: float) -> Callable[[float], float]:
    """``progress_remaining -> progress_remaining * initial`` (SB3 schedules go from 1 to 0)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def resolve_learning_rate(value: float | int | str) -> float | Callable[[float], float]:
    """A float learning rate, or a linear schedule for ``"lin_<float>"``."""
    if isinstance(value, str):
        initial = _parse_linear(value)
        if initial is None:
            raise ValueError(f"learning_rate={value!r}: a string must be 'lin_<float>'")
        return linear_schedule(initial)
    return float(value)


def _names(names: tuple[str, ...]) -> str:
    """``"A"``, ``"A and B"``, ``"A, B and C"``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def resolve_policy(name: str) -> Any:
    """What SB3 takes as ``policy``: the name itself for SB3's policies, the class for this package's."""
    if name == "GoalFramePolicy":
        from rantzer_envs.sb3.goal_frame import GoalFramePolicy

        return GoalFramePolicy
    if name == "RobotFramePolicy":
        from rantzer_envs.sb3.robot_frame import RobotFramePolicy

        return RobotFramePolicy
    if name == "OffsetFramePolicy":
        from rantzer_envs.sb3.robot_frame import OffsetFramePolicy

        return OffsetFramePolicy
    if name == "TeamSetPolicy":
        from rantzer_envs.sb3.team_policy import TeamSetPolicy

        return TeamSetPolicy
    if name == "TeamEquivariantPolicy":
        from rantzer_envs.sb3.team_equivariant import TeamEquivariantPolicy

        return TeamEquivariantPolicy
    if name == "RecurrentOffsetFramePolicy":
        from rantzer_envs.sb3.recurrent_frame import RecurrentOffsetFramePolicy

        return RecurrentOffsetFramePolicy
    if name not in POLICIES:
        raise ValueError(f"policy={name!r}: must be one of {POLICIES}")
    return name


def algo_class(algo: str) -> Any:
    """The SB3 algorithm class of ``algo`` (:data:`ALGO_CLASSES`; ``ppo_lstm`` is sb3-contrib's ``RecurrentPPO``)."""
    if algo not in ALGO_CLASSES:
        raise ValueError(f"algo={algo!r}: must be one of {tuple(ALGO_CLASSES)}")
    if algo == "ppo_lstm":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    import stable_baselines3

    return getattr(stable_baselines3, ALGO_CLASSES[algo])


def torch_policy_kwargs(policy_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``policy_kwargs`` with ``activation_fn`` mapped from its name to the ``torch.nn`` class."""
    import torch.nn as nn

    table: dict[str, type[nn.Module]] = {
        "tanh": nn.Tanh,
        "relu": nn.ReLU,
        "elu": nn.ELU,
        "leaky_relu": nn.LeakyReLU,
    }
    out = dict(policy_kwargs)
    if "activation_fn" in out:
        out["activation_fn"] = table[out["activation_fn"]]
    return out
