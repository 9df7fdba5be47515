"""Offline datasets in the Minari format: record any ``rantzer bench`` policy spec on a suite.

Minari is the optional ``datasets`` extra (``pip install 'rantzer-envs[datasets]'``); importing this package
does not import it. See :func:`record_dataset`.
"""

from rantzer_envs.datasets.extra import EXTRA_HINT, MissingExtraError, require_minari
from rantzer_envs.datasets.recording import (
    DEFAULT_ENV_ID,
    OBSERVATIONS,
    RECORDED_INFOS,
    datasets_root,
    default_dataset_id,
    policy_slug,
    record_dataset,
)

__all__ = [
    "DEFAULT_ENV_ID",
    "EXTRA_HINT",
    "OBSERVATIONS",
    "RECORDED_INFOS",
    "MissingExtraError",
    "datasets_root",
    "default_dataset_id",
    "policy_slug",
    "record_dataset",
    "require_minari",
]
