"""Which ``RantzerNav`` version each policy of a run steps on: the run's version, or a checkpoint's own.

Analytic, ``random``, ``zero`` and ``module:`` policies run on the run's ``env_version`` (default 1,
``RantzerNav-v1``). An ``sb3:`` checkpoint runs on the version it was trained on, found in this order:

1. its metadata JSON beside the zip (``model.zip`` -> ``model.json``, as ``baselines/train.py`` writes it):
   ``"env_version"``, else the version of its ``"env"`` id (``"RantzerNav-v0"`` -> 0);
2. its observation space: the one version whose observation shape (with the run's ``env_args``) it takes;
3. the explicit ``env_version`` of the run;
4. else a ``ValueError`` naming the checkpoint and asking for ``env_version``.

Whatever the version, an episode's scene and start come from the suite (both versions draw the same scene
and start from a seed), so the episodes of policies on different versions stay paired: only the
observation differs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rantzer_envs.bench.specs import PolicySpec

#: ``RantzerNav`` versions (``NavConfig.version``) and the bench's default.
ENV_VERSIONS = (0, 1)
DEFAULT_ENV_VERSION = 1


def check_env_version(value: object, name: str = "env_version") -> int:
    """``value`` as a version in :data:`ENV_VERSIONS`; ``ValueError`` naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value not in ENV_VERSIONS:
        choices = ", ".join(str(v) for v in ENV_VERSIONS)
        raise ValueError(f"{name}={value!r}: must be one of {choices} (RantzerNav-v0 or RantzerNav-v1)")
    return int(value)


def env_id_version(env_id: object) -> int | None:
    """The ``version`` a registered navigation id sets (``"RantzerNav-v0"`` -> 0); None for other ids."""
    from rantzer_envs.registration import NAV_IDS

    kwargs = NAV_IDS.get(env_id) if isinstance(env_id, str) else None
    version = None if kwargs is None else kwargs.get("version")
    return version if isinstance(version, int) else None


def metadata_path(checkpoint: str | Path) -> Path:
    """The metadata JSON of a checkpoint: ``model.zip`` -> ``model.json``."""
    return Path(checkpoint).with_suffix(".json")


def metadata_version(spec: PolicySpec) -> int | None:
    """The version recorded in the checkpoint's metadata JSON, or None (no file, no navigation env in it).

    Raises ``ValueError`` when the file exists but is not JSON or records an unknown version.
    """
    path = metadata_path(str(spec.path))
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"policy {spec.text!r}: metadata {str(path)!r} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"policy {spec.text!r}: metadata {str(path)!r} must hold a JSON object")
    if meta.get("env_version") is not None:
        return check_env_version(meta["env_version"], f"{path.name}: env_version")
    return env_id_version(meta.get("env"))


def _observation_shape(version: int, env_args: dict[str, Any]) -> tuple[int, ...] | None:
    from rantzer_envs.envs.nav.single import RantzerNavEnv

    try:
        env = RantzerNavEnv(**{**env_args, "version": version})
    except ValueError:  # env_args that this version does not take: the checkpoint cannot be on it
        return None
    return tuple(env.observation_space.shape or ())


def checkpoint_version(spec: PolicySpec, model: Any, env_args: dict[str, Any], explicit: int | None) -> tuple[int, str]:
    """``(version, how it was found)`` of an ``sb3:`` checkpoint (see the module docstring for the order)."""
    recorded = metadata_version(spec)
    if recorded is not None:
        return recorded, f"from {metadata_path(str(spec.path)).name}"
    got = getattr(model.observation_space, "shape", None)
    fits = [v for v in ENV_VERSIONS if got is not None and _observation_shape(v, env_args) == tuple(got)]
    if len(fits) == 1:
        return fits[0], f"from its observation shape {tuple(got)}"  # type: ignore[arg-type]
    if explicit is not None:
        return explicit, "from env_version"
    why = "fits both versions" if fits else "fits neither version"
    raise ValueError(
        f"policy {spec.text!r}: no metadata {metadata_path(str(spec.path)).name!r} and its observation shape "
        f"{got} {why}; give the version with env_version (rantzer bench --env-version 0|1)"
    )
