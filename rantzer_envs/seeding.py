"""The two seed streams: training resets and evaluation resets never share a seed.

Every evaluation episode (``rantzer bench``, the final evaluation of ``baselines/train.py``) is reset with a
seed of the *evaluation stream*: evaluation seed ``S`` (any integer ``>= 0``, ``rantzer bench --seed S``)
and episode ``k`` give the reset seed ``EVAL_SEED_BASE + S + k``. Training code takes its reset seeds
below :data:`EVAL_SEED_BASE` (:func:`check_training_seed`, used by ``make_vec_env`` and ``train.py``), so
no evaluation episode is ever a training episode, whatever seeds the user picks. ``tests/test_seeding.py``
checks both sides.
"""

from __future__ import annotations

from rantzer_envs.validation import as_int

#: First reset seed of the evaluation stream; every training reset seed is below it.
EVAL_SEED_BASE = 1_000_000


def evaluation_seed(seed: int, episode: int = 0) -> int:
    """The reset seed of evaluation episode ``episode`` of evaluation seed ``seed`` (both integers >= 0)."""
    return EVAL_SEED_BASE + as_int(seed, "seed", minimum=0) + as_int(episode, "episode", minimum=0)


def evaluation_seeds(seed: int, count: int) -> list[int]:
    """The reset seeds of ``count`` evaluation episodes of evaluation seed ``seed``."""
    n = as_int(count, "count", minimum=1)
    first = evaluation_seed(seed)
    return list(range(first, first + n))


def check_training_seed(seed: object, copies: int = 1, name: str = "seed") -> int:
    """A training seed whose ``copies`` consecutive reset seeds ``seed .. seed + copies - 1`` stay below
    :data:`EVAL_SEED_BASE`; ``ValueError`` naming ``name`` otherwise."""
    limit = EVAL_SEED_BASE - as_int(copies, "copies", minimum=1)
    try:
        return as_int(seed, name, minimum=0, maximum=limit)
    except ValueError:
        raise ValueError(
            f"{name}={seed!r}: must be an integer in [0, {EVAL_SEED_BASE} - {copies}] so that training seeds "
            f"stay below the evaluation seeds (>= {EVAL_SEED_BASE})"
        ) from None
