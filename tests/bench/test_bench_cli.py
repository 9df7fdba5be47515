"""``rantzer bench`` end to end in a subprocess: outputs, outcomes, policies, errors."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import pytest

from rantzer_envs.bench.report import CSV_COLUMNS

RATES = ("success_rate", "collision_rate", "stalled_rate", "timeout_rate")


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _check_results(doc: dict[str, Any], rows: list[dict[str, str]]) -> None:
    assert doc["schema_version"] == 1
    for policy in doc["policies"]:
        for suite, s in doc["results"][policy].items():
            mine = [r for r in rows if r["policy"] == policy and r["suite"] == suite]
            assert s["episodes"] == len(mine) > 0
            assert sum(s[k]["count"] for k in RATES) == len(mine)
            for k in RATES:
                entry = s[k]
                lo, hi = entry["ci"]
                assert 0.0 <= lo <= entry["value"] <= hi <= 1.0
                assert entry["value"] == pytest.approx(entry["count"] / entry["n"])
            wanted = {k: sum(r["outcome"] == k.split("_")[0] for r in mine) for k in RATES}
            assert {k: s[k]["count"] for k in RATES} == wanted
    for c in doc["comparisons"]:
        assert 0.0 <= c["p_value"] <= 1.0 and c["both"] + c["a_only"] + c["b_only"] + c["neither"] == c["n"]


def test_default_run_reduced(bench: Any, tmp_path: Path) -> None:
    proc = bench(["--episodes", "4", "--plot-episodes", "2"])
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "rantzer-out"
    assert str(out) in proc.stdout  # the output path is printed
    assert "rantzer bench" in proc.stdout  # the table
    doc = json.loads((out / "results.json").read_text())
    rows = _rows(out / "episodes.csv")
    assert list(rows[0]) == list(CSV_COLUMNS)
    assert {"analytic:paper", "analytic:safe"} <= set(doc["policies"])
    # the shipped checkpoints of both versions, each on the version it was trained on
    shipped = [p for p in doc["policies"] if p.startswith("sb3:")]
    assert [Path(p.split(":", 2)[2]).name for p in shipped] == ["ppo-RantzerNav-v1.zip", "ppo-RantzerNav-v0.zip"]
    assert doc["config"]["policy_env_versions"] == {**{p: 1 for p in doc["policies"]}, shipped[1]: 0}
    assert set(doc["suites"]) == {"paper", "random", "trap"}
    assert len(rows) == len(doc["policies"]) * (3 + 4 + 4)
    assert {r["outcome"] for r in rows} <= {"success", "collision", "stalled", "timeout"}
    assert all(int(r["seed"]) >= 1_000_000 for r in rows)
    _check_results(doc, rows)
    # paired design: every policy ran the same scenes and seeds
    keys = {
        p: sorted((r["suite"], r["episode"], r["seed"], r["scene"]) for r in rows if r["policy"] == p)
        for p in doc["policies"]
    }
    assert len({tuple(v) for v in keys.values()}) == 1
    assert (out / "trajectories-paper.png").stat().st_size > 0 and (out / "trajectories-random.png").exists()
    safe = {s["scene"]: s["safe_gain"] for s in doc["suites"]["paper"]["scenes"]}
    assert safe["gap-trap"] > safe["paper-fig1"] > 0


def test_paper_suite_fig1_outcomes(bench: Any, tmp_path: Path) -> None:
    proc = bench(
        [
            "--suite",
            "paper",
            "--policy",
            "analytic:k=0.02",
            "--policy",
            "analytic:k=0.2",
            "--quiet",
            "--no-plots",
        ]
    )
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "rantzer-out" / "episodes.csv")
    fig1 = {r["policy"]: r for r in rows if r["scene"] == "paper-fig1"}
    assert fig1["analytic:k=0.02"]["outcome"] == "stalled"
    assert fig1["analytic:k=0.2"]["outcome"] == "success"
    assert math.isfinite(float(fig1["analytic:k=0.2"]["time_to_goal"]))
    assert float(fig1["analytic:k=0.2"]["path_ratio"]) >= 1.0
    # the trap is behind the gaps: far from the goal (3, 0) (docs/theory.md, "Figure 1 of the paper")
    assert float(fig1["analytic:k=0.02"]["final_distance"]) > 2.5
    assert "rantzer bench (rates" not in proc.stdout  # --quiet: no table


def test_user_module_policies_single_and_batched(bench: Any, tmp_path: Path) -> None:
    single, batched = "bench_user_policy:make_policy", "bench_user_policy:BatchedStraightToGoal"
    suites = ["--suite", "random", "--suite", "paper", "--suite", "forest", "--max-steps", "300"]
    proc = bench([*suites, "--episodes", "6", "--policy", single, "--policy", batched, "--quiet"])
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "rantzer-out" / "episodes.csv")
    fields = ("suite", "scene", "episode", "outcome", "steps", "path_length", "min_clearance")
    a = [tuple(r[f] for f in fields) for r in rows if r["policy"] == single]
    b = [tuple(r[f] for f in fields) for r in rows if r["policy"] == batched]
    # stepped one env at a time and batched: the same episodes (the single env is built with the episode's
    # scene, as the batched one, so the 80 x 80 forest fits its observation bound)
    assert len(a) == 6 + 3 + 6 and a == b
    assert {o for *_, o, _, _, _ in a} <= {"success", "collision", "timeout"}  # straight to the goal never stalls
    assert {s for s, *_ in a} == {"random", "paper", "forest"}


def test_sb3_zip_is_benchmarked(bench: Any, tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    import rantzer_envs.envs  # noqa: F401  (registers RantzerNav-v0)

    env = gym.make("RantzerNav-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    path = tmp_path / "tiny ppo.zip"
    model.save(str(path))
    args = ["--suite", "random", "--episodes", "3", "--policy", f"sb3:PPO:{path}", "--policy", "zero"]
    proc = bench([*args, "--quiet"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "rantzer-out" / "results.json").read_text())
    assert doc["results"][f"sb3:PPO:{path}"]["random"]["episodes"] == 3
    # a navigation checkpoint does not fit the formation env's observations: one line, exit 2
    args = ["--env", "formation", "--episodes", "2", "--policy", f"sb3:PPO:{path}"]
    wrong = bench([*args, "--quiet", "--out", "w"])
    assert wrong.returncode == 2 and len(wrong.stderr.strip().splitlines()) == 1
    assert "takes observations (34,)" in wrong.stderr and str(path) in wrong.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--policy", "analytic:fast"], "unknown analytic mode"),
        (["--policy", "nonsense"], "unknown policy spec"),
        (["--policy", "sb3:PPO:missing.zip"], "missing.zip"),
        (["--policy", "sb3:PPO:broken.zip"], "broken.zip"),
        (["--policy", "no_such_module_q:make"], "cannot import module"),
        (["--scene", "missing.yaml"], "missing.yaml"),
        (["--scene", "bad.yaml"], "bad.yaml"),
        (["--env", "formation", "--suite", "paper"], "--suite paper"),
        (["--formation", "square"], "needs env='formation'"),
        (["--episodes", "0"], "--episodes"),
        (["--seed", "-1"], "--seed"),
        (["--sweep-gain", "3:1:4"], "sweep_gain"),
        (["--env-arg", "dt=-1"], "dt"),
        (["--policy", "zero", "--policy", "zero"], "given twice"),
        (["--env-version", "2"], "--env-version"),
        (["--env-version", "latest"], "--env-version"),
        (["--env", "formation", "--formation", "square", "--env-version", "1"], "needs env_version=0"),
        (["--env-arg", "version=0"], "--env-version 0|1"),
        (["--address", "127.0.0.1:1"], "needs backend='ray'"),
        (
            ["--suite", "paper", "--policy", "zero", "--backend", "ray", "--address", "127.0.0.1:1"],
            "no Ray cluster",
        ),
    ],
)
def test_bad_input_exits_2_with_one_line(bench: Any, tmp_path: Path, args: list[str], needle: str) -> None:
    (tmp_path / "broken.zip").write_bytes(b"not a zip at all")
    (tmp_path / "bad.yaml").write_text("goal: [0, 0]\nrepulsion: {k_r: 0.01, c: 0.3, d: 1.0}\ncolour: red\n")
    proc = bench([*args, "--quiet"], timeout=60)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0] and "error" in lines[0]
    assert not (tmp_path / "rantzer-out" / "results.json").exists()


def test_scene_files_suite(bench: Any, tmp_path: Path) -> None:
    from rantzer_envs.scenes.io import dump, nav_scene_to_dict
    from rantzer_envs.scenes.presets import gap_trap

    data = nav_scene_to_dict(gap_trap())
    dump(data, tmp_path / "trap.yaml")  # with its start: one episode
    del data["start"]
    data["name"] = "open-trap"
    dump(data, tmp_path / "open.json")  # without: --episodes starts drawn by the env
    args = ["--scene", "trap.yaml", "--scene", "open.json", "--episodes", "2", "--policy", "analytic:k=0.3"]
    proc = bench([*args, "--quiet"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "rantzer-out" / "results.json").read_text())
    assert list(doc["suites"]) == ["files"]
    scenes = [s["scene"] for s in doc["suites"]["files"]["scenes"]]
    assert scenes == ["gap-trap", "open-trap", "open-trap"]
    rows = _rows(tmp_path / "rantzer-out" / "episodes.csv")
    assert rows[0]["outcome"] == "stalled"  # 0.3 = 2.1 M m1 is trapped above the gap (docs/theory.md, "The gap trap")
    assert (tmp_path / "rantzer-out" / "trajectories-files.png").exists()
