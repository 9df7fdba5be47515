"""The shipped checkpoints load, are small, carry metadata, and pass `rantzer bench` above stated floors.

The floors follow the figures in baselines/README.md: on the first 20 episodes of a suite (``rantzer bench
--seed 0``: reset seeds 1_000_000..1_000_019 of the evaluation stream, the first of those the README figures
were measured on) each floor is one episode below the count measured on those 20 episodes, so a checkpoint
that got worse fails. RantzerNav-v0: the DAgger-warm-started PPO and the from-scratch PPO on the random suite;
RantzerNav-v1 (PPO from scratch, no imitation): ``ppo-RantzerNav-v1`` and ``ppo-trap-RantzerNav-v1`` on the
random and trap suites; formation ``square`` success on 10 episodes.

The random and trap suites' scenes are the one episode sampler's (``rantzer_envs.scenes.sampling``), so the
first 20 episodes changed with it; the floors follow their new counts, and 200 episodes of each suite (``--seed
0``, on the former sampler's scenes and on the new ones, one run each on 2026-12-24) show the checkpoints
unchanged, the differences within the binomial spread of 200 episodes (about +-2.5 % at 90 %, +-3 % at 80 %):

=======================  ======  ==============  ==============  ====================
checkpoint               suite   200, former     200, new        first 20, former/new
=======================  ======  ==============  ==============  ====================
ppo-RantzerNav-v0        random  0.99            0.97            20 / 19
ppo-scratch-RantzerNav-  random  0.855           0.85            18 / 16
v0
ppo-RantzerNav-v1        random  0.98            0.995           19 / 20
ppo-RantzerNav-v1        trap    0.905           0.935           19 / 18
ppo-trap-RantzerNav-v1   random  0.97            0.97            20 / 19
ppo-trap-RantzerNav-v1   trap    0.83            0.795           19 / 16
=======================  ======  ==============  ==============  ====================
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rantzer_envs.seeding import EVAL_SEED_BASE, check_training_seed, evaluation_seed

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "baselines" / "models"
NAV = MODELS / "ppo-RantzerNav-v0.zip"
NAV_SCRATCH = MODELS / "ppo-scratch-RantzerNav-v0.zip"
NAV_V1 = MODELS / "ppo-RantzerNav-v1.zip"
NAV_TRAP = MODELS / "ppo-trap-RantzerNav-v1.zip"
FORMATION = MODELS / "ppo-formation-square.zip"
NAV_UNICYCLE = MODELS / "ppo-unicycle-RantzerNav-v1.zip"
#: RantzerNav-v0, first 20 random episodes (19 and 16 of 20): success floors, collision ceiling of the first.
NAV_FLOOR = 0.90
NAV_COLLISION_CEILING = 0.05
NAV_SCRATCH_FLOOR = 0.75
#: RantzerNav-v1 from scratch (the curriculum), first 20 episodes (20 random, 18 trap): random-suite success
#: floor and collision ceiling, trap floor.
V1_FLOOR, V1_COLLISION_CEILING, V1_TRAP_FLOOR = 0.90, 0.05, 0.85
#: Its first 10 forest crossings (8 of 10 reached; the floor allows one episode that rounds differently on another CPU).
V1_FOREST_FLOOR = 0.70
#: The denser-scenes policy: success floor on the first 20 trap-suite episodes (16; its rate on 200 is about
#: 0.8, so the former first 20's 19 were luck); random-suite floor (19 of 20), collisions.
TRAP_FLOOR, TRAP_RANDOM_FLOOR, TRAP_COLLISION_CEILING = 0.75, 0.90, 0.05
FORMATION_FLOOR = 0.80
#: The unicycle (PPO from scratch, OffsetFramePolicy, a curriculum of three stages), first 20 episodes with
#: ``--env-arg kinematics=unicycle`` (20 random, no collision; 17 dense; on 200 random episodes 100%, on 100 dense
#: 86%): floors one episode below those counts.
UNICYCLE_FLOOR, UNICYCLE_COLLISION_CEILING, UNICYCLE_DENSE_FLOOR = 0.95, 0.05, 0.80
#: The unicycle curriculum's stage files, in order (the final JSON's ``init_from`` chain names them).
UNICYCLE_STAGES = [f"baselines/hyperparams/curriculum/ppo-unicycle-stage{k}.yml" for k in (1, 2, 3)]


@pytest.mark.parametrize(
    "path",
    [NAV, NAV_SCRATCH, NAV_V1, NAV_TRAP, FORMATION, NAV_UNICYCLE],
    ids=["nav", "nav-scratch", "nav-v1", "nav-trap-v1", "formation", "nav-unicycle-v1"],
)
def test_checkpoint_files(path: Path) -> None:
    assert path.is_file(), f"{path} is missing"
    assert path.stat().st_size < 5 * 2**20
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["algo"] == "ppo" and check_training_seed(meta["seed"]) == meta["seed"]
    # the zip acts on raw observations: normalisation is baked in, or the policy never normalised
    norm_obs = bool(meta["hyperparams"]["normalize"]) and meta["hyperparams"]["normalize"].get("norm_obs", True)
    assert meta["obs_normalization_baked_into_zip"] is norm_obs
    # evaluated on the evaluation stream of seed 0, as `rantzer bench` (default --seed 0) evaluates them
    assert meta["evaluation"]["seeds"][0] == evaluation_seed(0) == EVAL_SEED_BASE
    assert set(meta["versions"]) >= {"stable-baselines3", "torch", "gymnasium"}
    if path in (NAV_V1, NAV_TRAP):  # trained on RantzerNav-v1 from scratch: no imitation warm start
        assert meta["env"] == "RantzerNav-v1" and meta["env_version"] == 1
        assert meta["hyperparams"]["pretrain"] is None and meta["pretrain"] is None
        assert meta["hyperparams"]["policy"] == "GoalFramePolicy"
        assert 0 < meta["train_wall_time_s"] <= 30 * 60
        assert 0 < meta.get("total_train_wall_time_s", meta["train_wall_time_s"]) <= 30 * 60  # a whole curriculum
    if path == NAV_UNICYCLE:  # a unicycle from scratch (a curriculum, no imitation), in at most 45 minutes in all
        assert meta["env"] == "RantzerNav-v1" and meta["hyperparams"]["env_kwargs"]["kinematics"] == "unicycle"
        assert meta["hyperparams"]["pretrain"] is None and meta["pretrain"] is None
        assert meta["hyperparams"]["policy"] == "OffsetFramePolicy"
        assert 0 < meta["train_wall_time_s"] <= meta["total_train_wall_time_s"] <= 45 * 60  # the whole curriculum
        assert meta["evaluation"]["episodes"] == 200 and "kinematics=unicycle" in meta["evaluation"]["command"]


#: A string of a checkpoint JSON that names a file: a path with a folder, or a file name with one of these suffixes.
FILE_SUFFIXES = (".zip", ".json", ".pkl", ".yml", ".yaml", ".py")


def named_paths(value: object) -> list[str]:
    """Every path a JSON value names (recursively): whitespace-separated words holding ``/`` or ending with a file
    suffix (punctuation around them and a policy spec's ``sb3:ALGO:`` prefix dropped)."""
    if isinstance(value, dict):
        return [p for v in value.values() for p in named_paths(v)]
    if isinstance(value, list):
        return [p for v in value for p in named_paths(v)]
    if not isinstance(value, str):
        return []
    words = [w.rstrip(".").strip("()[],;'\"`") for w in value.split()]  # prose punctuation around a path
    words = [w.rsplit(":", 1)[-1] if w.startswith("sb3:") else w for w in words]
    return [w for w in words if "/" in w or w.endswith(FILE_SUFFIXES)]


def missing_files(meta: dict, folder: Path) -> list[str]:
    """The paths ``meta`` names that are absolute or not in the tree (``files``: not in ``folder``)."""
    names = named_paths({k: v for k, v in meta.items() if k != "files"})
    missing = [p for p in names if Path(p).is_absolute() or not (ROOT / p).exists()]
    return missing + [p for p in meta.get("files", {}).values() if not (folder / p).is_file()]


@pytest.mark.parametrize("path", sorted(MODELS.glob("*.json")), ids=lambda p: p.stem)
def test_checkpoint_json_names_only_files_in_the_tree(path: Path) -> None:
    """Reproducible from the tree: every file a shipped JSON names exists (repository-relative; ``files`` beside
    the JSON), and its command runs a script of the tree from the repository root."""
    meta = json.loads(path.read_text(encoding="utf-8"))
    assert missing_files(meta, path.parent) == []
    assert meta["command"][0] == "python" and (ROOT / meta["command"][1]).is_file()
    assert meta["files"]["model"] == path.with_suffix(".zip").name
    assert (ROOT / meta["hyperparams_file"]).is_file()


def test_the_path_check_can_fail() -> None:
    found = named_paths({"a": ["--out", "/tmp/r/F2"], "b": "rantzer bench --policy sb3:PPO:m.zip", "c": "(x/y.md)."})
    assert found == ["/tmp/r/F2", "m.zip", "x/y.md"]
    meta = {"command": ["python", "baselines/train.py", "--out", str(ROOT)], "files": {"model": "m.zip"}}
    assert missing_files(meta, MODELS) == [str(ROOT), "m.zip"]  # absolute, even when it exists; not beside
    assert missing_files({"init_from": {"file": "baselines/models/stages/x.stage5.zip"}}, MODELS) == [
        "baselines/models/stages/x.stage5.zip"
    ]


def test_v1_checkpoint_is_the_last_curriculum_stage() -> None:
    """``ppo-RantzerNav-v1`` was trained by the stage files of hyperparams/curriculum/, in order, in <= 30 minutes."""
    from rantzer_envs.sb3.hyperparams import load_hyperparams

    meta = json.loads(NAV_V1.with_suffix(".json").read_text())
    stages = sorted((ROOT / "baselines" / "hyperparams" / "curriculum").glob("ppo-v1-stage*.yml"))
    assert [f.name for f in stages] == [f"ppo-v1-stage{k}.yml" for k in range(1, 7)]
    assert meta["hyperparams_file"] == "baselines/hyperparams/curriculum/ppo-v1-stage6.yml"
    last = load_hyperparams(stages[-1], "RantzerNav-v1", "ppo")
    assert meta["hyperparams"]["env_kwargs"] == last.env_kwargs
    assert meta["hyperparams"]["policy_kwargs"] == last.policy_kwargs
    chain, own = [], []
    node = meta["init_from"]
    while node is not None:  # the earlier stages, latest first
        chain.append(node["timesteps"])
        own.append(node["train_wall_time_s"])
        node = node["init_from"]
    assert chain == [1_507_328] * 5 and meta["timesteps"] == 507_904
    assert meta["total_train_wall_time_s"] == pytest.approx(meta["train_wall_time_s"] + sum(own))
    assert meta["total_train_wall_time_s"] <= 30 * 60


def test_unicycle_checkpoint_is_the_last_curriculum_stage() -> None:
    """``ppo-unicycle-RantzerNav-v1`` was trained by the three unicycle stage files, in order, none of them
    imitating, in <= 45 minutes in all."""
    from rantzer_envs.sb3.hyperparams import load_hyperparams

    meta = json.loads(NAV_UNICYCLE.with_suffix(".json").read_text())
    blocks = [load_hyperparams(ROOT / stage, "RantzerNav-v1", "ppo") for stage in UNICYCLE_STAGES]
    assert all(b.policy == "OffsetFramePolicy" and b.pretrain is None for b in blocks)
    assert meta["hyperparams_file"] == UNICYCLE_STAGES[-1]
    assert meta["hyperparams"]["env_kwargs"] == blocks[-1].env_kwargs
    assert meta["hyperparams"]["policy_kwargs"] == blocks[-1].policy_kwargs
    files, steps, own = [], [], []
    node = meta["init_from"]
    while node is not None:  # the earlier stages, latest first
        files.append(node["hyperparams_file"])
        steps.append(node["timesteps"])
        own.append(node["train_wall_time_s"])
        node = node["init_from"]
    assert files[::-1] == UNICYCLE_STAGES[:-1]
    assert steps == [2_007_040] * 2 and meta["timesteps"] == 1_007_616
    assert meta["total_train_wall_time_s"] == pytest.approx(meta["train_wall_time_s"] + sum(own))
    assert meta["total_train_wall_time_s"] <= 45 * 60


def _bench(tmp_path: Path, *args: str) -> dict:
    cmd = [sys.executable, "-m", "rantzer_envs.cli", "bench", *args, "--no-plots", "--quiet"]
    cmd += ["--workers", "1", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((tmp_path / "results.json").read_text())


@pytest.mark.slow
def test_nav_checkpoints_bench(tmp_path: Path) -> None:
    spec, scratch = f"sb3:PPO:{NAV}", f"sb3:PPO:{NAV_SCRATCH}"
    out = _bench(tmp_path, "--policy", spec, "--policy", scratch, "--suite", "random", "--episodes", "20")
    res = out["results"][spec]["random"]
    assert res["episodes"] == 20
    assert res["success_rate"]["value"] >= NAV_FLOOR, res
    assert res["collision_rate"]["value"] <= NAV_COLLISION_CEILING, res
    assert out["results"][scratch]["random"]["success_rate"]["value"] >= NAV_SCRATCH_FLOOR


@pytest.mark.slow
def test_nav_v1_checkpoints_bench(tmp_path: Path) -> None:
    spec, trap = f"sb3:PPO:{NAV_V1}", f"sb3:PPO:{NAV_TRAP}"
    out = _bench(
        tmp_path, "--policy", spec, "--policy", trap, "--suite", "random", "--suite", "trap", "--episodes", "20"
    )
    res = out["results"][spec]["random"]
    assert res["episodes"] == 20
    assert res["success_rate"]["value"] >= V1_FLOOR, res
    assert res["collision_rate"]["value"] <= V1_COLLISION_CEILING, res
    assert out["results"][spec]["trap"]["success_rate"]["value"] >= V1_TRAP_FLOOR, out["results"][spec]["trap"]
    forest = _bench(tmp_path / "forest", "--policy", spec, "--suite", "forest", "--episodes", "10")
    assert forest["results"][spec]["forest"]["success_rate"]["value"] >= V1_FOREST_FLOOR, forest["results"][spec]
    trap_random, trap_trap = out["results"][trap]["random"], out["results"][trap]["trap"]
    assert trap_trap["episodes"] == 20
    assert trap_trap["success_rate"]["value"] >= TRAP_FLOOR, trap_trap
    assert trap_random["success_rate"]["value"] >= TRAP_RANDOM_FLOOR, trap_random
    assert trap_random["collision_rate"]["value"] <= TRAP_COLLISION_CEILING, trap_random


@pytest.mark.slow
def test_unicycle_checkpoint_bench(tmp_path: Path) -> None:
    spec = f"sb3:PPO:{NAV_UNICYCLE}"
    args = ["--env-arg", "kinematics=unicycle", "--policy", spec, "--suite", "random", "--suite", "dense"]
    out = _bench(tmp_path, *args, "--episodes", "20")
    res, dense = out["results"][spec]["random"], out["results"][spec]["dense"]
    assert res["episodes"] == dense["episodes"] == 20
    assert res["success_rate"]["value"] >= UNICYCLE_FLOOR, res
    assert res["collision_rate"]["value"] <= UNICYCLE_COLLISION_CEILING, res
    assert dense["success_rate"]["value"] >= UNICYCLE_DENSE_FLOOR, dense


@pytest.mark.slow
def test_formation_checkpoint_bench(tmp_path: Path) -> None:
    spec = f"sb3:PPO:{FORMATION}"
    args = ["--env", "formation", "--formation", "square", "--policy", spec, "--episodes", "10"]
    out = _bench(tmp_path, *args)
    suite = next(iter(out["results"][spec].values()))
    assert suite["success_rate"]["value"] >= FORMATION_FLOOR, suite


def test_nav_checkpoint_passes_gap_trap_where_the_analytic_controller_stops() -> None:
    """The README's claim: the shipped policy goes through gap-trap's 0.01 gap (analytic:paper is trapped)."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    from rantzer_envs.policies.analytic_nav import AnalyticNavPolicy

    env = gym.make("RantzerNav-v0", scene="gap-trap")
    outcomes = {}
    for name in ("ppo", "analytic"):
        obs, info = env.reset(seed=0)
        policy = PPO.load(NAV, device="cpu") if name == "ppo" else AnalyticNavPolicy.for_env(env, "paper")
        for _ in range(200):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs, deterministic=True)[0])
            if terminated or truncated:
                break
        outcomes[name] = (info["is_success"], info["collision"], info["distance"])
    assert outcomes["ppo"][:2] == (True, False), outcomes
    assert outcomes["analytic"][0] is False and outcomes["analytic"][2] > 2.0, outcomes
