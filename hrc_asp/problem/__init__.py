"""The problem layer: the model, its validation, TOML files, importers, generators, the
benchmark suite and static analysis.

Nothing here knows of MDPs, environments or learners; every layer above builds on
:class:`AssemblyProblem`.
"""

from hrc_asp.errors import ProblemError, ProblemWarning
from hrc_asp.problem.analysis import has_wanted_sequence
from hrc_asp.problem.generator import generate
from hrc_asp.problem.hrc_data import derive_hrc
from hrc_asp.problem.hrc_overlay import read_overlay
from hrc_asp.problem.io import (
    builtin_problems,
    load_problem,
    parse_problem,
    problem_from_dict,
    problem_to_dict,
    problem_to_toml,
    validate_file,
)
from hrc_asp.problem.model import AssemblyProblem, PreferenceConstraints
from hrc_asp.problem.parts import (
    AdjacentRule,
    BeforeRule,
    Correction,
    PositionRule,
    PreferenceRule,
    RobotSpec,
    Task,
)
from hrc_asp.problem.suite import load_entry

__all__ = [
    "AdjacentRule",
    "AssemblyProblem",
    "BeforeRule",
    "Correction",
    "PositionRule",
    "PreferenceConstraints",
    "PreferenceRule",
    "ProblemError",
    "ProblemWarning",
    "RobotSpec",
    "Task",
    "builtin_problems",
    "derive_hrc",
    "generate",
    "has_wanted_sequence",
    "load_entry",
    "load_problem",
    "parse_problem",
    "problem_from_dict",
    "problem_to_dict",
    "problem_to_toml",
    "read_overlay",
    "validate_file",
]
