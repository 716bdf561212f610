"""Every exception the library raises on bad input, under one base class.

Each also derives from the built-in exception it refines (``ValueError``, ``TypeError``), so
``except ValueError`` catches them too; the command line catches :class:`HrcAspError` only,
and anything else is a bug that shows its traceback.
"""

from __future__ import annotations


class HrcAspError(Exception):
    """Base class of the library's errors: bad input, named with where it came from."""


class ProblemError(HrcAspError, ValueError):
    """An assembly problem (file or object) is malformed; the message says where and why."""


class ImportFormatError(ProblemError):
    """A file of another format (SALBP ``.IN2``/``.alb``, TSPLIB ``.sop``) that cannot be
    imported; the message names the file and the line."""


class ProblemWarning(UserWarning):
    """An assembly problem is valid but probably not what its author meant (a warning)."""


class InvalidActionError(HrcAspError, ValueError):
    """An action that is not a valid choice in the current state (or not an action at all)."""


class SolverLimitError(HrcAspError, ValueError):
    """A problem too large for the exact solver within its documented limits."""


class PolicyFileError(HrcAspError, ValueError):
    """A saved policy that cannot be loaded, or cannot act in the environment it is given."""


class ConfigurationError(HrcAspError, ValueError):
    """An argument, option or hyperparameter that is unknown or out of its range."""


class PluginError(HrcAspError, TypeError):
    """Registering a plug-in (human model, policy class) that is not the kind of class it must
    be; naming an unregistered or unfit one in a file or option is a ConfigurationError."""


class StudyError(HrcAspError, ValueError):
    """A results folder that cannot be resumed, read or reported as it is."""


class RecordingError(HrcAspError, ValueError):
    """A recording of play sessions that is malformed, or does not replay as recorded; the
    message names the file, the line and the field."""


__all__ = [
    "ConfigurationError",
    "HrcAspError",
    "ImportFormatError",
    "InvalidActionError",
    "PluginError",
    "PolicyFileError",
    "ProblemError",
    "ProblemWarning",
    "RecordingError",
    "SolverLimitError",
    "StudyError",
]
