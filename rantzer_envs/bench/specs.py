"""Policy spec strings of ``rantzer bench`` (``docs/bench.md``, "Policies"): parse and validate them, load user
and SB3 policies (SB3 ``.zip`` files are pickles: loading one runs code from it; load only files you trust),
and find the ``RantzerNav`` version a checkpoint runs on.

Analytic, ``random``, ``zero`` and ``module:`` policies run on the run's ``env_version`` (default 1). An
``sb3:`` checkpoint runs on the version it was trained on (:func:`checkpoint_version`): (1) from its metadata
JSON beside the zip (``model.zip`` -> ``model.json``): ``"env_version"``, else the version of its ``"env"``
id; (2) else the one version whose observation shape (with the run's ``env_args``) it takes; (3) else the
run's explicit ``env_version``; (4) else a ``ValueError`` asking for it. Episodes come from the suite whatever
the version, so policies on different versions stay paired.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from rantzer_envs.bench.episodes import EnvKind

PolicyKind = Literal["analytic", "offset-point", "gradient-tracking", "sb3", "random", "zero", "module"]

ANALYTIC_HELP = (
    "analytic:paper, analytic:paper=<factor>, analytic:safe, analytic:k=<k_a>, analytic:k_f=<k_f>|safe "
    "(navigation: optional suffixes :flow|:euler and :gradient|:rescaled)"
)
#: The analytic baselines of a robot that cannot move sideways (``--env-arg kinematics=unicycle|diff_drive``).
UNICYCLE_HELP = (
    "offset-point:GAIN (suffixes :l=<offset>, :flow|:euler, :gradient|:rescaled), gradient-tracking:GAIN "
    "(suffix :track=<k>), GAIN one of paper, paper=<factor>, safe, k=<k_a>"
)
SPEC_HELP = f"{ANALYTIC_HELP}, {UNICYCLE_HELP}, sb3:ALGO:PATH.zip, random, zero or module:callable"
#: The policy kinds that command a unicycle's ``(v, omega)``, and those that command a holonomic velocity.
UNICYCLE_KINDS = ("offset-point", "gradient-tracking")
HOLONOMIC_KINDS = ("analytic",)
#: The offset-point policy's default offset ``l``, below the goal tolerance 0.1 (docs/theory.md,
#: "Robots that cannot move sideways"), and gradient tracking's default gain ``k``.
DEFAULT_OFFSET = 0.01
DEFAULT_TRACK = 1.0


@dataclass(frozen=True)
class PolicySpec:
    """A parsed policy spec: ``text`` as given (its label everywhere), ``kind``, and the fields of its kind
    (``gain``/``factor``/``integrator``/``speed`` of the analytic ones, ``offset`` of ``offset-point`` and
    ``offset_given`` when its ``:l=L`` gave it, ``track`` of ``gradient-tracking``, ``algo``/``path`` of ``sb3``,
    ``target`` of ``module``); ``docs/bench.md``, "Policies"."""

    text: str
    kind: PolicyKind
    gain: str | float | None = None
    factor: float | None = None
    integrator: str = "flow"
    speed: str = "gradient"
    algo: str | None = None
    path: str | None = None
    target: str | None = None
    offset: float = DEFAULT_OFFSET
    offset_given: bool = False
    track: float = DEFAULT_TRACK

    @property
    def batched(self) -> bool:
        """Whether the policy is known to act on a batch of observations (user objects decide at load)."""
        return self.kind != "module"

    def takes_batches(self, obj: Any = None) -> bool:
        """Whether the policy acts on batches: :attr:`batched`, or the loaded user object's ``batched = True``."""
        return self.batched or bool(getattr(obj, "batched", False))


def _positive(text: str, value: str, name: str) -> float:
    try:
        out = float(value)
    except ValueError:
        raise ValueError(f"policy {text!r}: {name}={value!r} must be a number") from None
    if not math.isfinite(out) or out <= 0:
        raise ValueError(f"policy {text!r}: {name}={value!r} must be a finite number > 0")
    return out


INTEGRATORS = ("flow", "euler")
SPEEDS = ("gradient", "rescaled")


def _parse_analytic(text: str, rest: str, env: EnvKind) -> PolicySpec:
    mode, *suffixes = rest.split(":")
    if suffixes:
        if env == "formation":
            raise ValueError(f"policy {text!r}: the integrator and speed suffixes are for navigation only")
        base = _parse_analytic(text, mode, env)
        chosen: dict[str, str] = {}
        for suffix in suffixes:
            field = "integrator" if suffix in INTEGRATORS else "speed" if suffix in SPEEDS else None
            if field is None:
                choices = ", ".join((*INTEGRATORS, *SPEEDS))
                raise ValueError(f"policy {text!r}: suffix {suffix!r} must be one of {choices}")
            if field in chosen:
                raise ValueError(f"policy {text!r}: two {field} suffixes ({chosen[field]!r}, {suffix!r})")
            chosen[field] = suffix
        integrator = chosen.get("integrator", base.integrator)
        return dataclasses.replace(base, integrator=integrator, speed=chosen.get("speed", base.speed))
    key, sep, value = rest.partition("=")
    if env == "formation" and key == "k_f" and value == "safe":
        rest = "safe"
    if rest in ("paper", "safe"):
        speed = "rescaled" if rest == "safe" and env == "nav" else "gradient"
        return PolicySpec(text=text, kind="analytic", gain=rest, speed=speed)
    if sep and key == "paper":
        return PolicySpec(text=text, kind="analytic", gain="paper", factor=_positive(text, value, "factor"))
    expected = "k" if env == "nav" else "k_f"
    if sep and key in ("k", "k_a", "k_f"):
        if (key == "k_f") != (env == "formation"):
            raise ValueError(f"policy {text!r}: the {env} env takes analytic:{expected}=<gain>, not {key}=")
        return PolicySpec(text=text, kind="analytic", gain=_positive(text, value, key))
    raise ValueError(f"policy {text!r}: unknown analytic mode {rest!r}; use {ANALYTIC_HELP}")


def _parse_unicycle(text: str, kind: PolicyKind, rest: str) -> PolicySpec:
    """``offset-point:GAIN[:l=L][:flow|:euler][:gradient|:rescaled]`` or ``gradient-tracking:GAIN[:track=K]``:
    the gain as ``analytic:GAIN`` (paper, paper=<factor>, safe, k=<k_a>); the offset-point policy is rescaled
    (speed ``v_max`` away from the goal) unless ``:gradient``."""
    gain_text, *suffixes = rest.split(":")
    if not gain_text:
        raise ValueError(f"policy {text!r}: must be {kind}:GAIN; use {UNICYCLE_HELP}")
    base = _parse_analytic(text, gain_text, "nav")
    spec = dataclasses.replace(base, kind=kind, speed="rescaled")
    seen: set[str] = set()
    for suffix in suffixes:
        key, sep, value = suffix.partition("=")
        name = key if sep else "integrator" if suffix in INTEGRATORS else "speed" if suffix in SPEEDS else None
        allowed = ("l", "integrator", "speed") if kind == "offset-point" else ("track",)
        if name is None or name not in allowed:
            raise ValueError(f"policy {text!r}: suffix {suffix!r} is not one of {kind}'s; use {UNICYCLE_HELP}")
        if name in seen:
            raise ValueError(f"policy {text!r}: two {name} suffixes")
        seen.add(name)
        given: dict[str, Any] = {{"l": "offset"}.get(name, name): _positive(text, value, name) if sep else suffix}
        if name == "l":
            given["offset_given"] = True
        spec = dataclasses.replace(spec, **given)
    return spec


def _parse_sb3(text: str, rest: str) -> PolicySpec:
    algo, sep, path = rest.partition(":")
    if not sep or not algo or not path:
        raise ValueError(f"policy {text!r}: must be sb3:ALGO:PATH.zip (e.g. sb3:PPO:model.zip)")
    if not algo.isidentifier():
        raise ValueError(f"policy {text!r}: algorithm {algo!r} is not a class name")
    return PolicySpec(text=text, kind="sb3", algo=algo, path=path)


def parse_policy(text: str, env: EnvKind = "nav") -> PolicySpec:
    """Parse one policy spec string; ``ValueError`` naming the spec and the rule when it is not valid.

    Files and modules are not touched here (see :func:`check_policy`), so parsing is cheap and safe.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"policy {text!r}: must be a non-empty spec string ({SPEC_HELP})")
    text = text.strip()
    if text in ("random", "zero"):
        return PolicySpec(text=text, kind=text)  # type: ignore[arg-type]
    head, sep, rest = text.partition(":")
    if head == "analytic" and sep:
        return _parse_analytic(text, rest, env)
    if head in UNICYCLE_KINDS and sep:
        if env != "nav":
            raise ValueError(f"policy {text!r}: {head} is a navigation policy (rantzer bench --env nav)")
        return _parse_unicycle(text, head, rest)  # type: ignore[arg-type]
    if head == "sb3" and sep:
        return _parse_sb3(text, rest)
    if sep and head and rest and all(part.isidentifier() for part in head.split(".")):
        if all(part.isidentifier() for part in rest.split(".")):
            return PolicySpec(text=text, kind="module", target=text)
    raise ValueError(f"policy {text!r}: unknown policy spec; use {SPEC_HELP}")


def resolve_sb3_class(spec: PolicySpec) -> Any:
    """The SB3 algorithm class named by ``spec.algo`` (case-insensitive; sb3_contrib when installed)."""
    try:
        import stable_baselines3 as sb3
        from stable_baselines3.common.base_class import BaseAlgorithm
    except ImportError as exc:  # pragma: no cover - the train extra is a test dependency
        raise ValueError(
            f"policy {spec.text!r}: needs stable-baselines3 (pip install rantzer-envs[train]): {exc}"
        ) from None
    modules: list[Any] = [sb3]
    try:
        import sb3_contrib

        modules.append(sb3_contrib)
    except ImportError:
        pass

    def is_algorithm(obj: object) -> bool:
        return isinstance(obj, type) and issubclass(obj, BaseAlgorithm)

    wanted = str(spec.algo).lower()
    for module in modules:
        for name in dir(module):
            if name.lower() == wanted and is_algorithm(getattr(module, name)):
                return getattr(module, name)
    known = ", ".join(sorted(n for n in dir(sb3) if is_algorithm(getattr(sb3, n))))
    raise ValueError(f"policy {spec.text!r}: unknown SB3 algorithm {spec.algo!r}; known: {known}")


def load_sb3(spec: PolicySpec) -> Any:
    """Load the SB3 model of an ``sb3:`` spec on the CPU.

    The file is a pickle: loading runs code from it. Raises ``ValueError`` naming the file and the
    reason when it is missing or fails to load.
    """
    cls = resolve_sb3_class(spec)
    path = Path(str(spec.path))
    if not path.is_file():
        raise ValueError(f"policy {spec.text!r}: checkpoint file {str(path)!r} does not exist")
    try:
        return cls.load(str(path), device="cpu")
    except Exception as exc:  # any failure of the unpickler is reported the same way
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(
            f"policy {spec.text!r}: checkpoint {str(path)!r} failed to load as {cls.__name__} "
            f"({type(exc).__name__}: {reason})"
        ) from None


def load_user_policy(spec: PolicySpec) -> Any:
    """Import ``module:callable``; return the object if it has ``predict``, else (or for a class) call it."""
    module_name, _, attr = str(spec.target).partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"policy {spec.text!r}: cannot import module {module_name!r} ({exc})") from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {spec.text!r}: module {module_name!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if isinstance(obj, type) or not callable(getattr(obj, "predict", None)):
        if not callable(obj):
            raise ValueError(f"policy {spec.text!r}: {attr!r} has no predict method and is not callable")
        try:
            obj = obj()
        except Exception as exc:  # user code: report any failure as bad input
            reason = f"{type(exc).__name__}: {exc}"
            raise ValueError(f"policy {spec.text!r}: calling {attr}() failed ({reason})") from None
        if not callable(getattr(obj, "predict", None)):
            kind = type(obj).__name__
            raise ValueError(f"policy {spec.text!r}: {attr}() returned {kind}, which has no predict")
    return obj


def load_policy(spec: PolicySpec) -> Any:
    """The SB3 model of an ``sb3:`` spec or the user's object of a ``module:`` spec (None for the others).

    A job loads its own (in whichever process runs it), so nothing loaded outlives the job: a checkpoint or
    module changed between two runs is always read afresh.
    """
    return load_sb3(spec) if spec.kind == "sb3" else load_user_policy(spec) if spec.kind == "module" else None


def check_policy(spec: PolicySpec) -> None:
    """Fail early (in the parent process) on a missing or unloadable checkpoint or module."""
    load_policy(spec)


#: ``RantzerNav`` versions (``NavConfig.version``) and the bench's default.
ENV_VERSIONS = (0, 1)
DEFAULT_ENV_VERSION = 1


def check_env_version(value: object, name: str = "env_version") -> int:
    """``value`` as a version in :data:`ENV_VERSIONS`; ``ValueError`` naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value not in ENV_VERSIONS:
        choices = ", ".join(str(v) for v in ENV_VERSIONS)
        raise ValueError(f"{name}={value!r}: must be one of {choices} (RantzerNav-v0|v1, formation_v0|v1)")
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


def _metadata(spec: PolicySpec) -> dict[str, Any] | None:
    """The checkpoint's metadata JSON object, or None (no file); ``ValueError`` when it is not a JSON object."""
    path = metadata_path(str(spec.path))
    if not path.is_file():
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"policy {spec.text!r}: metadata {str(path)!r} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"policy {spec.text!r}: metadata {str(path)!r} must hold a JSON object")
    return meta


def metadata_version(spec: PolicySpec, env: EnvKind = "nav") -> int | None:
    """The version in the checkpoint's metadata JSON (``"env_version"`` or that of the ``"env"`` id; formation:
    ``formation_v1`` 1, ``formation_v0`` or ``formation:PRESET`` 0), or None; ``ValueError`` on a bad file."""
    meta = _metadata(spec)
    if meta is None:
        return None
    env_id = meta.get("env")
    if env == "formation":
        if env_id == "formation_v1":
            return 1
        return 0 if isinstance(env_id, str) and (env_id == "formation_v0" or env_id.startswith("formation:")) else None
    if meta.get("env_version") is not None:
        return check_env_version(meta["env_version"], f"{metadata_path(str(spec.path)).name}: env_version")
    return env_id_version(env_id)


def obs_kwargs(spec: PolicySpec) -> dict[str, Any]:
    """The ``formation_v1`` keyword arguments that fix an ``sb3:`` checkpoint's observation: ``"obs_kwargs"`` of its
    metadata JSON (``{}`` without one); ``ValueError`` when it is not a mapping of names."""
    meta = _metadata(spec) or {}
    value = meta.get("obs_kwargs", {})
    if not isinstance(value, dict) or not all(isinstance(k, str) and k.isidentifier() for k in value):
        raise ValueError(
            f"policy {spec.text!r}: obs_kwargs={value!r} of its metadata must map argument names to values"
        )
    return dict(value)


def robot_kinematics(env_args: dict[str, Any]) -> str:
    """The robot's kinematics of a run's env arguments (``"holonomic"`` unless ``kinematics`` is given)."""
    return str(env_args.get("kinematics", "holonomic"))


def check_policy_kinematics(spec: PolicySpec, env_args: dict[str, Any]) -> None:
    """An analytic policy must command the run's robot: ``analytic:`` a holonomic one, ``offset-point:`` and
    ``gradient-tracking:`` a unicycle or differential drive (``ValueError`` naming both otherwise)."""
    kin = robot_kinematics(env_args)
    if spec.kind in HOLONOMIC_KINDS and kin != "holonomic":
        raise ValueError(
            f"policy {spec.text!r}: commands a holonomic robot's velocity, but the run's robot has "
            f"kinematics={kin!r}; use offset-point:GAIN or gradient-tracking:GAIN"
        )
    if spec.kind in UNICYCLE_KINDS and kin == "holonomic":
        raise ValueError(
            f"policy {spec.text!r}: commands a unicycle's (v, omega); give the robot with "
            "--env-arg kinematics=unicycle (or diff_drive); the holonomic robot takes analytic:GAIN"
        )


def metadata_kinematics(spec: PolicySpec) -> str | None:
    """The kinematics a checkpoint was trained with (its metadata's ``hyperparams.env_kwargs.kinematics``,
    ``"holonomic"`` when absent), or None without a metadata file."""
    meta = _metadata(spec)
    if meta is None:
        return None
    kwargs = (meta.get("hyperparams") or {}).get("env_kwargs") or {}
    return str(kwargs.get("kinematics", "holonomic")) if isinstance(kwargs, dict) else "holonomic"


def make_env(env: EnvKind, env_args: dict[str, Any], version: int = 1, formation: str | None = None) -> Any:
    """A single env of the run: ``RantzerNavEnv`` at ``version``, or the ``FormationEnv`` of ``formation``
    (default ``square``), with the run's ``env_args`` (``formation_v1``, ``version=1``: its checked config)."""
    if env == "nav":
        from rantzer_envs.envs.nav.single import RantzerNavEnv

        return RantzerNavEnv(**env_args, version=version)
    if version == 1:  # formation_v1: its config checks the arguments (it builds no engine)
        from rantzer_envs.envs.formation.v1.config import FormationV1Config

        kinematics = env_args.get("kinematics", "holonomic")
        if kinematics != "holonomic":
            raise ValueError(
                f"env_args.kinematics={kinematics!r}: the formation suites' policies (controller (8)) command "
                "holonomic robots; rantzer bench --env formation runs kinematics='holonomic' only"
            )
        return FormationV1Config.from_kwargs(formation=formation or "square", **env_args)
    from rantzer_envs.envs.formation.env import FormationEnv

    return FormationEnv(formation=formation or "square", **env_args)


def _observation_shape(version: int, env_args: dict[str, Any]) -> tuple[int, ...] | None:
    try:
        env = make_env("nav", env_args, version)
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


def check_sb3_fits(
    spec: PolicySpec, env: EnvKind, formation: str | None, env_args: dict[str, Any], explicit: int | None
) -> tuple[int, str]:
    """Load an ``sb3:`` checkpoint and check it takes the env's observations and gives its actions; returns
    ``(version, how it was found)`` (formation: its metadata's, else ``explicit``, else 1; a ``formation_v1``
    checkpoint is checked per suite by :func:`~rantzer_envs.bench.plan.build_plan`)."""
    model = load_sb3(spec)
    if env == "nav":
        found = checkpoint_version(spec, model, env_args, explicit)
        trained = metadata_kinematics(spec)
        if trained is not None and trained != robot_kinematics(env_args):
            meta = metadata_path(str(spec.path)).name
            raise ValueError(
                f"policy {spec.text!r}: was trained with kinematics={trained!r} ({meta}), the run's robot has "
                f"kinematics={robot_kinematics(env_args)!r} (rantzer bench --env-arg kinematics=...)"
            )
        probe = make_env(env, env_args, found[0], formation)
        obs_space, act_space, name = probe.observation_space, probe.action_space, f"RantzerNav-v{found[0]}"
    else:
        recorded = metadata_version(spec, "formation")
        if recorded is not None:
            found = (recorded, f"from {metadata_path(str(spec.path)).name}")
        else:
            found = (1 if explicit is None else explicit, "by default" if explicit is None else "from env_version")
        if found[0] == 1:
            return found
        probe = make_env(env, env_args, 0, formation)
        agent = probe.possible_agents[0]
        obs_space, act_space, name = probe.observation_space(agent), probe.action_space(agent), "formation_v0"
    check_spaces(spec, model, obs_space, act_space, name)
    return found


def check_spaces(spec: PolicySpec, model: Any, obs_space: Any, act_space: Any, name: str) -> None:
    """``ValueError`` in one line when the model's observation or action shape is not the env's."""
    want_obs, got_obs = getattr(obs_space, "shape", None), getattr(model.observation_space, "shape", None)
    want_act, got_act = getattr(act_space, "shape", None), getattr(model.action_space, "shape", None)
    if got_obs != want_obs or got_act != want_act:
        raise ValueError(
            f"policy {spec.text!r}: checkpoint {spec.path!r} takes observations {got_obs} and gives actions "
            f"{got_act}; {name} has observations {want_obs} and actions {want_act}"
        )
