"""baselines/curriculum.py: stages chained by --init-from; the final JSON names the stage files, not the stage zips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_loader import load_script

ROOT = Path(__file__).resolve().parents[2]
curriculum = load_script(ROOT / "baselines" / "curriculum.py", "rantzer_curriculum")
STAGES = [f"baselines/hyperparams/curriculum/ppo-v1-stage{k}.yml" for k in (1, 2, 3)]


def _node(k: int, parent: dict | None) -> dict:
    return {"file": f"/tmp/run/stage{k}.zip", "command": ["python", "baselines/train.py", "--out", "/tmp/run"],
            "timesteps": 100 * k, "train_wall_time_s": float(k), "init_from": parent}  # fmt: skip


def test_record_names_the_stage_files_in_order() -> None:
    chain = _node(2, _node(1, None))
    meta = {"command": ["python", "baselines/train.py", "--init-from", "/tmp/run/stage2.zip"], "init_from": chain}
    command = ["python", "baselines/curriculum.py", "--stages", *STAGES, "--out", "baselines/models"]
    record = curriculum.curriculum_record(meta, STAGES, command)
    assert record["command"] == command
    stage2, stage1 = record["init_from"], record["init_from"]["init_from"]
    assert (stage2["stage"], stage2["hyperparams_file"], stage2["timesteps"]) == (2, STAGES[1], 200)
    assert (stage1["stage"], stage1["hyperparams_file"], stage1["init_from"]) == (1, STAGES[0], None)
    assert "/tmp" not in json.dumps(record)  # the intermediate zips and stage commands are gone
    assert meta["init_from"]["file"] == "/tmp/run/stage2.zip"  # the input is not modified


def test_record_refuses_a_chain_of_another_length() -> None:
    with pytest.raises(ValueError, match="fewer than 3 stages"):
        curriculum.curriculum_record({"init_from": _node(1, None)}, STAGES, ["python"])
    with pytest.raises(ValueError, match="more than 3 stages"):
        curriculum.curriculum_record({"init_from": _node(3, _node(2, _node(1, None)))}, STAGES, ["python"])


def test_a_two_stage_run_writes_the_curriculum_record(tmp_path: Path) -> None:
    stages = []
    for k in (1, 2):
        path = tmp_path / f"stage{k}.yml"
        path.write_text(
            "RantzerNav-v1:\n  n_envs: 2\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
            f"  learning_rate: {k}.0e-4\n  policy_kwargs: {{net_arch: [8, 8]}}\n"
        )
        stages.append(str(path))
    argv = ["--stages", *stages, "--name", "tiny", "--out", str(tmp_path / "out"), "--timesteps", "64"]
    argv += ["--eval-freq", "0", "--eval-suite", "paper", "--no-progress"]
    assert curriculum.main(argv) == 0
    meta = json.loads((tmp_path / "out" / "tiny.json").read_text())
    assert meta["command"] == ["python", "baselines/curriculum.py", *argv]
    assert meta["hyperparams"]["learning_rate"] == 2.0e-4  # the last stage's
    first = meta["init_from"]
    assert first["stage"] == 1 and first["hyperparams_file"] == stages[0] and first["init_from"] is None
    assert "file" not in first and "command" not in first
    assert meta["total_train_wall_time_s"] == pytest.approx(meta["train_wall_time_s"] + first["train_wall_time_s"])
    assert meta["evaluation"]["suite"] == "paper"
