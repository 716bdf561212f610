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

from hrc_asp.humans.builtin import FatiguedHuman


class FatiguePreset(FatiguedHuman):
    """The fatigued model under a preset's name, with some of its rates changed: a subclass
    gives them as class arguments (``preset=`` its name, then the changed defaults)."""

    def __init_subclass__(cls, *, preset: str | None = None, **rates: float) -> None:
        super().__init_subclass__()
        if preset is not None:  # a subclass of a preset keeps the preset's name and rates
            cls.name = preset
            cls.defaults = {**FatiguedHuman.defaults, **rates}


class FastFatiguingHuman(FatiguePreset, preset="fatigued-fast", fatigue_rate=0.04):
    """A fatigued human who tires twice as fast (``fatigue_rate`` 0.04)."""


class SlowFatiguingHuman(FatiguePreset, preset="fatigued-slow", fatigue_rate=0.01):
    """A fatigued human who tires half as fast (``fatigue_rate`` 0.01)."""


class SlowRecoveringHuman(FatiguePreset, preset="fatigued-slow-recovery", recovery_rate=0.025):
    """A fatigued human who recovers half as fast (``recovery_rate`` 0.025)."""


class FastRecoveringHuman(FatiguePreset, preset="fatigued-fast-recovery", recovery_rate=0.10):
    """A fatigued human who recovers twice as fast (``recovery_rate`` 0.10)."""


#: The presets, in the order of the table above.
FATIGUE_PRESETS: tuple[type[FatiguedHuman], ...] = (
    FastFatiguingHuman, SlowFatiguingHuman, SlowRecoveringHuman, FastRecoveringHuman)
