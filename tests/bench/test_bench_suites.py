"""Suites: evaluation seeds, the env's own random scenes, scene files, batched == one env at a time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rantzer_envs.bench.rollout import Job, RunSettings, run_job, split_jobs
from rantzer_envs.bench.specs import parse_policy
from rantzer_envs.bench.suites import file_suite, paper_suite, random_suite
from rantzer_envs.envs.nav.vector import RantzerNavVectorEnv
from rantzer_envs.scenes.io import dump, nav_scene_to_dict
from rantzer_envs.scenes.presets import gap_trap
from rantzer_envs.seeding import EVAL_SEED_BASE


def test_random_suite_is_the_envs_own_scenes() -> None:
    suite = random_suite(5, 10)
    assert [e.seed for e in suite] == list(range(EVAL_SEED_BASE + 10, EVAL_SEED_BASE + 15))
    assert random_suite(5, 10) == suite  # reproducible
    env = RantzerNavVectorEnv(num_envs=5)
    env.reset(seed=[e.seed for e in suite])
    for i, e in enumerate(suite):
        row = env.scene_at(i)
        assert row.with_start(None) == e.scene.with_start(None)
        np.testing.assert_allclose(env.positions[i], e.scene.start)
    with pytest.raises(ValueError, match="seed=-1"):
        random_suite(3, -1)
    with pytest.raises(ValueError, match="episodes=0"):
        random_suite(0)


def test_file_suite_with_and_without_start(tmp_path: Path) -> None:
    with_start = tmp_path / "trap.yaml"
    dump(nav_scene_to_dict(gap_trap()), with_start)
    data = nav_scene_to_dict(gap_trap())
    del data["start"]
    data["name"] = "custom"
    no_start = tmp_path / "open.json"
    dump(data, no_start)
    suite = file_suite([with_start, no_start], episodes=3)
    assert [e.scene_name for e in suite] == ["gap-trap", "open", "open", "open"]
    starts = {e.scene.start for e in suite[1:]}
    assert len(starts) == 3 and all(s is not None for s in starts)


def test_batched_and_single_paths_agree_on_every_episode() -> None:
    episodes = paper_suite() + random_suite(12)
    for text in ("analytic:paper", "random"):
        spec = parse_policy(text)
        batched = run_job(Job(spec, episodes, RunSettings(), batched=True))
        single = run_job(Job(spec, episodes, RunSettings(), batched=False))
        # the batched env's exact circle sweep and the single env's pymunk world agree to rounding
        fast = [(r.outcome, r.steps) for r in batched.results]
        assert fast == [(r.outcome, r.steps) for r in single.results]
        for a, b in zip(batched.results, single.results):
            assert a.path_length == pytest.approx(b.path_length, rel=1e-6, abs=1e-9)
            assert a.control_effort == pytest.approx(b.control_effort, rel=1e-6, abs=1e-9)
            assert a.min_clearance == pytest.approx(b.min_clearance, rel=1e-6, abs=1e-6)
        # chunking changes nothing, to the bit
        jobs = split_jobs(spec, episodes, RunSettings(), chunk=5)
        parts = [r for job in jobs for r in run_job(job).results]
        assert tuple(parts) == batched.results


def test_bench_speed_script_smoke() -> None:
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[2] / "scripts" / "bench_speed.py"
    proc = subprocess.run(
        [sys.executable, str(script), "--episodes", "12"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "ratio" in proc.stdout and "outcomes agree            12/12" in proc.stdout
