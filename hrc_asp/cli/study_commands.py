"""The study commands of ``hrc-asp``: ``reproduce``, ``train``, ``sequence`` and ``plot``."""

from __future__ import annotations

import argparse
import contextlib
import json
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hrc_asp.cli.common import (
    EPISODES_FILE,
    _names,
    _positive_int,
    add_command,
    add_hyperparameter_arguments,
    add_run_arguments,
    add_seeds_argument,
    add_tensorboard_argument,
    add_training_arguments,
    check_backend_arguments,
    check_tensorboard,
    error,
    hyperparameter_overrides,
    limit_threads,
)
from hrc_asp.errors import HrcAspError, ProblemError, SolverLimitError
from hrc_asp.experiments.evaluation import (
    ENVIRONMENT_FILE,
    PROBLEM_FILE,
    evaluate_single_agent,
    load_single_agent,
)
from hrc_asp.experiments.paper import (
    QUICK,
    StudyConfig,
    Trial,
    check_telemetry_backend,
    reference_solution,
    run_study,
)
from hrc_asp.experiments.scaling import RECORD as SCALING_RECORD
from hrc_asp.output import terminal_safe, write_atomically, write_csv
from hrc_asp.policies import (
    LOG_COLUMNS,
    PAPER_ALGORITHMS,
    get_learner,
    learner_entry,
    learner_names,
    log_rows,
)
from hrc_asp.policies import train as train_learner
from hrc_asp.policies.model_based.preferences import describe_rules
from hrc_asp.problem.io import load_problem, problem_to_toml

HISTORY_HELP = ("also observe the last task and whether a preference rule is already broken "
                "(not in the paper; makes the state Markov)")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.paper.report import write_report  # matplotlib, this command only

    check_tensorboard(args)
    if args.tensorboard is not None:
        check_telemetry_backend(args.backend, args.address)
    check_backend_arguments(args)
    base = QUICK if args.quick else StudyConfig()
    algorithms = args.algorithms or base.algorithms
    for name in algorithms:
        learner_entry(name)  # an unknown name is named as such, before its hyperparameters

    def check(given: dict[str, Any]) -> None:
        for name in algorithms:
            get_learner(name).merged_hyperparameters(given)

    config = StudyConfig(
        algorithms=algorithms,
        settings=args.settings or base.settings,
        seeds=args.seeds or base.seeds,
        episodes=args.episodes or base.episodes,
        problem=args.problem,
        observe_history=args.observe_history,
        hyperparameters=hyperparameter_overrides(args, check),
    )
    problem = load_problem(config.problem)
    out = args.out or Path("runs") / ("quick" if args.quick else "study")
    trials = config.trials()
    print(f"{len(trials)} trials ({len(config.algorithms)} algorithms x {len(config.settings)} "
          f"settings x {len(config.seeds)} seeds x {config.episodes} episodes) -> "
          f"{terminal_safe(out)}")
    with tqdm(total=len(trials), unit="trial", dynamic_ncols=True) as bar:
        def done(trial, summary):
            bar.set_postfix_str(trial.name + ("" if summary else " (done before)"))
            bar.update(1)

        # The exact solution, once: the study refuses a problem too large for it before any
        # training, and the report measures against it.
        reference = reference_solution(problem)
        facts = run_study(config, out, jobs=args.jobs, on_done=done, backend=args.backend,
                          address=args.address, tensorboard=args.tensorboard,
                          reference=reference)
    report = write_report(out, config.problem, reference)
    print(f"ran {facts['ran']} trials in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(report)}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from hrc_asp.policies.telemetry import Telemetry  # SB3, for the training commands only

    check_tensorboard(args)
    limit_threads(args.threads)
    problem = load_problem(args.problem)
    overrides = hyperparameter_overrides(
        args, get_learner(args.algorithm).merged_hyperparameters)
    setting = "stochastic" if args.stochastic else "deterministic"
    # The run's events go where a study trial of the same learner, setting and seed puts them.
    run = Trial(args.algorithm, setting, args.seed, args.episodes, str(args.problem),
                observe_history=args.observe_history,
                tensorboard=None if args.tensorboard is None else str(args.tensorboard))
    events = run.telemetry_folder()
    with contextlib.nullcontext() if events is None else Telemetry(events) as telemetry, \
            tqdm(total=args.episodes, unit="episode", dynamic_ncols=True) as bar:
        result = train_learner(args.algorithm, problem, episodes=args.episodes, seed=args.seed,
                               setting=setting,
                               env_kwargs={"observe_history": args.observe_history},
                               progress=bar, telemetry=telemetry, **overrides)
    folder = result.policy.save(args.out, trained_on={
        "algorithm": args.algorithm, "problem": problem.name, "setting": setting,
        "seed": args.seed, "episodes": args.episodes, "observe_history": args.observe_history,
        "hyperparameters": result.hyperparameters, "overrides": overrides})
    write_atomically(folder / PROBLEM_FILE, problem_to_toml(problem))
    write_atomically(folder / ENVIRONMENT_FILE,
                     json.dumps({"observe_history": args.observe_history}) + "\n")
    write_csv(folder / EPISODES_FILE, LOG_COLUMNS,
              log_rows(result.records, args.algorithm, setting, args.seed))
    last = result.records[-100:]
    finished = [r.deterministic_time for r in last if r.finished]
    mean = sum(finished) / len(finished) if finished else float("nan")
    print(f"saved {args.algorithm} policy to {terminal_safe(folder)}; last {len(last)} "
          f"episodes: mean deterministic time {mean:.2f} t.u., "
          f"{sum(r.unwanted for r in last)} unwanted")
    held = result.belief.get("rules")
    if held:
        print(f"unwanted as it believes: {describe_rules(held[:5])}")
    print(evaluate_single_agent(load_single_agent(folder), seed=args.seed).line())
    return 0


def _cmd_sequence(args: argparse.Namespace) -> int:
    folder = args.policy
    try:
        info = load_single_agent(folder, args.problem).rollout()
    except ProblemError:  # the problem file's fault, named by its own message
        raise
    except (HrcAspError, OSError) as exc:  # a broken or foreign folder is bad input
        return error(exc, folder)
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
    from hrc_asp.experiments.paper.report import write_report  # matplotlib, this command only

    run_dir = args.run_dir
    if (run_dir / SCALING_RECORD).is_file():
        return _plot_scaling(args)
    if not (run_dir / "trials").is_dir():
        return error(f"{run_dir}: no trials/ folder (not a study run, nor a scaling run)")
    if args.problem is not None:
        load_problem(args.problem)  # a bad --problem is named as such, before any reading
    try:
        report = write_report(run_dir, args.problem)
    except (ProblemError, SolverLimitError):  # the problem's fault, not the folder's
        raise
    except HrcAspError as exc:  # a log or study.json that is not what 'reproduce' writes
        return error(exc, run_dir, what="not a readable study run")
    print(f"report: {terminal_safe(report)}")
    return 0


def _plot_scaling(args: argparse.Namespace) -> int:
    """``plot`` on a folder written by ``hrc-asp scale``: its report over the trials done."""
    from hrc_asp.experiments.scaling.report import write_scaling_report  # matplotlib, here only

    if args.problem is not None:
        return error(f"{args.run_dir}: a scaling run records its own problems; --problem is "
                     "for a study run")
    try:
        report = write_scaling_report(args.run_dir)
    except HrcAspError as exc:
        return error(exc, args.run_dir, what="not a readable scaling run")
    print(f"report: {terminal_safe(report)}")
    return 0


def add_study_commands(commands: Any, problem_help: str) -> None:
    """Add ``reproduce``, ``train``, ``sequence`` and ``plot`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    single = learner_names("single")
    algorithms = ", ".join(single)
    rep = add_command(
        commands, "reproduce", _cmd_reproduce,
        help="run the paper's study (or part of it) and write the report",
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
    add_seeds_argument(rep, None, shown="20, or 3 with --quick")
    rep.add_argument("--episodes", type=_positive_int, default=None,
                     help="episodes per trial")
    rep.add_argument("--problem", default="airplane", help=problem_help)
    rep.add_argument("--out", type=Path, default=None,
                     help="run folder (default: runs/study, or runs/quick)")
    rep.add_argument("--observe-history", action="store_true", help=HISTORY_HELP)
    add_run_arguments(rep)
    add_hyperparameter_arguments(rep, "; for every algorithm of the study, each must know it")
    add_tensorboard_argument(rep, "ALGORITHM/SETTING/seedK, one run per trial")

    train = add_command(
        commands, "train", _cmd_train, help="train one algorithm once and save the policy",
        description="Train one algorithm with the study's hyperparameters and save the policy, "
                    f"with the run's episode log beside it ({EPISODES_FILE}).")
    train.add_argument("algorithm", choices=single, metavar="ALGORITHM",
                       help=f"one of: {algorithms}")
    train.add_argument("--problem", default="airplane", help=problem_help)
    train.add_argument("--stochastic", action="store_true", help="stochastic task times")
    train.add_argument("--episodes", type=_positive_int, default=10_000,
                       help="training episodes (default: 10000)")
    train.add_argument("--observe-history", action="store_true", help=HISTORY_HELP)
    add_training_arguments(train, "ALGORITHM/SETTING/seedK")

    seq = add_command(
        commands, "sequence", _cmd_sequence, help="the assembly sequence of a saved policy",
        description="Load a saved policy and print its (greedy) sequence.")
    seq.add_argument("policy", type=Path, help="folder written by 'hrc-asp train'")
    seq.add_argument("--problem", default=None,
                     help="problem to run it on (default: the one saved with the policy)")
    seq.add_argument("--json", action="store_true", help="print one JSON document")

    plot = add_command(
        commands, "plot", _cmd_plot, help="redraw a study's report and figures",
        description="Rebuild report.md, summary.csv and figures/ from a run folder's saved trial "
                    "logs (a scaling run's: report.md, scaling.csv, trials.csv and figures/, "
                    "over the trials done so far).")
    plot.add_argument("run_dir", type=Path,
                      help="a folder written by 'hrc-asp reproduce' or 'hrc-asp scale'")
    plot.add_argument("--problem", default=None, help="default: the one the study used")
