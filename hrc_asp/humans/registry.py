"""Finding human models by name: built-ins, an entry-point group, ``module:Class`` or a
fitted file.

Third-party packages expose models in the ``hrc_asp.human_models`` entry-point group::

    [project.entry-points."hrc_asp.human_models"]
    tired-operator = "my_package.models:TiredOperator"

or a model is named directly as ``my_package.models:TiredOperator`` (dotted names, no relative
module); the module is looked up as ``python -m`` would, the working folder first (for that
import only), then the Python path. ``fitted:PATH`` names a file that ``hrc-asp fit-human``
wrote (:func:`~hrc_asp.humans.fitted.load_fitted`: the fitted human with that file's
parameters; the prefix always means a file, never a module named ``fitted``). Code can also
call :func:`register_human_model`; the built-in names cannot be replaced, and a name
registered already only with ``replace=True``.

``module:Class`` imports (runs) that module, so it is accepted only where the user chose it:
the command line's ``--human-model`` and the Python API. A problem file's ``[human] model``
may name only registered models and installed entry points (not ``fitted:PATH`` either: its
path would be read from the working folder of whoever runs the command, not beside the
file); :func:`file_human` builds the human that table describes as every command does, so
``hrc-asp validate`` refuses what a command would, and imports nothing a file names.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from importlib.metadata import entry_points
from typing import Any

from hrc_asp.errors import ConfigurationError, PluginError
from hrc_asp.humans.adaptive import AdaptiveHuman
from hrc_asp.humans.base import HumanModel
from hrc_asp.humans.boltzmann import BoltzmannFatiguedHuman, BoltzmannHuman
from hrc_asp.humans.builtin import FatiguedHuman, PreferenceHuman
from hrc_asp.humans.fitted import SPEC_PREFIX, FittedHuman, is_fitted_spec, load_fitted
from hrc_asp.humans.presets import FATIGUE_PRESETS
from hrc_asp.problem.model import AssemblyProblem

ENTRY_POINT_GROUP = "hrc_asp.human_models"
#: The model a problem file's ``[human]`` table stands for when it names none.
DEFAULT_MODEL = PreferenceHuman.name
_REGISTRY: dict[str, type[HumanModel]] = {}
_BUILTIN: set[str] = set()
_SPEC_FORM = "module:Class (a dotted module path, a colon, a class; e.g. my_models:Tired)"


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


def register_human_model(name: str, model: type[HumanModel], *, replace: bool = False) -> None:
    """Make ``model`` known as ``name``.

    A built-in name is never replaced; a name registered already (or an installed entry
    point's) is replaced only with ``replace=True``; registering the same class again under
    its name changes nothing. A :class:`~hrc_asp.errors.PluginError` says why otherwise.
    """
    if not isinstance(model, type) or not issubclass(model, HumanModel):
        raise PluginError(f"a human model must subclass hrc_asp.humans.HumanModel, got {model!r}")
    if not isinstance(name, str) or not name or ":" in name:
        raise PluginError(f"a human model's name is a non-empty text without ':' (which "
                          f"stands for module:Class), got {name!r}")
    if _REGISTRY.get(name) is model:
        return
    if name in _BUILTIN:
        raise PluginError(f"human model {name!r} is built in and cannot be replaced; register "
                          f"{_qualified(model)} under a name of its own")
    known = _REGISTRY.get(name)
    if not replace and (known is not None or name in human_model_names()):
        what = _qualified(known) if known is not None else "an installed entry point"
        raise PluginError(f"human model {name!r} is registered already ({what}); pass "
                          "replace=True to replace it")
    _REGISTRY[name] = model


def _register_builtin(model: type[HumanModel]) -> None:
    """Register one of the library's own models under its name, which then cannot change."""
    _REGISTRY[model.name] = model
    _BUILTIN.add(model.name)


def _qualified(model: type) -> str:
    return f"{model.__module__}.{model.__qualname__}"


def human_model_names() -> list[str]:
    """Registered names and those of installed entry points."""
    return sorted(set(_REGISTRY) | {ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)})


def check_model_spec(spec: str) -> str:
    """``spec`` itself if it is well formed: a name, ``fitted:PATH``, or ``module:Class`` with a
    dotted module path and a (dotted) attribute; a one-line ConfigurationError naming it
    otherwise."""
    if is_fitted_spec(spec):
        if not spec.removeprefix(SPEC_PREFIX).strip():
            raise ConfigurationError(f"human model {spec!r}: expected fitted:PATH, the file "
                                     "that hrc-asp fit-human wrote")
        return spec
    if ":" not in spec:
        if not spec.strip():
            raise ConfigurationError(f"human model {spec!r}: expected a registered name or "
                                     f"{_SPEC_FORM}")
        return spec
    module_name, _, attribute = spec.partition(":")
    if module_name.startswith("."):
        raise ConfigurationError(f"human model {spec!r}: a relative module cannot be imported: "
                                 f"give {_SPEC_FORM} with the module's full path")
    if not (_dotted(module_name) and _dotted(attribute)):
        raise ConfigurationError(f"human model {spec!r}: expected a registered name or "
                                 f"{_SPEC_FORM}")
    return spec


def _dotted(text: str) -> bool:
    return bool(text) and all(part.isidentifier() for part in text.split("."))


@contextmanager
def _working_folder_first() -> Iterator[None]:
    """The working folder first on ``sys.path`` (as ``python -m`` puts it) while inside."""
    try:
        folder: str | None = os.getcwd()
    except OSError:  # the working folder was removed: nothing to look in
        folder = None
    added = folder is not None and sys.path[:1] not in ([""], [folder])
    if added:
        sys.path.insert(0, folder)
    try:
        yield
    finally:
        if added and folder in sys.path:
            sys.path.remove(folder)  # the first occurrence: the one put there above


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
    if is_fitted_spec(spec):
        if named_in is not None:
            raise ConfigurationError(
                f"{named_in} {spec!r}: a problem file may not name a fitted human file (its "
                "path would be read from the working folder, not beside the problem file); "
                "pass it on the command line (--human-model fitted:PATH) or to the Python API")
        return load_fitted(check_model_spec(spec))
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
    check_model_spec(spec)
    if ":" in spec:
        return _checked(_imported(spec), spec)
    raise ConfigurationError(f"unknown human model {spec!r} (known: "
                             f"{', '.join(human_model_names())}; or give module:Class)")


def _imported(spec: str) -> Any:
    """What a well-formed ``module:Class`` names, imported as ``python -m`` would."""
    module_name, _, attribute = spec.partition(":")
    try:
        with _working_folder_first():
            found: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigurationError(
            f"human model {spec!r}: cannot import {module_name!r} ({exc}); a module is looked "
            "up in the working folder, then on the Python path") from None
    for part in attribute.split("."):
        if not hasattr(found, part):
            raise ConfigurationError(f"human model {spec!r}: module {module_name!r} has no "
                                     f"{attribute!r}")
        found = getattr(found, part)
    return found


def _checked(model: Any, what: str) -> type[HumanModel]:
    if not isinstance(model, type) or not issubclass(model, HumanModel):
        raise ConfigurationError(f"human model {what}: {model!r} is not a HumanModel subclass")
    return model


def file_human(problem: AssemblyProblem) -> HumanModel:
    """The human the problem file's ``[human]`` table describes, built as every command builds
    it; what is wrong there is a ConfigurationError naming the file and the key.

    The table's ``model`` is a registered model or installed entry point (never ``module:Class``:
    a file cannot make the library import a module), :data:`DEFAULT_MODEL` when it names none;
    its other keys are that model's options, so a table that names no model has none.
    """
    table = problem.human_options
    if "model" not in table and table:
        raise ConfigurationError(
            f"{problem.source}: [human] {min(table)}: an option, but the table names no model "
            f"(its options belong to the model it names: add model = \"{DEFAULT_MODEL}\" or "
            "another)")
    name = str(table.get("model", DEFAULT_MODEL))
    model = get_human_model(name, named_in=f"{problem.source}: [human] model")
    return _built(model, problem, {}, name, in_file=True)


def make_human(spec: str | type[HumanModel] | None, problem: AssemblyProblem,
               **options: Any) -> HumanModel:
    """Build a human model for ``problem``; ``None`` takes the problem's ``[human] model``
    (see :func:`file_human`).

    The problem file's ``[human]`` parameters apply only to the model that table names; where
    they apply, they are checked alone first, so what is wrong in the file names the file.
    """
    table = problem.human_options
    if spec is None:
        human = file_human(problem)
        if not options:
            return human
        model, label = type(human), str(table.get("model", DEFAULT_MODEL))
    else:
        model, label = get_human_model(spec), spec
        if model.name and table.get("model") == model.name and len(table) > 1:
            _built(model, problem, {}, label, in_file=True)
    return _built(model, problem, options, label, in_file=False)


def _built(model: type[HumanModel], problem: AssemblyProblem, options: dict[str, Any],
           label: object, *, in_file: bool) -> HumanModel:
    """``model`` built for ``problem`` with ``options``; a refusal ``in_file`` (of the file's
    own ``[human]`` table) names the file."""
    try:
        return model(problem, **options)
    except ConfigurationError as exc:
        message = str(exc)
    except (TypeError, ValueError) as exc:  # an abstract class, other arguments, a bad option
        message = f"human model {label!r} cannot be built: {exc}"
    if in_file and not message.startswith(f"{problem.source}:"):
        message = f"{problem.source}: [human]: {message}"
    raise ConfigurationError(message) from None


_register_builtin(PreferenceHuman)
_register_builtin(FatiguedHuman)
_register_builtin(BoltzmannHuman)
_register_builtin(BoltzmannFatiguedHuman)
_register_builtin(AdaptiveHuman)
_register_builtin(FittedHuman)
for _preset in FATIGUE_PRESETS:
    _register_builtin(_preset)
# ``randomized`` registers itself (hrc_asp.humans.randomized looks models up here).
