"""RantzerNav-v0 lives in its own legacy package, which the version 1 code never imports (only builds)."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import pytest

from rantzer_envs.envs.nav.legacy_v0.single import RantzerNavV0Env
from rantzer_envs.envs.nav.legacy_v0.vector import RantzerNavV0VectorEnv
from rantzer_envs.envs.nav.single import RantzerNavEnv
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv


def test_version_0_builds_the_legacy_classes() -> None:
    assert type(RantzerNavEnv(version=0)) is RantzerNavV0Env
    assert type(RantzerNavEnv()) is RantzerNavEnv and type(RantzerNavEnv(version=1)) is RantzerNavEnv
    assert type(gym.make("RantzerNav-v0").unwrapped) is RantzerNavV0Env
    assert type(RantzerNavVectorEnv(2, version=0)) is RantzerNavV0VectorEnv
    assert type(RantzerNavVectorEnv(2)) is RantzerNavVectorEnv
    venv = gym.make_vec("RantzerNav-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert type(venv) is RantzerNavV0VectorEnv and venv.version == 0
    with pytest.raises(ValueError, match="version=1: the legacy env is version 0"):
        RantzerNavV0Env(version=1)


def test_version_1_code_does_not_import_the_legacy_package() -> None:
    code = (
        "import sys\n"
        "import rantzer_envs.envs.nav.single, rantzer_envs.envs.nav.vector\n"
        "from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv\n"
        "RantzerNavVectorEnv(2).reset(seed=0)\n"
        "print(sorted(m for m in sys.modules if 'legacy_v0' in m))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
