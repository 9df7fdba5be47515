""":class:`BenchConfig`, a frozen, validated description of one run (``ValueError`` naming the field, the value and
the rule on any invalid value); ``rantzer bench`` builds one from its options."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from rantzer_envs.bench.episodes import EnvArgs, EnvKind
from rantzer_envs.bench.rollout import DEFAULT_MAX_STEPS, DEFAULT_STALL_SPEED, DEFAULT_STALL_WINDOW, FORMATION_MAX_STEPS
from rantzer_envs.bench.specs import DEFAULT_ENV_VERSION, check_env_version
from rantzer_envs.bench.suites import suite_def
from rantzer_envs.validation import as_int, as_real

__all__ = ["DEFAULT_MAX_STEPS", "DEFAULT_STALL_SPEED", "DEFAULT_STALL_WINDOW", "FORMATION_MAX_STEPS", "BenchConfig"]

#: Default worker count: the CPU count, at most this.
MAX_DEFAULT_WORKERS = 8
BACKENDS = ("process", "ray")
ENVS = ("nav", "formation")
#: Env keyword arguments the bench sets itself (through the suites).
RESERVED_ENV_ARGS = ("scene", "formation", "start", "max_cycles", "max_episode_steps", "render_mode", "num_envs")


def check_env_arg(key: str, where: str = "env_args") -> None:
    """``ValueError`` (prefixed ``where``) when the env keyword argument ``key`` is not a name or is the bench's."""
    if not key.isidentifier():
        raise ValueError(f"{where}: {key!r} is not a keyword argument name")
    if key == "version":
        raise ValueError(f"{where}: the env version is set by env_version (rantzer bench --env-version 0|1)")
    if key in RESERVED_ENV_ARGS:
        raise ValueError(f"{where}: {key} is set by the bench (use the suite options)")


def parse_sweep(text: str) -> tuple[float, ...]:
    """``LO:HI:N`` to ``N`` factors evenly spaced from ``LO`` to ``HI`` (geometric when ``HI / LO > 20``)."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise ValueError(f"sweep_gain={text!r}: must be LO:HI:N, e.g. 0.5:20:8") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi) or n < 2:
        raise ValueError(f"sweep_gain={text!r}: needs 0 < LO < HI and N >= 2")
    grid = np.geomspace(lo, hi, n) if hi / lo > 20 else np.linspace(lo, hi, n)
    return tuple(float(f) for f in grid)


def _strings(value: object, name: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ValueError(f"{name}={value!r}: must be a list of strings")
    out = tuple(value)
    if not all(isinstance(v, str) and v for v in out):
        raise ValueError(f"{name}={value!r}: must be a list of non-empty strings")
    return out


def _env_args(value: object) -> EnvArgs:
    items: Any = value.items() if isinstance(value, Mapping) else value
    try:
        pairs = sorted((str(k), v) for k, v in items)
    except (TypeError, ValueError):
        raise ValueError(f"env_args={value!r}: must be a mapping of env keyword arguments") from None
    for key, _ in pairs:
        check_env_arg(key)
    return tuple(pairs)


@dataclass(frozen=True)
class BenchConfig:
    """One benchmark run: every field has the default of ``rantzer bench`` without options (the option of the
    same name, ``docs/bench.md``); None means the env's or suite's own default. ``env_args`` is stored as sorted
    ``(key, value)`` pairs, ``sweep_gain`` (factors or ``"LO:HI:N"``) as a tuple of factors; ``formation`` sets
    ``env_version`` to 0. Results never depend on ``workers``, ``backend`` or ``chunk``."""

    env: EnvKind = "nav"
    env_version: int | None = None
    suites: Sequence[str] | None = None
    scene_files: Sequence[str] = ()
    formation: str | None = None
    policies: Sequence[str] | None = None
    episodes: int | None = None
    seed: int = 0
    max_steps: int | None = None
    stall_speed: float = DEFAULT_STALL_SPEED
    stall_window: int = DEFAULT_STALL_WINDOW
    env_args: Mapping[str, Any] | EnvArgs = field(default=())
    workers: int | None = None
    backend: str = "process"
    address: str | None = None
    chunk: int | None = None
    sweep_gain: Sequence[float] | str | None = None
    plot_episodes: int = 3
    plots: bool = True

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.env not in ENVS:
            raise ValueError(f"env={self.env!r}: must be one of {', '.join(ENVS)}")
        if self.env_version is not None:
            set_(self, "env_version", check_env_version(self.env_version))
        suites = _strings(self.suites, "suites")
        if suites is not None:
            suites = tuple(dict.fromkeys(suites))
            for name in suites:
                suite_def(self.env, name)
        set_(self, "suites", suites)
        set_(self, "scene_files", _strings(self.scene_files, "scene_files") or ())
        if self.scene_files and self.env != "nav":
            raise ValueError("scene_files: scene files are navigation scenes; the formation env takes formation")
        if self.formation is not None:
            if not isinstance(self.formation, str) or not self.formation:
                raise ValueError(f"formation={self.formation!r}: must be a preset name or a file")
            if self.env != "formation":
                raise ValueError(f"formation={self.formation!r}: needs env='formation'")
            if self.env_version == 1:
                raise ValueError(
                    f"formation={self.formation!r}: picks the formation of the formation_v0 suites (preset, random); "
                    "it needs env_version=0 (the formation_v1 suites draw their own shapes)"
                )
            set_(self, "env_version", 0)
        set_(self, "policies", _strings(self.policies, "policies"))
        for name in ("episodes", "max_steps", "workers", "chunk"):
            if getattr(self, name) is not None:
                set_(self, name, as_int(getattr(self, name), name, minimum=1))
        set_(self, "seed", as_int(self.seed, "seed", minimum=0))
        set_(self, "stall_speed", as_real(self.stall_speed, "stall_speed", minimum=0.0))
        set_(self, "stall_window", as_int(self.stall_window, "stall_window", minimum=1))
        set_(self, "env_args", _env_args(self.env_args))
        if self.backend not in BACKENDS:
            raise ValueError(f"backend={self.backend!r}: must be one of {', '.join(BACKENDS)}")
        if self.address is not None and self.backend != "ray":
            raise ValueError(f"address={self.address!r}: needs backend='ray'")
        set_(self, "sweep_gain", self._sweep())
        set_(self, "plot_episodes", as_int(self.plot_episodes, "plot_episodes", minimum=0))
        if not isinstance(self.plots, bool):
            raise ValueError(f"plots={self.plots!r}: must be True or False")

    def _sweep(self) -> tuple[float, ...] | None:
        value = self.sweep_gain
        if value is None:
            return None
        if self.env != "nav":
            raise ValueError("sweep_gain: sweeps the navigation gain k_a; not available with env='formation'")
        if isinstance(value, str):
            return parse_sweep(value)
        factors = tuple(as_real(f, "sweep_gain factor", minimum=0.0, strict=True) for f in value)
        if not factors:
            raise ValueError("sweep_gain: needs at least one factor")
        return factors

    @property
    def env_arg_items(self) -> EnvArgs:
        """``env_args`` as sorted ``(key, value)`` pairs."""
        return cast(EnvArgs, self.env_args)

    @property
    def default_env_version(self) -> int:
        """``env_version``, or the default version 1."""
        return DEFAULT_ENV_VERSION if self.env_version is None else int(self.env_version)

    @property
    def factors(self) -> tuple[float, ...]:
        """The ``sweep_gain`` factors (empty without a sweep)."""
        return cast(tuple[float, ...], self.sweep_gain or ())

    @property
    def worker_count(self) -> int:
        """``workers``, or the CPU count, at most :data:`MAX_DEFAULT_WORKERS`."""
        return max(1, min(MAX_DEFAULT_WORKERS, os.cpu_count() or 1)) if self.workers is None else int(self.workers)
