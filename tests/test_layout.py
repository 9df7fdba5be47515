"""Package layout: the math core imports numpy and the standard library only (and the numpy-only scalar
validators of ``rantzer_envs.validation``); importing does nothing else.

Both are checked in a fresh interpreter (``subprocess``), since this test process has imported everything.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import rantzer_envs

PACKAGE_DIR = Path(rantzer_envs.__file__).resolve().parent

#: Run in a fresh interpreter: stub the parent package (its ``__init__`` registers gymnasium envs, which is
#: not the core's doing), import ``rantzer_envs.core`` and every submodule, report the new top-level modules.
CORE_PROBE = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys, types
    before = set(sys.modules)
    parent = types.ModuleType("rantzer_envs")
    parent.__path__ = [{package_dir!r}]
    sys.modules["rantzer_envs"] = parent
    core = importlib.import_module("rantzer_envs.core")
    names = ["rantzer_envs.core"]
    for info in pkgutil.walk_packages(core.__path__, "rantzer_envs.core."):
        importlib.import_module(info.name)
        names.append(info.name)
    new = sorted(set(sys.modules) - before)
    print(json.dumps({{"imported": names, "new": new, "stdlib": sorted(sys.stdlib_module_names)}}))
    """
)

ALLOWED_THIRD_PARTY = {"numpy"}
#: package modules the core may use: leaves that import numpy and the standard library only
LEAF_MODULES = ("rantzer_envs.validation",)
#: interpreter-internal helper modules numpy's compiled extensions load (not packages anyone installs)
ALLOWED_INTERNAL = {"cython_runtime", "__mp_main__"}


def _run(code: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False, cwd=cwd
    )


def test_core_imports_numpy_and_stdlib_only() -> None:
    proc = _run(CORE_PROBE.format(package_dir=str(PACKAGE_DIR)))
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    stdlib = set(report["stdlib"])
    expected_modules = {p.stem for p in (PACKAGE_DIR / "core").glob("*.py") if p.stem != "__init__"}
    assert {n.rsplit(".", 1)[-1] for n in report["imported"][1:]} == expected_modules
    offenders = []
    for name in report["new"]:
        top = name.split(".")[0]
        if name in ("rantzer_envs", *LEAF_MODULES) or name.startswith("rantzer_envs.core"):
            continue
        if top in stdlib or top in ALLOWED_THIRD_PARTY or top in ALLOWED_INTERNAL or top.startswith("_cython"):
            continue
        offenders.append(name)
    assert offenders == [], f"rantzer_envs.core pulled in {offenders}"
    assert "numpy" in report["new"]  # the probe really imported the core


def test_core_probe_can_fail() -> None:
    """The probe detects a non-stdlib import (here: yaml through the scenes package)."""
    code = CORE_PROBE.format(package_dir=str(PACKAGE_DIR)).replace(
        'core = importlib.import_module("rantzer_envs.core")',
        'importlib.import_module("rantzer_envs.scenes.io"); core = importlib.import_module("rantzer_envs.core")',
    )
    proc = _run(code)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "yaml" in report["new"]


IMPORT_PROBE = textwrap.dedent(
    """
    import json, logging, os, random, sys, threading, warnings
    import numpy as np
    import gymnasium
    before_ids = set(gymnasium.registry)
    np.random.seed(1234)
    random.seed(1234)
    np_state = np.random.get_state()[1].copy()
    py_state = random.getstate()
    filters = list(warnings.filters)
    handlers = list(logging.getLogger().handlers)
    env = dict(os.environ)
    threads = threading.active_count()
    cwd_files = sorted(os.listdir("."))
    import rantzer_envs
    import importlib
    after_ids = set(gymnasium.registry)
    rantzer_envs.registration.register_envs()
    importlib.reload(rantzer_envs)
    again_ids = set(gymnasium.registry)
    print(json.dumps({
        "new_ids": sorted(after_ids - before_ids),
        "idempotent": again_ids == after_ids,
        "np_state": bool((np.random.get_state()[1] == np_state).all()),
        "py_state": random.getstate() == py_state,
        "filters": list(warnings.filters) == filters,
        "handlers": list(logging.getLogger().handlers) == handlers,
        "env": dict(os.environ) == env,
        "threads": threading.active_count() == threads,
        "files": sorted(os.listdir(".")) == cwd_files,
        "heavy": sorted(m for m in ("torch", "pygame", "matplotlib", "stable_baselines3", "ray", "pymunk",
                                    "pettingzoo", "scipy") if m in sys.modules),
    }))
    """
)


def test_import_has_no_side_effects_beyond_registration(tmp_path: Path) -> None:
    proc = _run(IMPORT_PROBE, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, f"import printed something: {proc.stdout!r}"
    assert proc.stderr == "", f"import wrote to stderr: {proc.stderr!r}"
    report = json.loads(lines[0])
    assert report["new_ids"], "import rantzer_envs registered no environment"
    assert all("rantzer" in env_id.lower() for env_id in report["new_ids"]), report["new_ids"]
    assert report["idempotent"]
    for key in ("np_state", "py_state", "filters", "handlers", "env", "threads", "files"):
        assert report[key], f"import rantzer_envs changed {key}"
    assert report["heavy"] == [], f"import rantzer_envs imported {report['heavy']}"
    assert list(tmp_path.iterdir()) == []


def test_layout_directories_exist() -> None:
    root = PACKAGE_DIR.parent
    for rel in ("pyproject.toml", "rantzer_envs/py.typed", "rantzer_envs/core", "tests", "scripts"):
        assert (root / rel).exists(), rel
