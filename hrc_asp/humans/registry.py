"""Finding human models by name: built-ins, an entry-point group, or ``module:Class``.

Third-party packages expose models in the ``hrc_asp.human_models`` entry-point group::

    [project.entry-points."hrc_asp.human_models"]
    tired-operator = "my_package.models:TiredOperator"

or a model is named directly as ``my_package.models:TiredOperator``. Code can also call
:func:`register_human_model`.

``module:Class`` imports (runs) that module, so it is accepted only where the user chose it:
the command line's ``--human-model`` and the Python API. A problem file's ``[human] model``
may name only registered models and installed entry points.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any

from hrc_asp.errors import ConfigurationError, PluginError
from hrc_asp.humans.adaptive import AdaptiveHuman
from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.boltzmann import BoltzmannFatiguedHuman, BoltzmannHuman
from hrc_asp.humans.builtin import FatiguedHuman, PreferenceHuman
from hrc_asp.humans.presets import FATIGUE_PRESETS
from hrc_asp.problem.model import AssemblyProblem

ENTRY_POINT_GROUP = "hrc_asp.human_models"
_REGISTRY: dict[str, type[HumanModel]] = {}


def option_value(text: str) -> Any:
    """A model option given as text: true/false, an integer, a float, else the text itself
    (its surrounding spaces taken off)."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def register_human_model(name: str, model: type[HumanModel]) -> None:
    """Make ``model`` known as ``name`` (replacing an earlier registration of that name)."""
    if not isinstance(model, type) or not issubclass(model, HumanModel):
        raise PluginError(f"a human model must subclass hrc_asp.humans.HumanModel, got {model!r}")
    _REGISTRY[name] = model


def human_model_names() -> list[str]:
    """Registered names and those of installed entry points."""
    return sorted(set(_REGISTRY) | {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)})


def get_human_model(spec: str | type[HumanModel], *,
                    named_in: str | None = None) -> type[HumanModel]:
    """The model class for a registered name, an entry-point name or ``module:Class``.

    ``named_in`` says where ``spec`` was read from a file (e.g. ``"team.toml: [human] model"``):
    then ``module:Class``, which would import and run that module, is refused.
    """
    if isinstance(spec, type):
        return _checked(spec, spec.__name__)
    if not isinstance(spec, str):
        raise ConfigurationError(f"a human model is a registered name, module:Class or a "
                                 f"HumanModel class, got {spec!r}")
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == spec]
    if found:
        return _checked(found[0].load(), f"entry point {spec!r}")
    if named_in is not None:
        if ":" in spec:
            raise ConfigurationError(
                f"{named_in} {spec!r}: a problem file may name only a registered human model "
                f"({', '.join(human_model_names())}), not a module:Class, which would import and "
                "run that module; to use it, pass it on the command line (--human-model) or to "
                "the Python API (human_model=)")
        raise ConfigurationError(f"{named_in}: unknown human model {spec!r} (known: "
                                 f"{', '.join(human_model_names())})")
    if ":" in spec:
        module_name, _, attribute = spec.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise ConfigurationError(f"human model {spec!r}: cannot import {module_name!r} ({exc})"
                                     ) from None
        if not hasattr(module, attribute):
            raise ConfigurationError(f"human model {spec!r}: module {module_name!r} has no "
                                     f"{attribute!r}")
        return _checked(getattr(module, attribute), spec)
    raise ConfigurationError(f"unknown human model {spec!r} (known: "
                             f"{', '.join(human_model_names())}; or give module:Class)")


def _checked(model: Any, what: str) -> type[HumanModel]:
    if not isinstance(model, type) or not issubclass(model, HumanModel):
        raise ConfigurationError(f"human model {what}: {model!r} is not a HumanModel subclass")
    return model


def make_human(spec: str | type[HumanModel] | None, problem: AssemblyProblem,
               **options: Any) -> HumanModel:
    """Build a human model for ``problem``; ``None`` takes the problem's ``[human] model``
    (a registered model: a file cannot make the library import a module).

    The problem file's ``[human]`` parameters apply only to the model that table names.
    """
    if spec is None:  # the problem file's choice: registered models only
        spec = str(problem.human_options.get("model", PreferenceHuman.name))
        model = get_human_model(spec, named_in=f"{problem.source}: [human] model")
    else:
        model = get_human_model(spec)
    try:
        return model(problem, **options)
    except ConfigurationError:
        raise
    except (TypeError, ValueError) as exc:  # an abstract class, other arguments, a bad option
        raise ConfigurationError(f"human model {spec!r} cannot be built: {exc}") from None


register_human_model(PreferenceHuman.name, PreferenceHuman)
register_human_model(FatiguedHuman.name, FatiguedHuman)
register_human_model(BoltzmannHuman.name, BoltzmannHuman)
register_human_model(BoltzmannFatiguedHuman.name, BoltzmannFatiguedHuman)
register_human_model(AdaptiveHuman.name, AdaptiveHuman)
for _preset in FATIGUE_PRESETS:
    register_human_model(_preset.name, _preset)
# ``randomized`` registers itself (hrc_asp.humans.randomized looks models up here).
