"""The simulated humans of a cross-play study, written ``MODEL`` or ``MODEL:KEY=VALUE,...``.

A :class:`HumanSpec` is a model name and its options; its text form reads values as numbers or
true/false when they look like one, and commas inside parentheses belong to the value, so
``randomized:fatigue_rate=uniform(0.01, 0.04)`` is one option. A fitted file is the model
``fitted:PATH``, its options after a colon or a comma (``fitted:human.toml:beta=0.5`` or
``fitted:human.toml,beta=0.5``; the label writes the colon), so a PATH holds no ``=``. The
study's default training and held-out humans are here too.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from hrc_asp.checks import is_flag
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import human_model_names, make_human
from hrc_asp.humans.registry import option_value

_SPEC = re.compile(r"^(?P<model>[^=]*?)(?::(?P<options>[A-Za-z_][A-Za-z0-9_]*\s*=.*))?$",
                   re.DOTALL)
_FITTED = re.compile(
    r"^(?P<model>fitted:[^=]+?)(?:[:,](?P<options>[A-Za-z_][A-Za-z0-9_]*\s*=.*))?$", re.DOTALL)
_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _value_text(value: Any) -> str:
    if is_flag(value):
        return "true" if value else "false"
    return str(value)


def _split_options(text: str) -> list[str]:
    """``text`` split at the commas outside parentheses."""
    parts, depth, start = [], 0, 0
    for i, char in enumerate(text):
        if char == "(":
            depth += 1
        elif char == ")":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return parts


@dataclass(frozen=True)
class HumanSpec:
    """A simulated human of the study: a model name (registered, or ``module:Class``) and its
    options, in key order."""

    model: str
    options: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", tuple(sorted(dict(self.options).items())))

    @classmethod
    def of(cls, model: str, **options: Any) -> HumanSpec:
        """The spec of ``model`` with ``options``."""
        return cls(model, tuple(options.items()))

    @classmethod
    def parse(cls, text: str) -> HumanSpec:
        """``MODEL`` or ``MODEL:KEY=VALUE,KEY=VALUE``; a ConfigurationError naming ``text``."""
        found = (_FITTED if text.strip().startswith("fitted:") else _SPEC).match(text.strip())
        model = found.group("model").strip() if found else ""
        if not model:
            raise ConfigurationError(f"human spec {text!r}: expected MODEL or "
                                     "MODEL:KEY=VALUE,KEY=VALUE")
        options: dict[str, Any] = {}
        given = found.group("options")
        for item in _split_options(given) if given else []:
            key, sep, value = item.partition("=")
            key = key.strip()
            if not sep or not _KEY.match(key):
                raise ConfigurationError(f"human spec {text!r}: {item.strip()!r} is not "
                                         "KEY=VALUE")
            if key in options:
                raise ConfigurationError(f"human spec {text!r}: option {key!r} given twice")
            options[key] = option_value(value)
        return cls(model, tuple(options.items()))

    @classmethod
    def coerce(cls, spec: HumanSpec | str) -> HumanSpec:
        """``spec`` itself, or the spec its text gives."""
        if isinstance(spec, HumanSpec):
            return spec
        if isinstance(spec, str):
            return cls.parse(spec)
        raise ConfigurationError(f"a human spec is a HumanSpec or text, got {spec!r}")

    @property
    def label(self) -> str:
        """The spec as text (what :meth:`parse` reads back)."""
        if not self.options:
            return self.model
        return f"{self.model}:" + ",".join(f"{k}={_value_text(v)}" for k, v in self.options)

    @property
    def kwargs(self) -> dict[str, Any]:
        """The options as the model's keyword arguments."""
        return dict(self.options)

    def check(self, problem: Any) -> None:
        """Build the model once for ``problem``: a ConfigurationError naming the spec if it
        cannot be built (unknown model or option, a value out of range)."""
        try:
            make_human(self.model, problem, **self.kwargs)
        except ConfigurationError as exc:
            raise ConfigurationError(f"human spec {self.label!r}: {exc}") from None

    def as_dict(self) -> dict[str, Any]:
        """The spec as JSON: ``{"model", "options", "label"}``."""
        return {"model": self.model, "options": self.kwargs, "label": self.label}


#: The population: a fatigued human whose rates are drawn for every assembly over the range
#: of the fatigue presets (:mod:`hrc_asp.humans.presets`).
POPULATION = HumanSpec.of("randomized", inner="fatigued", fatigue_rate="uniform(0.01, 0.04)",
                          recovery_rate="uniform(0.025, 0.10)")
DEFAULT_TRAIN_HUMANS: tuple[HumanSpec, ...] = (
    HumanSpec("fatigued"), HumanSpec("fatigued-fast"), HumanSpec("fatigued-slow-recovery"),
    HumanSpec("boltzmann-fatigued"), POPULATION)


def default_heldout_humans() -> tuple[HumanSpec, ...]:
    """The default held-out humans: the other two fatigue presets, ``adaptive`` when that model
    is registered, and a noisier Boltzmann-rational fatigued human (``beta`` 0.3)."""
    adaptive = (HumanSpec("adaptive"),) if "adaptive" in human_model_names() else ()
    return (HumanSpec("fatigued-slow"), HumanSpec("fatigued-fast-recovery"), *adaptive,
            HumanSpec.of("boltzmann-fatigued", beta=0.3))
