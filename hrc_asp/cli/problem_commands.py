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
    _memory_size,
    _positive_int,
    _probability,
    _seconds,
    _seed,
    add_command,
    add_human_arguments,
    add_team_rule_arguments,
    team_rule_options_given,
    team_rules,
    warn,
)
from hrc_asp.cli.progress import SearchBar, show_progress
from hrc_asp.errors import ConfigurationError, SolverLimitError
from hrc_asp.humans.registry import file_human
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.problem.generator import MAX_PREFERENCES, SetupSpec, generate, parse_setup_specs
from hrc_asp.problem.hrc_data import HRC_SUFFIX, derive_hrc
from hrc_asp.problem.io import load_problem, problem_to_toml, validate_file
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.product import generate_product
from hrc_asp.problem.summary import change_counts, describe_changes, setup_dicts, setup_lines
from hrc_asp.problem.validation import MAX_TASKS, MAX_TOOL
from hrc_asp.solver.best_response import BestResponse, solve_best_response
from hrc_asp.solver.cpsat import DEFAULT_DETERMINISTIC_LIMIT, DEFAULT_WORKERS
from hrc_asp.solver.dp import solve
from hrc_asp.solver.limits import DEFAULT_MEMORY_LIMIT, MAX_DP_TASKS, estimate_dp
from hrc_asp.solver.sampling import sample_stats
from hrc_asp.solver.select import METHODS, solve_reference
from hrc_asp.solver.team import TeamSolution, solve_team

#: Seconds of the team search when no --time-limit is given.
TEAM_TIME_LIMIT = 60.0


def _cmd_validate(args: argparse.Namespace) -> int:
    problem, messages = validate_file(args.file)
    file_human(problem)  # its [human] table, checked as every team command checks it
    for message in messages:
        warn(message)
    print(f"{terminal_safe(problem.source)}: valid ({problem.n_tasks} tasks, "
          f"{len(problem.corrections)} corrections, {len(problem.preferences)} preference rules)")
    if problem.setups:
        for line in setup_lines(problem):
            print(f"  setup {terminal_safe(line)}")
    return 0


def _print_setups(problem: AssemblyProblem) -> None:
    """The ``setups`` lines of ``stats`` (files with ``[[setups]]`` only)."""
    if problem.setups:
        for k, line in enumerate(setup_lines(problem)):
            print(f"{'setups' if k == 0 else '':<19}{terminal_safe(line)}")


def _cmd_stats_sampled(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    estimate = estimate_dp(problem, args.memory_limit) if problem.n_tasks <= MAX_DP_TASKS \
        else None
    if estimate is not None and estimate.fits:
        return _cmd_stats_exact(args, problem)
    s = sample_stats(problem, args.samples, args.seed)
    if args.json:
        print(json.dumps(_with_setups(s.stats_dict(), problem)))
        return 0
    print(f"problem            {terminal_safe(s.problem)} ({s.tasks} tasks)")
    _print_setups(problem)
    print(f"ESTIMATES from {s.samples} random sequences (seed {s.seed}); the exact DP does not "
          "fit")
    if s.sequences is None:
        print(f"sequences (est.)   10^{s.log10_sequences:.2f}")
    else:
        error = s.sequences_standard_error
        print(f"sequences (est.)   {s.sequences:.4g} +- "
              f"{'beyond a float' if error is None else format(error, '.2g')}")
    print(f"mean time (est.)   {s.mean_time:.4g} t.u.")
    print(f"sampled min/max    {s.sampled_min_time:g} / {s.sampled_max_time:g} t.u. "
          "(of the samples)")
    print(f"unwanted (est.)    {100 * s.unwanted_fraction:.2f} % of sequences")
    print("best wanted        see 'hrc-asp solve' (CP-SAT)")
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    if args.samples is not None:
        return _cmd_stats_sampled(args)
    return _cmd_stats_exact(args, load_problem(args.problem))


def _cmd_stats_exact(args: argparse.Namespace, problem: Any) -> int:
    try:
        solution = solve(problem, max_sequences=args.max_sequences,
                         memory_limit=args.memory_limit)
    except SolverLimitError as exc:
        raise SolverLimitError(f"{exc}; use --samples N for sampled estimates or a larger "
                               f"--memory-limit") from None
    if args.json:
        doc = _with_setups(solution.stats_dict(), problem)
        if problem.setups and solution.best_wanted_sequence is not None:
            doc["best_wanted_changes"] = change_counts(problem, solution.best_wanted_sequence)
        print(json.dumps(doc))
        return 0
    s = solution
    print(f"problem            {terminal_safe(s.problem)} ({s.tasks} tasks)")
    _print_setups(problem)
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
        if problem.setups:
            print(f"{'':<19}{terminal_safe(describe_changes(problem, s.best_wanted_sequence))}")
    return 0


def _with_setups(doc: dict[str, Any], problem: AssemblyProblem) -> dict[str, Any]:
    """``stats --json``'s document with ``setups`` (files with ``[[setups]]`` only)."""
    if problem.setups:
        doc["setups"] = setup_dicts(problem)
    return doc


def _team_json(result: TeamSolution, problem: AssemblyProblem) -> dict[str, object]:
    """The JSON answer of ``solve --team``: the search's, with a ``status`` as ``solve``'s
    (optimal, feasible, infeasible or unknown) and the joint ``actions`` as task ids, as the
    schedule and every other answer give tasks (``null``: the agent waits)."""
    doc = result.to_dict()
    if result.makespan is not None:
        doc["status"] = "optimal" if result.optimal else "feasible"
    else:  # proven that no wanted assembly exists, or stopped before finding one
        doc["status"] = "infeasible" if result.optimal else "unknown"
    ids = problem.task_ids
    doc["actions"] = None if result.actions is None else [
        {agent: ids[action] if action < len(ids) else None for agent, action in joint.items()}
        for joint in result.actions]
    return doc


def _robot_only_json(result: BestResponse, problem: AssemblyProblem) -> dict[str, object]:
    """The JSON answer of ``solve --team --robot-only``: the search's, with a ``status``
    (optimal or feasible) and each episode's robot actions as task ids (``null``: WAIT)."""
    doc = result.to_dict()
    doc["status"] = "optimal" if result.optimal else "feasible"
    ids = problem.task_ids
    doc["actions"] = [[ids[a] if a < len(ids) else None for a in episode]
                      for episode in result.actions]
    return doc


def _cmd_solve_robot_only(args: argparse.Namespace, problem: AssemblyProblem,
                          time_limit: float) -> int:
    result = solve_best_response(problem, args.human_model, dict(args.human_option or []),
                                 rules=team_rules(args), time_limit=time_limit, seed=args.seed,
                                 samples=args.samples)
    if args.json:
        print(json.dumps(_robot_only_json(result, problem)))
        return 0
    if result.optimal:
        proven = "optimal" if result.samples is None else \
            f"optimal for {result.samples} sampled episodes"
    else:
        proven = f"not proven optimal, >= {result.lower_bound:g}" + (
            "" if result.unwanted_lower_bound == result.unwanted else
            f" with {result.unwanted_lower_bound} unwanted")
    what = "makespan" if result.samples is None else "mean makespan"
    print(f"best response beside {terminal_safe(result.human_model)}: {what} "
          f"{result.makespan:g} t.u., {result.unwanted} unwanted ({proven}; peak fatigue "
          f"{result.peak_fatigue:.3f}; {result.nodes} nodes, {result.wall_time_s:.2f} s)")
    ids = problem.task_ids
    for k, episode in enumerate(result.actions):
        label = "robot" if result.samples is None else \
            f"sample {k} (seed {result.sample_seeds[k]})"
        print(f"{label}: " + " ".join("WAIT" if a >= len(ids) else str(ids[a])
                                      for a in episode))
    if result.samples is None:
        for agent, works in result.schedule.items():
            print(f"{agent}: " + ", ".join(f"{tid} [{start:g}, {end:g}]"
                                           for tid, start, end in works))
    return 0


def _cmd_solve_team(args: argparse.Namespace) -> int:
    if args.method == "dp" or args.workers != DEFAULT_WORKERS:
        raise ConfigurationError("--method dp and --workers do not apply to --team (its search "
                                 "is auto or cp-sat)")
    if args.samples is not None and not args.robot_only:
        raise ConfigurationError("--samples applies to --team --robot-only only")
    if args.robot_only and args.method != "auto":
        raise ConfigurationError("--method applies to --team without --robot-only only (the "
                                 "best response is a branch-and-bound over the robot's moves)")
    problem = load_problem(args.problem)
    time_limit = TEAM_TIME_LIMIT if args.time_limit is None else args.time_limit
    if args.robot_only:
        return _cmd_solve_robot_only(args, problem, time_limit)
    result = solve_team(problem, args.human_model, dict(args.human_option or []),
                        rules=team_rules(args), time_limit=time_limit, seed=args.seed,
                        method="cpsat" if args.method == "cp-sat" else "auto")
    if args.json:
        print(json.dumps(_team_json(result, problem)))
        return 0 if result.makespan is not None else 1
    if result.makespan is None:
        print("no wanted team assembly found" + ("" if result.optimal else
              f" within {time_limit:g} s"))
        return 1
    proven = "optimal" if result.optimal else f"not proven optimal, >= {result.lower_bound:g}"
    print(f"{result.makespan:g} t.u. ({proven}; peak fatigue {result.peak_fatigue:.3f}; "
          f"{result.nodes} nodes, {result.wall_time_s:.2f} s)")
    for agent, works in (result.schedule or {}).items():
        print(f"{agent}: " + ", ".join(f"{tid} [{start:g}, {end:g}]" for tid, start, end in works))
    return 0


def _cmd_solve(args: argparse.Namespace) -> int:
    if args.team:
        return _cmd_solve_team(args)
    if args.samples is not None:
        raise ConfigurationError("--samples applies to --team --robot-only only")
    if args.robot_only:
        raise ConfigurationError("--robot-only applies to --team only")
    given = [option for option, value in (("--human-model", args.human_model is not None),
                                          ("--human-option", args.human_option)) if value]
    given += team_rule_options_given(args)
    if given:
        verb = "apply" if len(given) > 1 else "applies"
        raise ConfigurationError(f"{', '.join(given)} {verb} to --team only")
    problem = load_problem(args.problem)
    bar = SearchBar() if show_progress(args.progress) else None
    try:
        result = solve_reference(problem, method=args.method, time_limit=args.time_limit,
                                 memory_limit=args.memory_limit, num_workers=args.workers,
                                 seed=args.seed, deterministic_limit=args.work, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if not result.reproducible:
        warn("a wall-clock --time-limit or --workers 0 was set: a search it stops may give "
             "another answer on another run")
    if args.json:  # exit 1 as below when nothing was found; the status says why
        print(json.dumps(result.solve_dict()))
        return 0 if result.sequence is not None else 1
    limits = f"work {args.work:g}" + ("" if args.time_limit is None
                                        else f", {args.time_limit:g} s")
    if result.status == "unknown":
        print(f"no sequence found within the limits ({limits}); raise --work")
        return 1
    if result.sequence is None:
        print("no wanted sequence: every feasible sequence breaks a preference rule")
        return 1
    print(f"{result.time:g} t.u.: {' '.join(map(str, result.sequence))}")
    if not result.optimal:
        print(f"not proven optimal ({result.method}, {limits}): the best wanted "
              f"time is at least {result.lower_bound:g} t.u. (gap {100 * result.gap:.2f} %)")
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    # The arguments are checked by their types; a refusal by the generator is left to main.
    # Options left out take the chosen generator's defaults.
    if args.structure == "product":
        if args.edge_probability is not None:
            raise ConfigurationError("--edge-probability applies to --structure random only "
                                     "(a product's precedence is its in-tree)")
        make, given = generate_product, {"n_subassemblies": args.subassemblies}
    else:
        if args.subassemblies is not None:
            raise ConfigurationError("--subassemblies applies to --structure product only")
        make, given = generate, {"edge_probability": args.edge_probability}
    given.update(n_tools=args.tools, correction_density=args.correction_density,
                 setups=args.setups)
    options = {key: value for key, value in given.items() if value is not None}
    problem = make(args.tasks, args.seed, n_preferences=args.preferences, **options)
    if args.hrc:
        problem = derive_hrc(problem, problem.name + HRC_SUFFIX)
    text = problem_to_toml(problem)
    if args.out is None:
        sys.stdout.write(text)
    else:
        write_atomically(args.out, text)
    return 0


def _setup_specs(text: str) -> tuple[SetupSpec, ...]:
    """An argparse type: ``generate --setups``'s attributes."""
    try:
        return parse_setup_specs(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_problem_commands(commands: Any, problem_help: str) -> None:
    """Add ``validate``, ``stats``, ``solve`` and ``generate`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    def problem_arguments(parser: argparse.ArgumentParser, memory_help: str) -> None:
        parser.add_argument("problem", help=problem_help)
        parser.add_argument("--json", action="store_true", help="print one JSON document")
        parser.add_argument("--memory-limit", type=_memory_size, default=DEFAULT_MEMORY_LIMIT,
                            help=memory_help)

    validate = add_command(commands, "validate", _cmd_validate, help="check a problem file",
                           description="Check a problem file, its [human] table as the "
                                       "team commands read it; exit 2 if it is invalid.")
    validate.add_argument("file", help="the TOML problem file")

    stats = add_command(
        commands, "stats", _cmd_stats, help="exact statistics of all sequences",
        description="Count all feasible sequences and give their min/mean/max time, the optimal "
                    "sequences, the unwanted fraction and the best wanted sequence "
                    "(deterministic times, exact dynamic programming).")
    problem_arguments(stats, "memory budget of the exact DP, e.g. 512MiB or 4GiB, estimated "
                             "before it runs; over it, stats refuses (default: 2GiB)")
    stats.add_argument("--max-sequences", type=_positive_int, default=100,
                       help="list at most this many optimal sequences (default: 100)")
    stats.add_argument("--samples", type=_positive_int, default=None,
                       help="when the exact DP does not fit: estimates from this many random "
                            "sequences (Knuth's estimator of the count), labelled as such")
    stats.add_argument("--seed", type=_seed, default=0, help="seed of --samples (default: 0)")

    solve_cmd = add_command(
        commands, "solve", _cmd_solve, help="the best wanted sequence",
        description=f"The fastest sequence that breaks no preference rule, for any problem the "
                    f"validator accepts (up to {MAX_TASKS} tasks): by the exact DP when the "
                    f"problem has at most {MAX_DP_TASKS} tasks and its memory estimate fits "
                    f"--memory-limit, otherwise by a bounded search (a heuristic sequence, "
                    f"then CP-SAT from it) that proves a lower bound (optimal when it meets "
                    f"the time). The search stops on its deterministic work budget (--work), so "
                    f"the same command gives the same answer; a wall-clock --time-limit stops "
                    f"it earlier, and the answer may then vary. The JSON answer holds time, "
                    f"sequence, optimal, lower_bound, method, status, gap, wanted_sequences "
                    f"(null from the search), deterministic_limit, time_limit, workers, "
                    f"reproducible and wall_time. Tasks are given by their ids, as in the "
                    f"problem file. Exit status 1 (the JSON still printed) when no wanted "
                    f"sequence or schedule was found.")
    problem_arguments(solve_cmd, "memory budget of the DP (estimated before it runs) and of "
                                 "CP-SAT, e.g. 512MiB or 4GiB (default: 2GiB)")
    solve_cmd.add_argument("--method", choices=METHODS, default="auto",
                           help=f"auto (default): DP if it takes the problem (at most "
                                f"{MAX_DP_TASKS} tasks) within the memory limit, else the "
                                f"bounded search (cp-sat)")
    solve_cmd.add_argument("--work", type=_seconds, default=DEFAULT_DETERMINISTIC_LIMIT,
                           help=f"the search's budget in CP-SAT's deterministic time (about a "
                                f"second of one core's work; reproducible) (default: "
                                f"{DEFAULT_DETERMINISTIC_LIMIT:g})")
    solve_cmd.add_argument("--time-limit", type=_seconds, default=None,
                           help="also stop the search after this many wall-clock seconds (the "
                                "answer may then vary from run to run); with --team, its "
                                "search's limit (default: none; 60 with --team)")
    solve_cmd.add_argument("--workers", type=_bounded_int(0, 1024), default=DEFAULT_WORKERS,
                           help=f"CP-SAT's workers, interleaved in fixed batches so the answer "
                                f"does not depend on the machine (default: {DEFAULT_WORKERS}; "
                                f"0: every core, not reproducible)")
    solve_cmd.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                           help="draw the search's progress on stderr (default: only when "
                                "stderr is a terminal)")
    solve_cmd.add_argument("--seed", type=_seed, default=0, help="CP-SAT's random seed; with "
                           "--team, the human model's (default: 0)")
    solve_cmd.add_argument("--team", action="store_true",
                           help="the best robot-and-human schedule under the team dynamics "
                                "(deterministic times; within --time-limit: the exact branch-"
                                "and-bound, beyond 12 tasks with CP-SAT's bound and replayed "
                                "schedules, --method cp-sat: those alone). "
                                "The JSON answer holds makespan, schedule (each agent's [task "
                                "id, start, end]), optimal, lower_bound, unwanted, "
                                "peak_fatigue, nodes, wall_time_s, human_model, actions (the "
                                "joint decisions that replay it, as task ids; null: the agent "
                                "waits) and status (optimal, feasible, infeasible or unknown)")
    solve_cmd.add_argument("--robot-only", action="store_true",
                           help="with --team: the robot's best response beside the human "
                                "model as it is (it chooses by its own rule, seeing the "
                                "robot's action, as in RobotAssist-v0); the JSON answer holds "
                                "makespan (the mean over the episodes), unwanted (their "
                                "count), samples, optimal, lower_bound, unwanted_lower_bound, "
                                "makespans, actions (per episode the robot's RobotAssist-v0 "
                                "actions as task ids; null: WAIT), sample_seeds, schedule and "
                                "status")
    solve_cmd.add_argument("--samples", type=_positive_int, default=None,
                           help="with --team --robot-only, required beside a stochastic human "
                                "(Boltzmann, randomized, adaptive): the best robot policy "
                                "acting on what it observes over this many sampled episodes "
                                "(their seeds drawn from --seed)")
    add_human_arguments(solve_cmd, scope="with --team: ")
    add_team_rule_arguments(solve_cmd, stochastic=False, scope="with --team: ")

    gen = add_command(
        commands, "generate", _cmd_generate, help="a random problem as TOML",
        description="Print a random, valid problem file; the same seed gives the same file. "
                    "--structure random: a random precedence DAG; --structure product: "
                    "sub-assemblies as in-trees joined into one final assembly task, as a "
                    "bill of materials gives.")
    gen.add_argument("--tasks", type=_bounded_int(1, MAX_TASKS), required=True,
                     help=f"number of tasks (1 to {MAX_TASKS}; 'solve' takes every size, "
                          f"exactly by the DP up to {MAX_DP_TASKS}; 'stats' is exact up to "
                          f"{MAX_DP_TASKS}, with --samples beyond)")
    gen.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    gen.add_argument("--structure", choices=["random", "product"], default="random",
                     help="the precedence graph: a random DAG or a product's in-tree "
                          "(default: random)")
    gen.add_argument("--subassemblies", type=_bounded_int(0, MAX_TASKS - 1), default=None,
                     help="product: sub-assemblies under the final assembly, 1 to tasks - 1 "
                          "(default: about sqrt(tasks) / 1.5)")
    gen.add_argument("--tools", type=_bounded_int(1, MAX_TOOL), default=None,
                     help=f"number of tools, 1 to {MAX_TOOL} (default: tasks // 3, between 1 "
                          "and 4)")
    gen.add_argument("--edge-probability", type=_probability, default=None,
                     help="random: chance of each precedence edge (default: 0.2)")
    gen.add_argument("--correction-density", type=_probability, default=None,
                     help="chance of each time correction between tasks whose order is free "
                          "(default: 0.15; product: 0.4 inside a sub-assembly, a twentieth "
                          "of it across)")
    gen.add_argument("--preferences", type=_bounded_int(0, MAX_PREFERENCES), default=2,
                     help=f"number of preference rules to try, 0 to {MAX_PREFERENCES} "
                          "(default: 2)")
    gen.add_argument("--setups", type=_setup_specs, default=None,
                     help="setup attributes beside the tool, comma-separated "
                          "NAME[:COUNT[:CHANGE_TIME]] (COUNT 6 and CHANGE_TIME 1 when left "
                          "out; 'direction' of up to 6 values takes +x -x +y -y +z -z, other "
                          "names the values 1..COUNT); each task's value is drawn with the "
                          "seed, after everything else (default: none)")
    gen.add_argument("--hrc", action="store_true",
                     help="add HRC data derived from the problem's name (which tasks the "
                          "robot can do, its times and tool change time, ergonomic loads, "
                          "the fatigued human; hrc_asp.problem.hrc_data), as NAME+hrc gives")
    gen.add_argument("--out", type=Path, default=None, help="write here instead of stdout")
