"""The ``hrc-asp`` command line."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from hrc_asp.errors import ProblemError, SolverLimitError
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.problem.generator import MAX_PREFERENCES
from hrc_asp.problem.io import builtin_problems, load_problem, problem_to_toml, validate_file
from hrc_asp.problem.validation import MAX_TASKS, MAX_TOOL
from hrc_asp.seeding import MAX_SEED
from hrc_asp.solver.dp import solve
from hrc_asp.solver.limits import MAX_SOLVER_TASKS

EXIT_USAGE = 2  # bad input: a malformed problem file or wrong arguments (argparse uses 2 too)
ENVIRONMENT_FILE = "environment.json"  # beside a saved policy: the options of its environment
MAX_SEEDS = 10_000  # seeds in one --seeds list
SEED_HELP = f"random seed, 0 to {MAX_SEED} (default: 0)"


def _shown(text: str) -> str:
    """A piece of a command-line argument quoted for an error message (short, escaped)."""
    quoted = repr(text)
    return quoted if len(quoted) <= 40 else quoted[:37] + "..."


def _number(text: str) -> str:
    """An integer argument as typed, cut short if it is very long."""
    text = text.strip()
    return text if len(text) <= 40 else text[:37] + "..."


def _int_in(text: str, low: int, high: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {_shown(text)}") from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"expected {what}, got {_number(text)}")
    return value


def _bounded_int(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer from ``low`` to ``high`` (no upper bound if ``None``)."""
    if high is None:
        what = "a positive integer" if low == 1 else f"an integer >= {low}"
    else:
        what = f"an integer between {low} and {high}"

    def parse(text: str) -> int:
        return _int_in(text, low, sys.maxsize if high is None else high, what)

    parse.__name__ = "integer"  # argparse names the type in some messages
    return parse


_positive_int = _bounded_int(1)


def _seed(text: str) -> int:
    """A random seed: an integer from 0 to :data:`MAX_SEED`."""
    return _int_in(text, 0, MAX_SEED, f"a seed between 0 and {MAX_SEED}")


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def _cmd_validate(args: argparse.Namespace) -> int:
    problem, messages = validate_file(args.file)
    for message in messages:
        print(f"warning: {_one_line(message)}", file=sys.stderr)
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
    from hrc_asp.problem.generator import generate

    try:
        problem = generate(args.tasks, args.seed, n_tools=args.tools,
                           edge_probability=args.edge_probability,
                           correction_density=args.correction_density,
                           n_preferences=args.preferences)
    except ValueError as exc:  # the arguments are checked above; this is a last guard
        return _error(exc)
    text = problem_to_toml(problem)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_atomically(args.out, text)
    return 0


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _seeds(text: str) -> tuple[int, ...]:
    """``5`` means seeds 0..4; ``1,3,7``, ``2-6`` and ``1,4-6`` name seeds.

    At most :data:`MAX_SEEDS` seeds, each from 0 to :data:`MAX_SEED`; sizes are checked before
    any list is built.
    """
    usage = "a count (5), a list (1,3,7) or a range (2-6) of seeds"
    too_many = f"at most {MAX_SEEDS} seeds, got"
    if "," not in text and "-" not in text:
        try:
            count = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {usage}, got {_shown(text)}") from None
        if count < 1:
            raise argparse.ArgumentTypeError(f"expected {usage}: at least one seed, got {count}")
        if count > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"{too_many} {_number(text)}")
        return tuple(range(count))
    ranges: list[range] = []
    for part in text.split(","):
        low, dash, high = part.partition("-")
        if not low.strip() or (dash and not high.strip()):
            raise argparse.ArgumentTypeError(f"expected {usage}, got {_shown(part)}")
        first = _int_in(low, 0, MAX_SEED, f"{usage}, seeds between 0 and {MAX_SEED}, in "
                        f"{_shown(part)}")
        last = _int_in(high, 0, MAX_SEED, f"{usage}, seeds between 0 and {MAX_SEED}, in "
                       f"{_shown(part)}") if dash else first
        if last < first:
            raise argparse.ArgumentTypeError(f"the range {first}-{last} is empty (write "
                                             f"{last}-{first})")
        ranges.append(range(first, last + 1))
        if sum(map(len, ranges)) > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"{too_many} more in {_shown(text)}")
    return tuple(dict.fromkeys(seed for r in ranges for seed in r))


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from hrc_asp.experiments.report import write_report
    from hrc_asp.experiments.study import QUICK, StudyConfig, run_study

    base = QUICK if args.quick else StudyConfig()
    try:
        config = StudyConfig(
            algorithms=args.algorithms or base.algorithms,
            settings=args.settings or base.settings,
            seeds=args.seeds or base.seeds,
            episodes=args.episodes or base.episodes,
            problem=args.problem,
            observe_history=args.observe_history,
        )
    except ValueError as exc:
        return _error(exc)
    load_problem(config.problem)
    out = args.out or Path("runs") / ("quick" if args.quick else "study")
    trials = config.trials()
    print(f"{len(trials)} trials ({len(config.algorithms)} algorithms x {len(config.settings)} "
          f"settings x {len(config.seeds)} seeds x {config.episodes} episodes) -> "
          f"{terminal_safe(out)}")
    with tqdm(total=len(trials), unit="trial", dynamic_ncols=True) as bar:
        def done(trial, summary):
            bar.set_postfix_str(trial.name + ("" if summary else " (done before)"))
            bar.update(1)

        facts = run_study(config, out, jobs=args.jobs, on_done=done)
    report = write_report(out, config.problem)
    print(f"ran {facts['ran']} trials in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(report)}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import functools

    import torch
    from tqdm import tqdm

    from hrc_asp.experiments.study import _make_env
    from hrc_asp.policies import get_algorithm

    torch.set_num_threads(args.threads)
    problem = load_problem(args.problem)
    algorithm = get_algorithm(args.algorithm)
    factory = functools.partial(_make_env, problem, args.stochastic, algorithm.invalid_action,
                                args.observe_history)
    with tqdm(total=args.episodes, unit="episode", dynamic_ncols=True) as bar:
        result = algorithm.load_trainer()(factory, args.seed, args.episodes,
                                          algorithm.hyperparameters(), bar)
    folder = result.policy.save(args.out)
    write_atomically(folder / "problem.toml", problem_to_toml(problem))
    write_atomically(folder / ENVIRONMENT_FILE,
                     json.dumps({"observe_history": args.observe_history}) + "\n")
    last = result.records[-100:]
    finished = [r.deterministic_time for r in last if r.finished]
    mean = sum(finished) / len(finished) if finished else float("nan")
    print(f"saved {args.algorithm} policy to {terminal_safe(folder)}; last {len(last)} "
          f"episodes: mean deterministic time {mean:.2f} t.u., "
          f"{sum(r.unwanted for r in last)} unwanted")
    return 0


def _cmd_sequence(args: argparse.Namespace) -> int:
    from hrc_asp.envs import AssemblySequenceEnv
    from hrc_asp.policies import load_policy, rollout

    folder = args.policy
    try:
        policy = load_policy(folder)
    except (ValueError, OSError) as exc:  # a broken or foreign folder is bad input
        return _error(exc, folder)
    problem = load_problem(args.problem or folder / "problem.toml")
    environment = folder / ENVIRONMENT_FILE
    try:
        options = json.loads(environment.read_text()) if environment.is_file() else {}
        history = bool(options.get("observe_history", False))
    except (ValueError, AttributeError):
        return _error(f"{environment}: not a JSON object of environment options")
    env = AssemblySequenceEnv(problem, invalid_action="penalize", observe_history=history)
    unfit = f"{folder}: the policy does not fit {problem.source}"
    saved = folder / "problem.toml"  # what 'train' saved: the problem the policy learned on
    if args.problem is not None and saved.is_file():
        trained = AssemblySequenceEnv(load_problem(saved), observe_history=history)
        for kind in ("observation", "action"):
            want, got = getattr(trained, f"{kind}_space"), getattr(env, f"{kind}_space")
            if want != got:
                return _error(f"{unfit}: it was trained with the {kind} space {want}, the "
                              f"problem has {got}")
    try:
        check = getattr(policy, "check_spaces", None)
        if check is not None:
            check(env.observation_space, env.action_space)
        info = rollout(policy, env, seed=0)
    except ValueError as exc:
        return _error(f"{unfit}: {_one_line(exc).removeprefix(f'{terminal_safe(folder)}: ')}")
    if not info["finished"]:
        print(f"the policy did not finish the assembly (did {info['sequence']})")
        return 1
    flag = " (unwanted)" if info["unwanted"] else ""
    if args.json:
        print(json.dumps({"time": info["deterministic_time"], "sequence": info["sequence"],
                          "unwanted": info["unwanted"]}))
    else:
        print(f"{info['deterministic_time']:g} t.u.: {' '.join(map(str, info['sequence']))}"
              f"{flag}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.report import write_report

    run_dir = args.run_dir
    if not (run_dir / "trials").is_dir():
        return _error(f"{run_dir}: no trials/ folder (not a study run)")
    if args.problem is not None:
        load_problem(args.problem)  # a bad --problem is named as such, before any reading
    try:
        report = write_report(run_dir, args.problem)
    except (ProblemError, SolverLimitError):
        raise
    except ValueError as exc:  # a log or study.json that is not what 'reproduce' writes
        return _error(exc, run_dir, what="not a readable study run")
    print(f"report: {terminal_safe(report)}")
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
    builtins = builtin_problems()
    problem_help = (f"a built-in problem ({', '.join(builtins)}) or a TOML file; a built-in "
                    f"name always means the built-in (write ./{builtins[0]} for a file of that "
                    "name)")
    history_help = ("also observe the last task and whether a preference rule is already broken "
                    "(not in the paper; makes the state Markov)")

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

    from hrc_asp.policies import ALGORITHMS, PAPER_ALGORITHMS

    algorithms = ", ".join(ALGORITHMS)
    rep = commands.add_parser(
        "reproduce", help="run the paper's study (or part of it) and write the report",
        description="Algorithms x settings x seeds x episodes, in parallel; finished trials "
                    "are kept, so an interrupted study resumes where it stopped. Default: "
                    f"{', '.join(PAPER_ALGORITHMS)} x deterministic, stochastic x 20 seeds x "
                    "10000 episodes.")
    rep.add_argument("--quick", action="store_true",
                     help="a small preset: 3 seeds x 1000 episodes")
    rep.add_argument("--algorithms", type=_names, default=None,
                     help=f"comma-separated, from: {algorithms}")
    rep.add_argument("--settings", type=_names, default=None,
                     help="comma-separated, from: deterministic, stochastic")
    rep.add_argument("--seeds", type=_seeds, default=None,
                     help=f"a count (20), a list (1,3,7) or a range (0-9); at most {MAX_SEEDS} "
                          f"seeds, each 0 to {MAX_SEED}")
    rep.add_argument("--episodes", type=_positive_int, default=None,
                     help="episodes per trial")
    rep.add_argument("--problem", default="airplane", help=problem_help)
    rep.add_argument("--out", type=Path, default=None,
                     help="run folder (default: runs/study, or runs/quick)")
    rep.add_argument("--observe-history", action="store_true", help=history_help)
    rep.add_argument("--jobs", type=_positive_int, default=None,
                     help="parallel workers (default: one per core)")
    rep.set_defaults(run=_cmd_reproduce)

    train = commands.add_parser("train", help="train one algorithm once and save the policy",
                                description="Train one algorithm with the study's "
                                            "hyperparameters and save the policy.")
    train.add_argument("algorithm", choices=list(ALGORITHMS), metavar="ALGORITHM",
                       help=f"one of: {algorithms}")
    train.add_argument("--problem", default="airplane", help=problem_help)
    train.add_argument("--stochastic", action="store_true", help="stochastic task times")
    train.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    train.add_argument("--episodes", type=_positive_int, default=10_000,
                       help="training episodes (default: 10000)")
    train.add_argument("--observe-history", action="store_true", help=history_help)
    train.add_argument("--threads", type=_positive_int, default=1,
                       help="torch threads (default: 1)")
    train.add_argument("--out", type=Path, required=True, help="folder for the saved policy")
    train.set_defaults(run=_cmd_train)

    seq = commands.add_parser("sequence", help="the assembly sequence of a saved policy",
                              description="Load a saved policy and print its (greedy) sequence.")
    seq.add_argument("policy", type=Path, help="folder written by 'hrc-asp train'")
    seq.add_argument("--problem", default=None,
                     help="problem to run it on (default: the one saved with the policy)")
    seq.add_argument("--json", action="store_true", help="print one JSON document")
    seq.set_defaults(run=_cmd_sequence)

    plot = commands.add_parser("plot", help="redraw a study's report and figures",
                               description="Rebuild report.md, summary.csv and figures/ from "
                                           "a run folder's saved trial logs.")
    plot.add_argument("run_dir", type=Path, help="a folder written by 'hrc-asp reproduce'")
    plot.add_argument("--problem", default=None, help="default: the one the study used")
    plot.set_defaults(run=_cmd_plot)
    from hrc_asp.cli.hrc_commands import add_hrc_commands

    add_hrc_commands(commands, problem_help)
    return parser


def _one_line(exc: BaseException | str) -> str:
    """A message as one terminal-safe line (whitespace folded, control characters escaped)."""
    return terminal_safe(" ".join(str(exc).split()))


def _error(exc: BaseException | str, where: Path | str | None = None, what: str = "") -> int:
    """Print ``hrc-asp: error: ...`` (one line, naming ``where`` if the message does not)."""
    message = _one_line(exc)
    if where is not None and terminal_safe(where) not in message:
        message = f"{terminal_safe(where)}: {what + ' (' + message + ')' if what else message}"
    print(f"hrc-asp: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: TextIO | None = None, line: str | None = None) -> None:
    """Print a warning as ``warning: message`` on one line, without Python's source line."""
    stream = sys.stderr if file is None else file
    with contextlib.suppress(OSError):  # a closed stream, as warnings itself tolerates
        stream.write(f"warning: {_one_line(str(message))}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hrc-asp``; return the exit status (0 ok, 1 no result, 2 bad input)."""
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        try:
            return args.run(args)
        except (ProblemError, SolverLimitError) as exc:
            return _error(exc)
        except OSError as exc:
            print(f"hrc-asp: error: {_one_line(exc)}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("hrc-asp: interrupted", file=sys.stderr)
            return 130


if __name__ == "__main__":
    sys.exit(main())
