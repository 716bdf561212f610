"""Fatigued humans with other fatigue and recovery rates: named presets of the fatigued model.

The fatigued human (:class:`~hrc_asp.humans.builtin.FatiguedHuman`) tires at rate
``lambda = fatigue_rate * load`` while working and recovers at rate ``mu = recovery_rate``
while idle (:mod:`hrc_asp.humans.fatigue`, Jaber and Neumann 2010). Jaber and Neumann study how
the system's performance depends on these two rates (they find that faster recovery improves
it); people differ in both. Each preset below is the fatigued model with one rate halved or
doubled from its default (``fatigue_rate`` 0.02, ``recovery_rate`` 0.05 per time unit); the
factor of two is this package's choice, to span slower and faster humans around the default,
not a value taken from the paper. Everything else (slowdown, fatigue limit, rest threshold,
the choice rule) is the fatigued model's, and every option can still be overridden.

=========================  ==============  ===============
preset                     fatigue_rate    recovery_rate
=========================  ==============  ===============
``fatigued-fast``          0.04            0.05
``fatigued-slow``          0.01            0.05
``fatigued-slow-recovery`` 0.02            0.025
``fatigued-fast-recovery`` 0.02            0.10
=========================  ==============  ===============
"""

from __future__ import annotations

from typing import Any, ClassVar

from hrc_asp.humans.builtin import FatiguedHuman


class FastFatiguingHuman(FatiguedHuman):
    """A fatigued human who tires twice as fast (``fatigue_rate`` 0.04)."""

    name: ClassVar[str] = "fatigued-fast"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, "fatigue_rate": 0.04}


class SlowFatiguingHuman(FatiguedHuman):
    """A fatigued human who tires half as fast (``fatigue_rate`` 0.01)."""

    name: ClassVar[str] = "fatigued-slow"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, "fatigue_rate": 0.01}


class SlowRecoveringHuman(FatiguedHuman):
    """A fatigued human who recovers half as fast (``recovery_rate`` 0.025)."""

    name: ClassVar[str] = "fatigued-slow-recovery"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, "recovery_rate": 0.025}


class FastRecoveringHuman(FatiguedHuman):
    """A fatigued human who recovers twice as fast (``recovery_rate`` 0.10)."""

    name: ClassVar[str] = "fatigued-fast-recovery"
    defaults: ClassVar[dict[str, Any]] = {**FatiguedHuman.defaults, "recovery_rate": 0.10}


#: The presets, in the order of the table above.
FATIGUE_PRESETS: tuple[type[FatiguedHuman], ...] = (
    FastFatiguingHuman, SlowFatiguingHuman, SlowRecoveringHuman, FastRecoveringHuman)
