"""The human-robot commands of ``hrc-asp``: ``train-hrc``, ``hrc-study``, ``cross-play``,
``hrc-compare`` and ``play``."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hrc_asp.cli.common import (
    EPISODES_FILE,
    SEED_HELP,
    _positive_int,
    _seed,
    add_command,
    add_human_arguments,
    add_run_arguments,
    add_seeds_argument,
    add_team_rule_arguments,
    add_training_arguments,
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
from hrc_asp.experiments.evaluation import PROBLEM_FILE, evaluate_team_policy
from hrc_asp.experiments.teams import HRCStudyConfig, run_hrc_study, write_hrc_report
from hrc_asp.experiments.teams.run import team_optimum
from hrc_asp.humans import make_human
from hrc_asp.output import terminal_safe, write_atomically, write_csv
from hrc_asp.policies.team.evaluate import robot_policy
from hrc_asp.policies.team.records import TEAM_LOG_COLUMNS
from hrc_asp.problem.io import load_problem, problem_to_toml

#: Where ``play`` records its sessions unless ``--record`` says otherwise.
PLAY_RECORDS = Path("runs") / "play"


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
    write_csv(folder / EPISODES_FILE, TEAM_LOG_COLUMNS,
              [record.as_row() for record in result.records])
    write_atomically(folder / PROBLEM_FILE, problem_to_toml(load_problem(args.problem)))
    print(f"saved the {args.mode} policy to {terminal_safe(folder)} (its episode log: "
          f"{EPISODES_FILE})")
    print(evaluate_team_policy(folder, seed=args.seed).line())
    return 0


def _run_and_report(total: int, unit: str, run: Callable[..., dict[str, Any]],
                    report: Callable[[], Path]) -> int:
    """Run a study under a progress bar counting ``total`` of ``unit`` (``run(on_done=...)``),
    write its report and say what was done."""
    with tqdm(total=total, unit=unit, dynamic_ncols=True) as bar:
        facts = run(on_done=lambda trial, record: bar.update(1))
    written = report()
    print(f"ran {facts['ran']} {unit}(s) in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(written)}")
    return 0


def _cmd_hrc_study(args: argparse.Namespace) -> int:
    check_backend_arguments(args)
    kwargs = _human_args(args)
    config = HRCStudyConfig(problem=args.problem, seeds=args.seeds, robot_steps=args.robot_steps,
                            joint_steps=args.joint_steps, episodes=args.episodes, **kwargs)
    return _run_and_report(
        len(config.seeds), "seed",
        partial(run_hrc_study, config, args.out, jobs=args.jobs, backend=args.backend,
                address=args.address),
        partial(write_hrc_report, args.out))


def _human_spec(text: str) -> HumanSpec:
    """A ``--train-human``/``--heldout-human`` argument: MODEL or MODEL:KEY=VALUE,..."""
    try:
        return HumanSpec.parse(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_cross_play(args: argparse.Namespace) -> int:
    """``cross-play``: robots trained beside each human, evaluated beside all."""
    check_backend_arguments(args)
    given: dict[str, Any] = {key: value for key, value in (
        ("train_humans", tuple(args.train_human or ())),
        ("heldout_humans", tuple(args.heldout_human or ()))) if value}
    config = CrossPlayConfig(problem=args.problem, seeds=args.seeds,
                             robot_steps=args.robot_steps, episodes=args.episodes,
                             rules=team_rules(args), **given)
    return _run_and_report(
        len(config.trials()), "trial",
        partial(run_cross_play, config, args.out, jobs=args.jobs, backend=args.backend,
                address=args.address),
        partial(write_cross_play_report, args.out))


def _cmd_hrc_compare(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.teams.compare import write_hrc_comparison

    out = write_hrc_comparison(args.folders, args.out, args.label)
    print(f"compared {len(args.folders)} studies: {terminal_safe(out)}")
    return 0


def _record_path(seed: int) -> Path:
    """Where ``play`` records a session by default: a new file under :data:`PLAY_RECORDS`."""
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    path = PLAY_RECORDS / f"play-{stamp}-seed{seed}.jsonl"
    count = 1
    while path.exists():  # two sessions within a second
        count += 1
        path = PLAY_RECORDS / f"play-{stamp}-seed{seed}-{count}.jsonl"
    return path


def _cmd_play(args: argparse.Namespace) -> int:
    kwargs = _human_args(args)
    env = parallel_env(problem=args.problem, invalid_action="raise", **kwargs)
    robot = robot_policy(
        args.robot, env.problem, args.seed,
        observation_space=env.observation_space("robot")["observation"],
        action_space=env.action_space("robot"))
    optimum, note = team_optimum(env.problem, kwargs["human_model"], kwargs["human_options"],
                                 kwargs["rules"])
    setting = {"problem": str(args.problem), "human_model": args.human_model or env.human.name,
               "human_options": kwargs["human_options"], "robot": args.robot}
    summary = play(env, robot, seed=args.seed, record=args.record or _record_path(args.seed),
                   optimum=optimum, optimum_note=note, setting=setting)
    return 0 if summary is not None else 1


def add_hrc_commands(commands: Any, problem_help: str) -> None:
    """Add ``train-hrc``, ``hrc-study``, ``cross-play``, ``hrc-compare`` and ``play`` to the
    ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    def team_arguments(parser: argparse.ArgumentParser, human: bool = True) -> None:
        parser.add_argument("--problem", default="airplane", help=problem_help)
        if human:
            add_human_arguments(parser)
        add_team_rule_arguments(parser)

    def study_parser(name: str, summary: str, description: str, run: Callable[..., int],
                     human: bool, episodes: str) -> argparse.ArgumentParser:
        """A team study's command: the team's options, seeds, budgets, folder, workers."""
        parser = add_command(commands, name, run, help=summary,
                             description=description + " An interrupted study resumes.")
        team_arguments(parser, human)
        add_seeds_argument(parser, (0, 1, 2, 3, 4))
        parser.add_argument("--robot-steps", type=_positive_int, default=50_000,
                            help="training steps of the robot (default: 50000)")
        parser.add_argument("--episodes", type=_positive_int, default=20,
                            help=f"evaluation episodes per {episodes} (default: 20)")
        out = Path("runs") / name
        parser.add_argument("--out", type=Path, default=out, help=f"run folder (default: {out})")
        add_run_arguments(parser)
        return parser

    train = add_command(
        commands, "train-hrc", _cmd_train_hrc,
        help="train the robot (beside a simulated human) or a robot-human pair",
        description="robot: MaskablePPO on RobotAssist-v0, the human played by its model. "
                    "pair: one MaskablePPO policy shared by robot and human on the PettingZoo "
                    "environment, through SuperSuit. Writes the policy to OUT with the run's "
                    f"episode log beside it ({EPISODES_FILE}).")
    train.add_argument("mode", choices=["robot", "pair"], help="what to train")
    team_arguments(train)
    train.add_argument("--steps", type=_positive_int, default=50_000,
                       help="environment steps (default: 50000)")
    add_training_arguments(train, "ppo-MODE/PROBLEM/seedK")

    study = study_parser(
        "hrc-study", "compare human alone, random, greedy and trained robots, and a trained pair",
        "Train and evaluate the five teams over seeds; write report.md, summary.csv and Gantt "
        "charts.", _cmd_hrc_study, human=True, episodes="team and seed")
    study.add_argument("--joint-steps", type=_positive_int, default=100_000,
                       help="training steps of the pair (default: 100000)")

    cross = study_parser(
        "cross-play", "robots trained beside each of several humans, evaluated beside every one",
        "Per seed, train one robot beside each --train-human and evaluate it, and the greedy "
        "robot, beside every training and --heldout-human (never trained beside); write "
        "matrix.csv and report.md.", _cmd_cross_play, human=False,
        episodes="robot, human and seed")
    cross.add_argument("--train-human", type=_human_spec, action="append", metavar="SPEC",
                       help="a human to train a robot beside, MODEL or MODEL:KEY=VALUE,... "
                            "(repeatable; default: fatigued, fatigued-fast, "
                            "fatigued-slow-recovery, boltzmann-fatigued and a randomized "
                            "fatigued population)")
    cross.add_argument("--heldout-human", type=_human_spec, action="append", metavar="SPEC",
                       help="a human only evaluated beside (repeatable; default: "
                            "fatigued-slow, fatigued-fast-recovery, adaptive when registered, "
                            "boltzmann-fatigued:beta=0.3)")

    compare = add_command(
        commands, "hrc-compare", _cmd_hrc_compare,
        help="compare HRC studies side by side (e.g. fatigue penalty vs constraint)",
        description="Read each study folder's hrc_study.json and summary.csv (same problem, "
                    "human model and number of seeds) and write one markdown table per team.")
    compare.add_argument("folders", type=Path, nargs="+", metavar="STUDY",
                         help="folders written by 'hrc-asp hrc-study' (two or more)")
    compare.add_argument("--label", action="append", metavar="NAME",
                         help="a name per folder, in order (repeatable; default: the "
                              "folders' names)")
    compare.add_argument("--out", type=Path, required=True, help="the markdown file to write")

    play_cmd = add_command(
        commands, "play", _cmd_play, help="play the human beside a robot at the terminal",
        description="Choose the human's tasks by typing their ids; the Gantt chart shows the "
                    "schedule as it grows. The end compares the assembly with the exact team "
                    "optimum and says why it is unwanted; every session is recorded as JSON "
                    "lines (each decision with its time, the human's and the robot's moves, "
                    "the verdict).")
    team_arguments(play_cmd)
    play_cmd.add_argument("--robot", default="greedy", metavar="ROBOT",
                          help="random, greedy, or a folder written by 'hrc-asp train-hrc' "
                               "(default: greedy)")
    play_cmd.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    play_cmd.add_argument("--record", type=Path, default=None, metavar="PATH",
                          help=f"the session's recording (a new file, in the recording format "
                               f"of docs/recordings-format.md; default: a new "
                               f"{PLAY_RECORDS}/play-DATE-TIME-seedK.jsonl)")
