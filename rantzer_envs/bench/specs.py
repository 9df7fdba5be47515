"""Policy spec strings of ``rantzer bench``: parse them, validate them, and load user and SB3 policies.

Grammar (``ENV`` is ``nav`` or ``formation``)::

    analytic:paper          the paper's gain-bounded controller, 1.1 x M*m1 (nav) or x bound (11) (formation)
    analytic:paper=F        the same with the factor F: k_a = F x M*m1 (or k_f = F x bound (11))
    analytic:safe           nav only: the auditor's safe gain x (1 + margin)
    analytic:k=0.2          nav: an explicit attractive gain k_a
    analytic:k_f=0.5        formation: an explicit formation gain k_f
    analytic:MODE:euler     navigation: the same gain with the explicit Euler sampling of u = -grad phi
                            (default ``flow``: the sampled flow, see ``AnalyticNavPolicy``)
    analytic:MODE:rescaled  navigation: the same curves travelled at speed v_max whatever the gain
    analytic:MODE:gradient  (``AnalyticNavPolicy``'s ``speed``; default ``rescaled`` for ``safe``, else
                            ``gradient``, the paper's u = -grad phi); suffixes combine, in any order,
                            e.g. analytic:k=0.2:euler:rescaled
    sb3:ALGO:PATH.zip       any Stable-Baselines3 algorithm (PPO, SAC, TD3, A2C, DQN, DDPG, ...) from PATH
    random                  uniform actions in the action space, seeded per episode
    zero                    the zero action (the robot stays where it is)
    module:callable         a user object with an SB3-style ``predict``, or a callable returning one

SB3 ``.zip`` files are pickles: loading one runs code from it. Load only files you trust.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

PolicyKind = Literal["analytic", "sb3", "random", "zero", "module"]
EnvKind = Literal["nav", "formation"]

ANALYTIC_HELP = (
    "analytic:paper, analytic:paper=<factor>, analytic:safe, analytic:k=<k_a>, analytic:k_f=<k_f> "
    "(navigation: optional suffixes :flow|:euler and :gradient|:rescaled)"
)
SPEC_HELP = f"{ANALYTIC_HELP}, sb3:ALGO:PATH.zip, random, zero or module:callable"


@dataclass(frozen=True)
class PolicySpec:
    """A parsed policy spec.

    Attributes
    ----------
    text : str
        The spec string as given (the policy's label in every output).
    kind : {"analytic", "sb3", "random", "zero", "module"}
    gain : str or float or None
        ``"paper"``, ``"safe"`` or an explicit gain, for ``analytic``.
    factor : float or None
        Factor of the ``"paper"`` gain (None: the policy's default, 1.1).
    integrator : {"flow", "euler"}
        How the navigation controller is sampled (``AnalyticNavPolicy``'s ``integrator``).
    speed : {"gradient", "rescaled"}
        How fast the navigation controller travels its curves (``AnalyticNavPolicy``'s ``speed``).
    algo : str or None
        SB3 algorithm class name, for ``sb3``.
    path : str or None
        Checkpoint path, for ``sb3``.
    target : str or None
        ``module:callable``, for ``module``.
    """

    text: str
    kind: PolicyKind
    gain: str | float | None = None
    factor: float | None = None
    integrator: str = "flow"
    speed: str = "gradient"
    algo: str | None = None
    path: str | None = None
    target: str | None = None

    @property
    def batched(self) -> bool:
        """Whether the policy is known to act on a batch of observations (user objects decide at load)."""
        return self.kind != "module"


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
    if rest in ("paper", "safe"):
        if rest == "safe" and env == "formation":
            raise ValueError(f"policy {text!r}: the safe gain is for navigation only; use analytic:paper")
        speed = "rescaled" if rest == "safe" else "gradient"
        return PolicySpec(text=text, kind="analytic", gain=rest, speed=speed)
    key, sep, value = rest.partition("=")
    if sep and key == "paper":
        return PolicySpec(text=text, kind="analytic", gain="paper", factor=_positive(text, value, "factor"))
    expected = "k" if env == "nav" else "k_f"
    if sep and key in ("k", "k_a", "k_f"):
        if (key == "k_f") != (env == "formation"):
            raise ValueError(f"policy {text!r}: the {env} env takes analytic:{expected}=<gain>, not {key}=")
        return PolicySpec(text=text, kind="analytic", gain=_positive(text, value, key))
    raise ValueError(f"policy {text!r}: unknown analytic mode {rest!r}; use {ANALYTIC_HELP}")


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


def check_policy(spec: PolicySpec) -> None:
    """Fail early (in the parent process) on a missing or unloadable checkpoint or module."""
    if spec.kind == "sb3":
        load_sb3(spec)
    elif spec.kind == "module":
        load_user_policy(spec)
