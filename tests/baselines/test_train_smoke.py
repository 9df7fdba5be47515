"""Subprocess smoke tests of baselines/train.py: every algorithm x env trains, saves, reloads, evaluates.

RantzerNav-v1 is the default env (run without ``--env``); RantzerNav-v0 stays covered for its checkpoints.

Small networks and short warm-ups (a hyperparameter file written per test) keep each run to seconds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from script_loader import load_script
from stable_baselines3 import PPO, SAC, TD3

from rantzer_envs.bench import BenchConfig, run
from rantzer_envs.sb3.evaluation import evaluate_episodes
from rantzer_envs.seeding import evaluation_seed, evaluation_seeds

ROOT = Path(__file__).resolve().parents[2]
TRAIN = ROOT / "baselines" / "train.py"
ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}
SMALL = {
    "ppo": "n_envs: 2\n  normalize: {norm_obs: true, norm_reward: true}\n  n_steps: 256\n  batch_size: 128\n"
    "  n_epochs: 2\n  policy_kwargs: {net_arch: [32, 32]}",
    "sac": "n_envs: 2\n  learning_starts: 500\n  batch_size: 64\n  buffer_size: 5000\n"
    "  policy_kwargs: {net_arch: [32, 32]}",
    "td3": "n_envs: 2\n  learning_starts: 500\n  batch_size: 64\n  buffer_size: 5000\n"
    "  action_noise_std: 0.1\n  policy_kwargs: {net_arch: [32, 32]}",
}
ENVS: dict[str, dict[str, int]] = {
    "RantzerNav-v1": {"max_episode_steps": 200},
    "RantzerNav-v0": {"max_episode_steps": 200},
    "formation:square": {"max_cycles": 100},
    "formation_v1:square": {"max_cycles": 100, "obstacles": 4},
}


def _write_hyperparams(tmp: Path, algo: str) -> Path:
    text = ""
    for env_id, kwargs in ENVS.items():
        text += f"{env_id}:\n  n_timesteps: 100000\n  {SMALL[algo]}\n  env_kwargs: {json.dumps(kwargs)}\n"
    path = tmp / f"{algo}.yml"
    path.write_text(text)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(ENVS))
@pytest.mark.parametrize("algo", list(ALGOS))
def test_train_save_reload_evaluate(tmp_path: Path, algo: str, env_id: str) -> None:
    hp = _write_hyperparams(tmp_path, algo)
    out = tmp_path / "out"
    steps = 2400 if env_id.startswith("formation") else 3000 if env_id == "RantzerNav-v1" else 1500
    cmd = [sys.executable, str(TRAIN), "--algo", algo, "--timesteps", str(steps), "--seed", "3"]
    if env_id != "RantzerNav-v1":  # the default env; formation_v0 is asked for as formation_v0:PRESET
        cmd += ["--env", "formation_v0:square" if env_id == "formation:square" else env_id]
    cmd += ["--hyperparams", str(hp), "--out", str(out), "--eval-episodes", "2", "--eval-freq", "1000"]
    cmd += ["--eval-cb-episodes", "1", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    stem = f"{algo}-{env_id.replace(':', '-')}"
    meta = json.loads((out / f"{stem}.json").read_text())
    assert meta["algo"] == algo and meta["env"] == env_id and meta["seed"] == 3
    assert meta["env_version"] == {"RantzerNav-v0": 0, "RantzerNav-v1": 1}.get(env_id)
    assert meta["timesteps"] >= steps and meta["train_wall_time_s"] > 0
    assert meta["versions"]["stable-baselines3"].startswith("2.")
    ev = meta["evaluation"]
    assert ev["episodes"] == 2 and ev["seeds"] == [evaluation_seed(0, 0), evaluation_seed(0, 1)] == [
        1_000_000,
        1_000_001,
    ]
    assert ev["success_rate"] + ev["collision_rate"] + ev["stalled_rate"] + ev["timeout_rate"] == pytest.approx(1.0)
    assert len(meta["periodic_evaluation"]) >= 1
    assert set(meta["periodic_evaluation"][0]) >= {"timesteps", "mean_reward", "success_rate", "stalled_rate"}
    model = ALGOS[algo].load(out / f"{stem}.zip", device="cpu")
    if env_id.startswith("formation_v1:"):
        # the bench plays formation_v0: formation_v1's own evaluator (the training env_kwargs) gives the JSON's
        # outcomes, episode by episode, on the same seeds
        assert ev["suite"] == "random" and ev["command"].startswith("rantzer_envs.sb3.evaluate_episodes")
        again = evaluate_episodes(model, env_id, evaluation_seeds(0, 2), env_kwargs=ENVS[env_id])
        assert list(again.outcomes) == ev["outcomes"] and again.mean_length == ev["mean_length"]
        assert again.mean_return == pytest.approx(ev["mean_return"], abs=1e-9)
        return
    # the final evaluation is the bench's random suite (its own scenes and step budget, not the training
    # env_kwargs'): rantzer bench gives the JSON's outcomes, episode by episode, on the same seeds
    assert ev["suite"] == "random" and ev["command"].startswith("rantzer bench")
    env = {"env": "formation", "formation": "square"} if env_id.startswith("formation") else {}
    spec = f"sb3:{algo.upper()}:{out / f'{stem}.zip'}"
    bench = run(BenchConfig(**env, suites=["random"], episodes=2, policies=[spec], workers=1, plots=False))
    assert [r.outcome for r in bench.episodes] == ev["outcomes"]
    assert sum(r.steps for r in bench.episodes) / 2 == ev["mean_length"]

    assert (out / f"{stem}.vecnormalize.pkl").exists() == (algo == "ppo")
    assert meta["obs_normalization_baked_into_zip"] == (algo == "ppo")
    # raw observations: the zip is self-contained (normalisation baked in), and the evaluation reproduces
    seeds = evaluation_seeds(0, 2)
    again = evaluate_episodes(model, env_id, seeds, env_kwargs=ENVS[env_id])
    assert again.episodes == 2 and again.seeds == (1_000_000, 1_000_001)


def test_bad_arguments_fail_cleanly(tmp_path: Path) -> None:
    cmd = [sys.executable, str(TRAIN), "--env", "RantzerNav-v0", "--algo", "a2c", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "invalid choice: 'a2c'" in proc.stderr
    proc = subprocess.run(
        [sys.executable, str(TRAIN), "--env", "Nope-v0", "--algo", "ppo", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and "env='Nope-v0': no block" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--timesteps", "0"], "--timesteps=0: must be >= 1"),
        (["--n-envs", "0"], "--n-envs=0: must be >= 1"),
        (["--time-limit", "nan"], "--time-limit=nan: must be a finite number of seconds > 0"),
        (["--hyperparams", "missing.yml"], "--hyperparams=missing.yml: "),
    ],
)
def test_bad_values_exit_2_with_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    cmd = [sys.executable, str(TRAIN), "--algo", "ppo", "--out", str(tmp_path), "--no-progress", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"train.py: {needle}"), proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["RantzerNav-v0", "RantzerNav-v1"])
def test_shipped_navigation_block_trains_and_reloads(tmp_path: Path, env_id: str) -> None:
    """The blocks of hyperparams/ppo.yml (v0: behind the shipped checkpoint), shortened: they run end to end."""
    from rantzer_envs.sb3.hyperparams import load_hyperparams

    hp = load_hyperparams(ROOT / "baselines" / "hyperparams" / "ppo.yml", env_id, "ppo")
    out = tmp_path / "out"
    cmd = [sys.executable, str(TRAIN), "--env", env_id, "--algo", "ppo", "--timesteps", "2000"]
    cmd += ["--n-envs", "4", "--seed", "5", "--out", str(out), "--eval-episodes", "2", "--eval-freq", "0"]
    cmd += ["--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    meta = json.loads((out / f"ppo-{env_id}.json").read_text())
    assert meta["env"] == env_id and meta["env_version"] == int(env_id[-1])
    assert meta["hyperparams"]["policy"] == hp.policy
    assert meta["hyperparams"]["env_kwargs"] == hp.env_kwargs
    assert meta["timesteps"] >= 2000
    model = PPO.load(out / f"ppo-{env_id}.zip", device="cpu")
    assert type(model.policy).__name__ == hp.policy.replace("MlpPolicy", "ActorCriticPolicy")
    again = evaluate_episodes(model, env_id, [1_000_000, 1_000_001])
    assert again.as_dict()["success_rate"] == meta["evaluation"]["success_rate"]


def _load_train_module() -> Any:
    return load_script(TRAIN, "rantzer_train_script")


def test_init_from_loads_the_weights_and_records_the_parent(tmp_path: Path) -> None:
    """``--init-from``: a curriculum stage starts from another checkpoint's weights, and says so in its JSON."""
    import gymnasium as gym
    import torch as th

    train = _load_train_module()
    env = gym.make("RantzerNav-v1")
    parent = PPO("MlpPolicy", env, seed=1, device="cpu", policy_kwargs={"net_arch": [16]})
    parent.save(tmp_path / "parent.zip")
    (tmp_path / "parent.json").write_text(json.dumps({"timesteps": 1234, "train_wall_time_s": 5.5, "command": ["x"]}))
    child = PPO("MlpPolicy", env, seed=2, device="cpu", policy_kwargs={"net_arch": [16]})
    assert not all(th.equal(a, b) for a, b in zip(parent.policy.parameters(), child.policy.parameters()))
    record = train.load_initial_weights(child, tmp_path / "parent.zip")
    assert all(th.equal(a, b) for a, b in zip(parent.policy.parameters(), child.policy.parameters()))
    assert record["file"] == str(tmp_path / "parent.zip")
    assert (record["timesteps"], record["train_wall_time_s"], record["init_from"]) == (1234, 5.5, None)
    other = PPO("MlpPolicy", env, seed=2, device="cpu", policy_kwargs={"net_arch": [8]})
    with pytest.raises(SystemExit) as err:
        train.load_initial_weights(other, tmp_path / "parent.zip")
    assert err.value.code == 2
    with pytest.raises(SystemExit) as err:
        train.load_initial_weights(other, tmp_path / "missing.zip")
    assert err.value.code == 2


def test_init_from_a_bad_checkpoint_exits_2_with_one_line(tmp_path: Path) -> None:
    cmd = [sys.executable, str(TRAIN), "--algo", "ppo", "--init-from", str(tmp_path / "nope.zip")]
    cmd += ["--out", str(tmp_path), "--timesteps", "64", "--n-envs", "1", "--eval-freq", "0", "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2
    want = f"train.py: --init-from={tmp_path / 'nope.zip'}: no such checkpoint file"
    assert proc.stderr.strip().splitlines() == [want]


@pytest.mark.slow
def test_curriculum_chains_the_stages(tmp_path: Path) -> None:
    """baselines/curriculum.py: stage 2 starts from stage 1's zip; the last JSON holds the chain and the total."""
    stage = tmp_path / "stage.yml"
    block = f"RantzerNav-v1:\n  n_timesteps: 512\n  {SMALL['ppo']}\n  env_kwargs: {{max_episode_steps: 100}}\n"
    stage.write_text(block)
    cmd = [sys.executable, str(ROOT / "baselines" / "curriculum.py"), "--stages", str(stage), str(stage)]
    cmd += ["--name", "cur", "--out", str(tmp_path / "out"), "--seed", "4", "--eval-episodes", "1"]
    cmd += ["--eval-freq", "0", "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    first = json.loads((tmp_path / "out" / "stages" / "cur.stage1.json").read_text())
    last = json.loads((tmp_path / "out" / "cur.json").read_text())
    assert first["init_from"] is None and first["total_train_wall_time_s"] == first["train_wall_time_s"]
    chain = last["init_from"]
    # the shipped record names stage 1 by its hyperparameter file, not by an intermediate zip outside the tree
    assert chain["stage"] == 1 and chain["hyperparams_file"] == str(stage)
    assert "file" not in chain and "command" not in chain and chain["timesteps"] == first["timesteps"]
    assert last["command"][:2] == ["python", "baselines/curriculum.py"]
    total = last["train_wall_time_s"] + first["train_wall_time_s"]
    assert last["total_train_wall_time_s"] == pytest.approx(total, abs=0.11)
    bad = [sys.executable, str(ROOT / "baselines" / "curriculum.py"), "--stages", str(stage), "--name", "x"]
    proc = subprocess.run([*bad, "--init-from", "y.zip"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "--init-from: set by the curriculum" in proc.stderr


def test_total_wall_time_adds_up_the_whole_chain() -> None:
    train = _load_train_module()
    assert train.total_wall_time(5.0, None) == 5.0
    assert train.total_wall_time(5.0, {"train_wall_time_s": 2.0, "total_train_wall_time_s": 7.0}) == 12.0
    old = {"train_wall_time_s": 2.0, "init_from": {"train_wall_time_s": 3.0, "init_from": None}}  # no totals
    assert train.total_wall_time(5.0, old) == 10.0
    assert train.total_wall_time(5.0, {"file": "x.zip"}) is None  # a parent without a JSON: unknown


def _tiny_run(tmp_path: Path, *extra: str) -> dict[str, Any]:
    hp = tmp_path / "hp.yml"
    hp.write_text(
        "RantzerNav-v1:\n  n_envs: 2\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
        "  policy_kwargs: {net_arch: [8, 8]}\n"
    )
    cmd = [sys.executable, str(TRAIN), "--algo", "ppo", "--timesteps", "64", "--hyperparams", str(hp)]
    cmd += ["--out", str(tmp_path / "out"), "--eval-freq", "0", "--no-progress", *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((tmp_path / "out" / "ppo-RantzerNav-v1.json").read_text())


def test_final_evaluation_runs_the_named_bench_suite(tmp_path: Path) -> None:
    """``--eval-suite paper``: the block is the bench's paper suite (its three named scenes), labelled so."""
    meta = _tiny_run(tmp_path, "--eval-suite", "paper")
    ev = meta["evaluation"]
    zip_path = tmp_path / "out" / "ppo-RantzerNav-v1.zip"
    assert ev["suite"] == "paper" and ev["episodes"] == 3
    assert ev["command"] == f"rantzer bench --suite paper --episodes 20 --seed 0 --policy sb3:PPO:{zip_path}"
    bench = run(BenchConfig(suites=["paper"], policies=[f"sb3:PPO:{zip_path}"], workers=1, plots=False))
    assert [r.outcome for r in bench.episodes] == ev["outcomes"]
    assert ev["seeds"] == [bench.episodes[0].seed, bench.episodes[-1].seed]
    assert sum(ev[f"{o}_rate"] for o in ("success", "collision", "stalled", "timeout")) == pytest.approx(1.0)


def test_evaluate_only_rewrites_the_block_with_todays_evaluation(tmp_path: Path) -> None:
    """An old block (stalls counted as timeouts, no suite name) is replaced by today's, on the same episodes."""
    meta = _tiny_run(tmp_path, "--eval-suite", "paper")
    path = tmp_path / "out" / "ppo-RantzerNav-v1.json"
    new = meta["evaluation"]
    meta["evaluation"] = {"suite": "random, seeds 1000000..1000002", "episodes": 3, "success_rate": 0.0,
                          "collision_rate": 0.0, "timeout_rate": 1.0, "seeds": [1000000, 1000002]}  # fmt: skip
    path.write_text(json.dumps(meta))
    train = load_script(TRAIN, "train_evaluate_only")
    assert train.main(["--evaluate-only", str(path.with_suffix(".zip")), "--eval-suite", "paper"]) == 0
    again = json.loads(path.read_text())["evaluation"]
    assert again["outcomes"] == new["outcomes"] and again["suite"] == "paper"
    assert set(again) >= {"stalled_rate", "command"}
    assert {k: v for k, v in json.loads(path.read_text()).items() if k != "evaluation"} == {
        k: v for k, v in meta.items() if k != "evaluation"
    }  # nothing else changes


@pytest.mark.slow
def test_the_experimental_team_block_trains_end_to_end(tmp_path: Path) -> None:
    """``hyperparams/experimental/team-equivariant.yml`` (the equivariant team policy on a mix of team sizes, with
    the mixed VecEnv's shaping terms), shortened to two small groups: it trains, saves, records its rewards and
    loads as the policy it names."""
    import yaml

    from rantzer_envs.sb3.team_equivariant import TeamEquivariantPolicy

    src = ROOT / "baselines" / "hyperparams" / "experimental" / "team-equivariant.yml"
    block = yaml.safe_load(src.read_text())["formation_v1:random"]
    block["env_kwargs"]["mix"] = [{"n_copies": 2, "num_robots": 3}, {"n_copies": 1, "num_robots": 4, "task": "goal",
                                                                     "obstacles": 6}]  # fmt: skip
    block.update(n_envs=3, n_steps=32, batch_size=80, n_timesteps=640)
    hp = tmp_path / "team.yml"
    hp.write_text(yaml.safe_dump({"formation_v1:random": block}))
    out = tmp_path / "out"
    cmd = [sys.executable, str(TRAIN), "--env", "formation_v1:random", "--algo", "ppo", "--seed", "0"]
    cmd += ["--hyperparams", str(hp), "--out", str(out), "--eval-episodes", "1", "--eval-freq", "0", "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    meta = json.loads((out / "ppo-formation_v1-random.json").read_text())
    kwargs = meta["hyperparams"]["env_kwargs"]
    assert kwargs["precision_shaping"] == 1.0 and kwargs["clearance_shaping"] == 0.5 and kwargs["time_penalty"] == 0.01
    assert meta["timesteps"] >= 640
    model = PPO.load(out / "ppo-formation_v1-random.zip", device="cpu")
    assert isinstance(model.policy, TeamEquivariantPolicy)
