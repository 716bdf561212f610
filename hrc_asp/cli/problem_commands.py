"""The problem commands of ``hrc-asp``: ``validate``, ``stats``, ``solve`` and ``generate``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import (
    SEED_HELP,
    _bounded_int,
    _positive_int,
    _probability,
    _seed,
    warn,
)
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.problem.generator import MAX_PREFERENCES, generate
from hrc_asp.problem.io import load_problem, problem_to_toml, validate_file
from hrc_asp.problem.validation import MAX_TASKS, MAX_TOOL
from hrc_asp.solver.dp import solve
from hrc_asp.solver.limits import MAX_SOLVER_TASKS


def _cmd_validate(args: argparse.Namespace) -> int:
    problem, messages = validate_file(args.file)
    for message in messages:
        warn(message)
    print(f"{terminal_safe(problem.source)}: valid ({problem.n_tasks} tasks, "
          f"{len(problem.corrections)} corrections, {len(problem.preferences)} preference rules)")
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    solution = solve(load_problem(args.problem), max_sequences=args.max_sequences)
    if args.json:
        print(json.dumps(solution.stats_dict()))
        return 0
    s = solution
    print(f"problem            {terminal_safe(s.problem)} ({s.tasks} tasks)")
    print(f"sequences          {s.sequences}")
    print(f"time min/mean/max  {s.min_time:g} / {s.mean_time:.4g} / {s.max_time:g} t.u.")
    print(f"optimal            {s.optimal_time:g} t.u. by {s.optimal_count} sequence(s)")
    for seq in s.optimal_sequences:
        print(f"                   {' '.join(map(str, seq))}")
    if s.optimal_count > len(s.optimal_sequences):
        print(f"                   ... ({s.optimal_count - len(s.optimal_sequences)} more)")
    print(f"unwanted           {100 * s.unwanted_fraction:.2f} % of sequences")
    if s.best_wanted_sequence is None:
        print("best wanted        none: every sequence is unwanted")
    else:
        print(f"best wanted        {s.best_wanted_time:g} t.u.: "
              f"{' '.join(map(str, s.best_wanted_sequence))}")
    return 0


def _cmd_solve(args: argparse.Namespace) -> int:
    solution = solve(load_problem(args.problem), max_sequences=1)
    if args.json:
        print(json.dumps(solution.solve_dict()))
    elif solution.best_wanted_sequence is None:
        print("no wanted sequence: every feasible sequence breaks a preference rule")
        return 1
    else:
        print(f"{solution.best_wanted_time:g} t.u.: "
              f"{' '.join(map(str, solution.best_wanted_sequence))}")
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    # The arguments are checked by their types; a refusal by the generator is left to main.
    problem = generate(args.tasks, args.seed, n_tools=args.tools,
                       edge_probability=args.edge_probability,
                       correction_density=args.correction_density,
                       n_preferences=args.preferences)
    text = problem_to_toml(problem)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_atomically(args.out, text)
    return 0


def add_problem_commands(commands: Any, problem_help: str) -> None:
    """Add ``validate``, ``stats``, ``solve`` and ``generate`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    validate = commands.add_parser("validate", help="check a problem file",
                                   description="Check a problem file; exit 2 if it is invalid.")
    validate.add_argument("file", help="the TOML problem file")
    validate.set_defaults(run=_cmd_validate)

    stats = commands.add_parser(
        "stats", help="exact statistics of all sequences",
        description="Count all feasible sequences and give their min/mean/max time, the optimal "
                    "sequences, the unwanted fraction and the best wanted sequence "
                    "(deterministic times, exact dynamic programming).")
    stats.add_argument("problem", help=problem_help)
    stats.add_argument("--json", action="store_true", help="print one JSON document")
    stats.add_argument("--max-sequences", type=_positive_int, default=100,
                       help="list at most this many optimal sequences (default: 100)")
    stats.set_defaults(run=_cmd_stats)

    solve_cmd = commands.add_parser(
        "solve", help="the best wanted sequence",
        description="The fastest sequence that breaks no preference rule (exact).")
    solve_cmd.add_argument("problem", help=problem_help)
    solve_cmd.add_argument("--json", action="store_true", help="print one JSON document")
    solve_cmd.set_defaults(run=_cmd_solve)

    gen = commands.add_parser(
        "generate", help="a random problem as TOML",
        description="Print a random, valid problem file; the same seed gives the same file.")
    gen.add_argument("--tasks", type=_bounded_int(1, MAX_TASKS), required=True,
                     help=f"number of tasks (1 to {MAX_TASKS}; 'stats' and 'solve' take up to "
                          f"{MAX_SOLVER_TASKS})")
    gen.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    gen.add_argument("--tools", type=_bounded_int(1, MAX_TOOL), default=None,
                     help=f"number of tools, 1 to {MAX_TOOL} (default: tasks // 3, between 1 "
                          "and 4)")
    gen.add_argument("--edge-probability", type=_probability, default=0.2,
                     help="chance of each precedence edge (default: 0.2)")
    gen.add_argument("--correction-density", type=_probability, default=0.15,
                     help="chance of each time correction (default: 0.15)")
    gen.add_argument("--preferences", type=_bounded_int(0, MAX_PREFERENCES), default=2,
                     help=f"number of preference rules to try, 0 to {MAX_PREFERENCES} "
                          "(default: 2)")
    gen.add_argument("--out", type=Path, default=None, help="write here instead of stdout")
    gen.set_defaults(run=_cmd_generate)
