"""The ``hrc-asp`` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from hrc_asp.problem import ProblemError
from hrc_asp.problem_io import builtin_problems, load_problem, problem_to_toml, validate_file
from hrc_asp.solver import SolverLimitError, solve

EXIT_USAGE = 2  # bad input: a malformed problem file or wrong arguments (argparse uses 2 too)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _cmd_validate(args: argparse.Namespace) -> int:
    problem, warnings = validate_file(args.file)
    for message in warnings:
        print(f"warning: {message}", file=sys.stderr)
    print(f"{problem.source}: valid ({problem.n_tasks} tasks, {len(problem.corrections)} "
          f"corrections, {len(problem.preferences)} preference rules)")
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    solution = solve(load_problem(args.problem), max_sequences=args.max_sequences)
    if args.json:
        print(json.dumps(solution.stats_dict()))
        return 0
    s = solution
    print(f"problem            {s.problem} ({s.tasks} tasks)")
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
    from hrc_asp.generator import generate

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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hrc-asp`` (one sub-command per job)."""
    from hrc_asp import __version__

    parser = argparse.ArgumentParser(
        prog="hrc-asp",
        description="Assembly sequence planning with reinforcement learning and human-robot "
                    "collaboration.")
    parser.add_argument("--version", action="version", version=f"hrc-asp {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    problem_help = f"a built-in problem ({', '.join(builtin_problems())}) or a TOML file"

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
    gen.add_argument("--tasks", type=_positive_int, required=True, help="number of tasks")
    gen.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    gen.add_argument("--tools", type=_positive_int, default=None,
                     help="number of tools (default: tasks // 3, between 1 and 4)")
    gen.add_argument("--edge-probability", type=_probability, default=0.2,
                     help="chance of each precedence edge (default: 0.2)")
    gen.add_argument("--correction-density", type=_probability, default=0.15,
                     help="chance of each time correction (default: 0.15)")
    gen.add_argument("--preferences", type=int, default=2,
                     help="number of preference rules to try (default: 2)")
    gen.add_argument("--out", type=Path, default=None, help="write here instead of stdout")
    gen.set_defaults(run=_cmd_generate)
    return parser


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hrc-asp``; return the exit status (0 ok, 1 no result, 2 bad input)."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ProblemError, SolverLimitError) as exc:
        print(f"hrc-asp: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"hrc-asp: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hrc-asp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
