"""Learning algorithms behind one interface (:class:`~hrc_asp.policies.learner.Learner`).

:mod:`~hrc_asp.policies.registry` names every learner (imported on first use, so
``import hrc_asp`` stays light); :func:`train` trains one by name; :func:`load_policy` reads
any saved policy back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hrc_asp.checks import one_line
from hrc_asp.errors import ConfigurationError, PolicyFileError
from hrc_asp.policies.base import Policy, TrainResult, rollout
from hrc_asp.policies.episode_log import LOG_COLUMNS, EpisodeLogger, EpisodeRecord, log_rows
from hrc_asp.policies.learner import Learner
from hrc_asp.policies.registry import (
    LEARNERS,
    PAPER_ALGORITHMS,
    LearnerEntry,
    get_learner,
    learner_entry,
    learner_names,
)
from hrc_asp.policies.saved import POLICY_FILE, TRAINED_ON, read_policy_json
from hrc_asp.policies.training import SETTINGS, train


def load_policy(folder: str | Path, *, observation_space: Any = None,
                action_space: Any = None) -> Policy:
    """Load a policy saved with :meth:`Policy.save` (single-agent or human-robot; see
    :mod:`hrc_asp.policies.saved`); with spaces given, check it can act there. What it was
    trained on, if recorded, is its ``trained_on``.

    A policy folder is data: only JSON, tensors (``weights_only``) and NumPy arrays are read,
    and only registered classes are built. A broken or foreign folder, or one made for other
    spaces, raises :class:`~hrc_asp.errors.PolicyFileError` (a ``ValueError``) naming it.
    """
    folder = Path(folder)
    meta_path = folder / POLICY_FILE
    meta = read_policy_json(folder)
    name = meta["algorithm"]
    try:
        policy_class = get_learner(name).policy_class
    except ConfigurationError as exc:
        raise PolicyFileError(f"{meta_path}: {exc}") from None
    try:
        policy = policy_class._load_model(folder, meta)
    except PolicyFileError:
        raise
    except Exception as exc:  # a policy class's reader meeting a malformed file
        raise PolicyFileError(f"{folder}: cannot load the {name} policy "
                              f"({type(exc).__name__}: {one_line(exc)})") from None
    policy.source = folder
    policy.trained_on = meta.get(TRAINED_ON)
    policy.check_spaces(observation_space, action_space)
    return policy


__all__ = [
    "LEARNERS",
    "LOG_COLUMNS",
    "PAPER_ALGORITHMS",
    "SETTINGS",
    "EpisodeLogger",
    "EpisodeRecord",
    "Learner",
    "LearnerEntry",
    "Policy",
    "TrainResult",
    "get_learner",
    "learner_entry",
    "learner_names",
    "load_policy",
    "log_rows",
    "rollout",
    "train",
]
