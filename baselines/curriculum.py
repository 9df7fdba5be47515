"""Train a policy in stages: each stage is a ``baselines/train.py`` run started from the previous stage's weights.

Usage::

    python baselines/curriculum.py --stages baselines/hyperparams/curriculum/ppo-v1-stage{1,2,3,4,5,6}.yml \\
        --name ppo-RantzerNav-v1 --out baselines/models --seed 0

Stage ``k`` of ``n`` writes ``OUT/stages/<name>.stage<k>.{zip,json}``; the last stage writes ``OUT/<name>.*``.
Each stage after the first runs ``train.py --init-from`` the previous stage's zip, so the last JSON's
``init_from`` holds the whole chain (each stage's command, steps and wall time) and its
``total_train_wall_time_s`` the sum over all stages. Every other argument (``--env``, ``--eval-episodes``, ...)
goes to every stage's ``train.py``.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

HERE = Path(__file__).resolve().parent


def load_train() -> ModuleType:
    """``baselines/train.py`` as a module."""
    spec = importlib.util.spec_from_file_location("rantzer_baselines_train", HERE / "train.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
    return 0


if __name__ == "__main__":
    sys.exit(main())
