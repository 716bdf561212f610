"""The tuning command of ``hrc-asp``: ``tune``, a resumable Optuna search of one learner."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import (
    SEED_HELP,
    _positive_int,
    _seconds,
    _seed,
    add_command,
    add_seeds_argument,
    limit_threads,
)
from hrc_asp.output import terminal_safe
from hrc_asp.policies.search_space import tunable_names

SHOWN_APART = ("trial", "value", "final_time", "unwanted", "error")


def _shown_row(row: dict[str, Any]) -> str:
    values = ", ".join(f"{name} = {value:.4g}" if isinstance(value, float)
                       else f"{name} = {value}"
                       for name, value in row.items() if name not in SHOWN_APART)
    if row.get("error"):
        return f"training failed, scored worst ({terminal_safe(row['error'])}): {values}"
    return (f"gap {row['value']:.3f} t.u. (final time {row['final_time']:.3f}, unwanted "
            f"{row['unwanted']:.1f} a seed): {values}")


def _cmd_tune(args: argparse.Namespace) -> int:
    import optuna

    from hrc_asp.experiments.tuning import (  # optuna: this command only
        TuneConfig,
        run_tune,
        tunable_space,
    )

    limit_threads(1)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config = TuneConfig(args.algorithm, problem=args.problem, stochastic=args.stochastic,
                        episodes=args.episodes, seeds=args.seeds, trials=args.trials,
                        seed=args.seed, timeout=args.timeout)
    tunable_space(config.algorithm)  # a learner without a [search] table: one line, exit 2
    out = args.out or Path("runs") / "tune" / config.study_name
    print(f"study {config.study_name}: {config.trials} trials x {len(config.seeds)} seeds x "
          f"{config.episodes} episodes -> {terminal_safe(out)}", flush=True)

    def done(row: dict[str, Any]) -> None:
        print(f"trial {row['trial']}/{config.trials}: {_shown_row(row)}", flush=True)

    result = run_tune(config, out, on_trial=done)
    kept = result.complete - result.ran
    print(f"{result.complete} trials complete ({result.ran} run now"
          f"{f', {kept} kept from before' if kept else ''}) in "
          f"{result.wall_time_s:.1f} s; optimum {result.optimum:g} t.u.")
    if result.best is None:
        print("no trial complete")
        return 1
    print(f"best: trial {result.best['trial']}, {_shown_row(result.best)}")
    print(f"wrote {terminal_safe(out / 'best.toml')} and {terminal_safe(out / 'trials.csv')}")
    return 0


def add_tune_commands(commands: Any, problem_help: str) -> None:
    """Add ``tune`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    tune = add_command(
        commands, "tune", _cmd_tune,
        help="search one learner's hyperparameters (Optuna, resumable)",
        description="A TPE search over the [search] table of the learner's hyperparameter "
                    "file: each trial trains with its values over the learner's defaults, "
                    "once per seed, and scores the mean over seeds of the last 100 episodes' "
                    "deterministic time minus the exact optimum. The study is kept in "
                    "OUT/study.log, so a rerun of the same command resumes it (--trials is the "
                    "total); OUT/trials.csv lists the trials, OUT/best.toml holds the best "
                    "one's hyperparameters.")
    tunable = list(tunable_names())
    tune.add_argument("algorithm", choices=tunable, metavar="ALGO",
                      help=f"one of: {', '.join(tunable)} (the learners whose hyperparameter "
                           "file has a [search] table)")
    tune.add_argument("--problem", default="airplane", help=problem_help)
    tune.add_argument("--stochastic", action="store_true", help="stochastic task times")
    tune.add_argument("--episodes", type=_positive_int, default=10_000,
                      help="training episodes per seed of a trial (default: 10000)")
    add_seeds_argument(tune, (0, 1, 2), what="training seeds of every trial")
    tune.add_argument("--trials", type=_positive_int, default=20,
                      help="complete trials in all, earlier runs' included (default: 20)")
    tune.add_argument("--seed", type=_seed, default=0, help="the sampler's " + SEED_HELP)
    tune.add_argument("--out", type=Path, default=None,
                      help="run folder (default: runs/tune/ALGO-SETTING)")
    tune.add_argument("--timeout", type=_seconds, default=None, metavar="SECONDS",
                      help="start no trial after this many seconds of this run")
