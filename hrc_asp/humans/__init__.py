"""Human models for human-robot collaboration: the protocol, built-ins and the plug-in registry."""

from hrc_asp.humans.adaptive import AdaptiveHuman
from hrc_asp.humans.base import (
    Decision,
    FinishedAssembly,
    HumanModel,
    Pruning,
    quickest_wanted_task,
)
from hrc_asp.humans.boltzmann import BoltzmannFatiguedHuman, BoltzmannHuman
from hrc_asp.humans.builtin import FatiguedHuman, PreferenceHuman
from hrc_asp.humans.presets import FATIGUE_PRESETS
from hrc_asp.humans.randomized import RandomizedHuman
from hrc_asp.humans.registry import (
    ENTRY_POINT_GROUP,
    file_human,
    get_human_model,
    human_model_names,
    make_human,
    register_human_model,
)

__all__ = [
    "ENTRY_POINT_GROUP",
    "FATIGUE_PRESETS",
    "AdaptiveHuman",
    "BoltzmannFatiguedHuman",
    "BoltzmannHuman",
    "Decision",
    "FatiguedHuman",
    "FinishedAssembly",
    "HumanModel",
    "PreferenceHuman",
    "Pruning",
    "RandomizedHuman",
    "file_human",
    "get_human_model",
    "human_model_names",
    "make_human",
    "quickest_wanted_task",
    "register_human_model",
]
