"""The human-robot commands of ``hrc-asp``: ``train-hrc``, ``hrc-study`` and ``play``."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hrc_asp.cli.common import (
    MAX_SEED,
    MAX_SEEDS,
    SEED_HELP,
    _option,
    _positive_int,
    _seed,
    _seeds,
    add_backend_arguments,
    add_hyperparameter_arguments,
    add_team_rule_arguments,
    add_tensorboard_argument,
    check_backend_arguments,
    check_tensorboard,
    hyperparameter_overrides,
    limit_threads,
    team_rules,
)
from hrc_asp.cli.play import play
from hrc_asp.envs.hrc_assembly_v0 import parallel_env
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.cross_play import (
    CrossPlayConfig,
    HumanSpec,
    run_cross_play,
    write_cross_play_report,
)
from hrc_asp.experiments.hrc_study import HRCStudyConfig, run_hrc_study, write_hrc_report
from hrc_asp.humans import make_human
from hrc_asp.output import terminal_safe
from hrc_asp.policies.team.evaluate import robot_policy
from hrc_asp.problem.io import load_problem


def _human_args(args: argparse.Namespace) -> dict[str, Any]:
    """The human model's arguments of a command, checked by building the model once, and the
    team's rules."""
    options = dict(args.human_option or [])
    make_human(args.human_model, load_problem(args.problem), **options)  # fail early, clearly
    return {"human_model": args.human_model, "human_options": options,
            "rules": team_rules(args)}


def _cmd_train_hrc(args: argparse.Namespace) -> int:
    from hrc_asp.policies.base import merge_hyperparameters
    from hrc_asp.policies.team.ppo import PairPPO, RobotPPO  # torch and SB3
    from hrc_asp.policies.telemetry import Telemetry, run_folder

    check_tensorboard(args)
    kwargs = _human_args(args)
    learner_class = RobotPPO if args.mode == "robot" else PairPPO
    overrides = hyperparameter_overrides(
        args, lambda given: merge_hyperparameters(learner_class.name,
                                                  dict(learner_class.defaults), given))
    limit_threads(args.threads)
    learner = learner_class(args.problem, args.seed, env_kwargs=kwargs, **overrides)
    events = None if args.tensorboard is None else Telemetry(run_folder(
        args.tensorboard, f"ppo-{args.mode}", load_problem(args.problem).name, args.seed))
    with contextlib.nullcontext() if events is None else events as telemetry, \
            tqdm(total=args.steps, unit="step", dynamic_ncols=True) as bar:
        result = learner.learn(steps=args.steps, progress=bar, telemetry=telemetry)
    facts = {"problem": args.problem, "human_model": args.human_model,
             "human_options": kwargs["human_options"], **kwargs["rules"].as_dict(),
             **(result.policy.trained_on or {})}
    folder = result.policy.save(args.out, trained_on=facts)
    print(f"saved the {args.mode} policy to {terminal_safe(folder)}")
    return 0


def _cmd_hrc_study(args: argparse.Namespace) -> int:
    if args.cross_play:
        return _cmd_cross_play(args)
    if args.train_human or args.heldout_human:
        raise ConfigurationError("--train-human and --heldout-human are options of --cross-play")
    args.joint_steps = args.joint_steps or 100_000  # None: not given
    args.out = args.out or Path("runs") / "hrc-study"
    check_backend_arguments(args)
    kwargs = _human_args(args)
    config = HRCStudyConfig(problem=args.problem, seeds=args.seeds, robot_steps=args.robot_steps,
                            joint_steps=args.joint_steps, episodes=args.episodes, **kwargs)
    with tqdm(total=len(config.seeds), unit="seed", dynamic_ncols=True) as bar:
        facts = run_hrc_study(config, args.out, jobs=args.jobs,
                              on_done=lambda seed, record: bar.update(1),
                              backend=args.backend, address=args.address)
    report = write_hrc_report(args.out)
    print(f"ran {facts['ran']} seed(s) in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(report)}")
    return 0


def _human_spec(text: str) -> HumanSpec:
    """A ``--train-human``/``--heldout-human`` argument: MODEL or MODEL:KEY=VALUE,..."""
    try:
        return HumanSpec.parse(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_cross_play(args: argparse.Namespace) -> int:
    """``hrc-study --cross-play``: robots trained beside each human, evaluated beside all."""
    if args.joint_steps is not None:
        raise ConfigurationError("--joint-steps does not apply to --cross-play (it trains "
                                 "robots only, no pair)")
    if args.human_model is not None or args.human_option:
        raise ConfigurationError("--human-model and --human-option do not apply to "
                                 "--cross-play; name the humans with --train-human and "
                                 "--heldout-human")
    check_backend_arguments(args)
    given: dict[str, Any] = {key: value for key, value in (
        ("train_humans", tuple(args.train_human or ())),
        ("heldout_humans", tuple(args.heldout_human or ()))) if value}
    config = CrossPlayConfig(problem=args.problem, seeds=args.seeds,
                             robot_steps=args.robot_steps, episodes=args.episodes,
                             rules=team_rules(args), **given)
    out = args.out or Path("runs") / "cross-play"
    with tqdm(total=len(config.trials()), unit="trial", dynamic_ncols=True) as bar:
        facts = run_cross_play(config, out, jobs=args.jobs,
                               on_done=lambda trial, record: bar.update(1),
                               backend=args.backend, address=args.address)
    report = write_cross_play_report(out)
    print(f"ran {facts['ran']} trial(s) in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(report)}")
    return 0


def _cmd_hrc_compare(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.hrc_compare import write_hrc_comparison

    out = write_hrc_comparison(args.folders, args.out, args.label)
    print(f"compared {len(args.folders)} studies: {terminal_safe(out)}")
    return 0


def _cmd_play(args: argparse.Namespace) -> int:
    kwargs = _human_args(args)
    env = parallel_env(problem=args.problem, render_mode="ansi", invalid_action="raise",
                       **kwargs)
    robot = robot_policy(
        args.robot, env.problem, args.seed,
        observation_space=env.observation_space("robot")["observation"],
        action_space=env.action_space("robot"))
    summary = play(env, robot, seed=args.seed)
    return 0 if summary is not None else 1


def add_hrc_commands(commands: Any, problem_help: str) -> None:
    """Add ``train-hrc``, ``hrc-study`` and ``play`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    def human_arguments(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--problem", default="airplane", help=problem_help)
        parser.add_argument("--human-model", default=None, metavar="MODEL",
                            help="a registered human model (preference, fatigued, "
                                 "fatigued-fast, fatigued-slow, fatigued-slow-recovery, "
                                 "fatigued-fast-recovery, boltzmann, boltzmann-fatigued, "
                                 "adaptive, randomized, or an installed plug-in) or module:Class "
                                 "(default: the problem's [human] model)")
        parser.add_argument("--human-option", type=_option, action="append", metavar="KEY=VALUE",
                            help="a parameter of the human model (repeatable)")
        add_team_rule_arguments(parser)

    train = commands.add_parser(
        "train-hrc", help="train the robot (beside a simulated human) or a robot-human pair",
        description="robot: MaskablePPO on RobotAssist-v0, the human played by its model. "
                    "pair: one MaskablePPO policy shared by robot and human on the PettingZoo "
                    "environment, through SuperSuit.")
    train.add_argument("mode", choices=["robot", "pair"], help="what to train")
    human_arguments(train)
    train.add_argument("--steps", type=_positive_int, default=50_000,
                       help="environment steps (default: 50000)")
    train.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    train.add_argument("--threads", type=_positive_int, default=1,
                       help="torch and BLAS threads (default: 1)")
    train.add_argument("--out", type=Path, required=True, help="folder for the saved policy")
    add_hyperparameter_arguments(train)
    add_tensorboard_argument(train, "ppo-MODE/PROBLEM/seedK")
    train.set_defaults(run=_cmd_train_hrc)

    study = commands.add_parser(
        "hrc-study", help="compare human alone, random, greedy and trained robots, and a "
                          "trained pair",
        description="Train and evaluate the five teams over seeds; write report.md, "
                    "summary.csv and Gantt charts. An interrupted study resumes.")
    human_arguments(study)
    study.add_argument("--seeds", type=_seeds, default=(0, 1, 2, 3, 4),
                       help=f"a count (5), a list (1,3,7) or a range (2-6) of seeds; at "
                            f"most {MAX_SEEDS} seeds, each 0 to {MAX_SEED} (default: 5)")
    study.add_argument("--robot-steps", type=_positive_int, default=50_000,
                       help="training steps of the robot (default: 50000)")
    study.add_argument("--joint-steps", type=_positive_int, default=None,
                       help="training steps of the pair (default: 100000; not with "
                            "--cross-play)")
    study.add_argument("--episodes", type=_positive_int, default=20,
                       help="evaluation episodes per team and seed (default: 20)")
    study.add_argument("--out", type=Path, default=None,
                       help="run folder (default: runs/hrc-study, or runs/cross-play with "
                            "--cross-play)")
    study.add_argument("--jobs", type=_positive_int, default=None,
                       help="parallel workers (default: one per core)")
    study.add_argument("--cross-play", action="store_true",
                       help="instead: robots trained beside each --train-human, evaluated "
                            "beside every training and --heldout-human; writes matrix.csv "
                            "and report.md")
    study.add_argument("--train-human", type=_human_spec, action="append", metavar="SPEC",
                       help="with --cross-play: a human to train a robot beside, MODEL or "
                            "MODEL:KEY=VALUE,... (repeatable; default: fatigued, "
                            "fatigued-fast, fatigued-slow-recovery, boltzmann-fatigued and a "
                            "randomized fatigued population)")
    study.add_argument("--heldout-human", type=_human_spec, action="append", metavar="SPEC",
                       help="with --cross-play: a human only evaluated beside (repeatable; "
                            "default: fatigued-slow, fatigued-fast-recovery, adaptive when "
                            "registered, boltzmann-fatigued:beta=0.3)")
    add_backend_arguments(study)
    study.set_defaults(run=_cmd_hrc_study)

    compare = commands.add_parser(
        "hrc-compare", help="compare HRC studies side by side (e.g. fatigue penalty vs "
                            "constraint)",
        description="Read each study folder's hrc_study.json and summary.csv (same problem, "
                    "human model and number of seeds) and write one markdown table per team.")
    compare.add_argument("folders", type=Path, nargs="+", metavar="STUDY",
                         help="folders written by 'hrc-asp hrc-study' (two or more)")
    compare.add_argument("--label", action="append", metavar="NAME",
                         help="a name per folder, in order (repeatable; default: the "
                              "folders' names)")
    compare.add_argument("--out", type=Path, required=True, help="the markdown file to write")
    compare.set_defaults(run=_cmd_hrc_compare)

    play_cmd = commands.add_parser(
        "play", help="play the human beside a robot at the terminal",
        description="Choose the human's tasks by typing their ids; the Gantt chart shows the "
                    "schedule as it grows.")
    human_arguments(play_cmd)
    play_cmd.add_argument("--robot", default="greedy", metavar="ROBOT",
                          help="random, greedy, or a folder written by 'hrc-asp train-hrc' "
                               "(default: greedy)")
    play_cmd.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    play_cmd.set_defaults(run=_cmd_play)
