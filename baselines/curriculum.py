"""Train a policy in stages: each stage is a ``baselines/train.py`` run started from the previous stage's weights.

Usage::

    python baselines/curriculum.py --stages baselines/hyperparams/curriculum/ppo-v1-stage{1,2,3,4,5,6}.yml \\
        --name ppo-RantzerNav-v1 --out baselines/models --seed 0

Stage ``k`` of ``n`` writes ``OUT/stages/<name>.stage<k>.{zip,json}``; the last stage writes ``OUT/<name>.*``.
Each stage after the first runs ``train.py --init-from`` the previous stage's zip. The last JSON is then
rewritten to be reproducible from the tree (:func:`curriculum_record`): its ``command`` is this curriculum
command, and its ``init_from`` holds the chain of earlier stages by their hyperparameter files (steps, wall
times), not by the intermediate zips; ``total_train_wall_time_s`` is the sum over all stages. Every other
argument (``--env``, ``--eval-episodes``, ...) goes to every stage's ``train.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

HERE = Path(__file__).resolve().parent


def load_train() -> ModuleType:
    """``baselines/train.py`` as a module."""
    spec = importlib.util.spec_from_file_location("rantzer_baselines_train", HERE / "train.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def curriculum_record(meta: dict[str, Any], stages: list[str], command: list[str]) -> dict[str, Any]:
    """The final stage's metadata ``meta`` as shipped: ``command`` the curriculum command, and each earlier stage
    of the ``init_from`` chain named by its hyperparameter file (``stages``, in order, repository-relative) in
    place of the intermediate zip and the stage's own ``train.py`` command (they name files outside the tree)."""
    out = {**meta, "command": list(command)}
    node: dict[str, Any] | None = out
    for k in range(len(stages) - 1, 0, -1):  # the node that started stage k + 1 is stage k
        parent = None if node is None else node.get("init_from")
        if parent is None:
            raise ValueError(f"init_from: the chain has fewer than {len(stages)} stages")
        parent = {key: v for key, v in parent.items() if key not in ("file", "command")}
        parent = {"stage": k, "hyperparams_file": stages[k - 1], **parent}
        assert node is not None
        node["init_from"] = parent
        node = parent
    if node is not None and node.get("init_from") is not None:
        raise ValueError(f"init_from: the chain has more than {len(stages)} stages")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the stages in order; returns the first non-zero exit code of a stage, else 0."""
    p = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    p.add_argument("--stages", type=Path, nargs="+", required=True, help="hyperparameter files, one per stage")
    p.add_argument("--name", required=True, help="file stem of the final model")
    p.add_argument("--out", type=Path, default=Path("rantzer-out/train"), help="output directory")
    p.add_argument("--algo", default="ppo", help="algorithm of every stage (default ppo)")
    args, rest = p.parse_known_args(argv)
    for flag in ("--hyperparams", "--init-from", "--name", "--out"):
        if any(r == flag or r.startswith(flag + "=") for r in rest):
            p.error(f"{flag}: set by the curriculum for each stage; not allowed here")
    for path in args.stages:
        if not path.is_file():
            p.error(f"--stages: {path}: no such file")
    train = load_train()
    previous: Path | None = None
    for k, hp in enumerate(args.stages, start=1):
        last = k == len(args.stages)
        out = args.out if last else args.out / "stages"
        name = args.name if last else f"{args.name}.stage{k}"
        cmd = ["--algo", args.algo, "--hyperparams", str(hp), "--out", str(out), "--name", name, *rest]
        if previous is not None:
            cmd += ["--init-from", str(previous)]
        print(f"curriculum stage {k}/{len(args.stages)}: {hp}", flush=True)
        code = train.main(cmd)
        if code:
            return int(code)
        previous = out / f"{name}.zip"
    assert previous is not None
    meta_path = previous.with_suffix(".json")
    train_argv = list(sys.argv[1:] if argv is None else argv)
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    stages = [train.repo_relative(p) for p in args.stages]
    record = curriculum_record(meta, stages, ["python", "baselines/curriculum.py", *train_argv])
    meta_path.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
