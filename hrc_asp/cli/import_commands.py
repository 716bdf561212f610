"""The ``import`` and ``export`` commands of ``hrc-asp``: a SALBP or TSPLIB SOP file, or any
named problem, as a problem file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import add_command
from hrc_asp.errors import ConfigurationError
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.problem.importers import FORMATS, import_problem
from hrc_asp.problem.importers.common import order_strength
from hrc_asp.problem.io import load_problem, parse_problem, problem_to_toml


def _write_problem(problem: Any, out: Path, force: bool) -> None:
    """Write ``problem``'s file to ``out`` (refused if it exists, unless ``force``)."""
    if out.exists() and not force:
        raise ConfigurationError(f"{out}: exists already; give --force to replace it")
    if out.exists() and not out.is_file():
        raise ConfigurationError(f"{out}: not a regular file")
    text = problem_to_toml(problem)
    parse_problem(text.encode("utf-8"), source=str(out))  # what is written reads back
    write_atomically(out, text)


def _cmd_import(args: argparse.Namespace) -> int:
    out: Path = args.out
    problem = import_problem(args.file, args.format)
    _write_problem(problem, out, args.force)
    arcs = sum(len(task.after) for task in problem.tasks)
    strength = order_strength(problem.prerequisite_masks)
    print(f"{terminal_safe(args.file)}: {problem.n_tasks} tasks, {arcs} precedence arcs, order "
          f"strength {100 * strength:.2f} % -> {terminal_safe(out)}")
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    _write_problem(problem, args.out, args.force)
    print(f"{terminal_safe(args.problem)}: {problem.n_tasks} tasks -> {terminal_safe(args.out)}")
    return 0


def add_import_command(commands: Any, problem_help: str) -> None:
    """Add ``import`` and ``export`` to the ``hrc-asp`` parser (``commands``: what
    ``add_subparsers`` returned; ``problem_help``: the help text of a problem argument)."""
    parser = add_command(
        commands, "import", _cmd_import, help="a SALBP or TSPLIB SOP file as a problem file",
        description="Write the problem file of a published benchmark file: a SALBP precedence "
                    "graph (Scholl's .IN2, SALBPGen's .alb) or a TSPLIB sequential ordering "
                    "problem (.sop). The problem keeps the file's task numbers, precedence, "
                    "times and costs, and names its source in the description. Malformed input "
                    "is refused in one line naming the file and line (exit 2); nothing is "
                    "written then.")
    parser.add_argument("file", help="the file to import (.IN2, .alb or .sop)")
    parser.add_argument("-o", "--out", type=Path, required=True, metavar="OUT.toml",
                        help="the problem file to write")
    parser.add_argument("--format", choices=sorted(set(FORMATS.values())), default=None,
                        help="the file's format (default: from its extension)")
    parser.add_argument("--force", action="store_true", help="replace OUT if it exists")
    export = add_command(
        commands, "export", _cmd_export, help="any problem as a full problem file",
        description="Write the full problem file of any problem a command takes: a built-in, a "
                    "suite entry with what was derived for it, NAME+hrc with its derived HRC "
                    "data (robot capability and times, ergonomic loads), an overlay. A lab "
                    "can start from the file and replace derived numbers by measured ones.")
    export.add_argument("problem", help=problem_help)
    export.add_argument("-o", "--out", type=Path, required=True, metavar="OUT.toml",
                        help="the problem file to write")
    export.add_argument("--force", action="store_true", help="replace OUT if it exists")
