"""The ``evaluate`` command of ``hrc-asp``: a saved policy, single-agent or team, evaluated."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import SEED_HELP, _positive_int, _seed, add_command, error
from hrc_asp.errors import ConfigurationError, HrcAspError, ProblemError
from hrc_asp.experiments.cross_play import HumanSpec
from hrc_asp.experiments.evaluation import DEFAULT_EPISODES, evaluate_policy


def _human_spec(text: str) -> HumanSpec:
    """A ``--human-model`` argument: MODEL or MODEL:KEY=VALUE,..."""
    try:
        return HumanSpec.parse(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _cmd_evaluate(args: argparse.Namespace) -> int:
    folder = args.policy
    try:
        result = evaluate_policy(folder, args.human_model or (), episodes=args.episodes,
                                 seed=args.seed, problem=args.problem)
    except ProblemError:  # the problem file's fault, named by its own message
        raise
    except (HrcAspError, OSError) as exc:  # a broken or foreign folder is bad input
        return error(exc, folder)
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        print("\n".join(result.lines()))
    return 0 if getattr(result, "finished", True) else 1


def add_evaluate_command(commands: Any, problem_help: str) -> None:
    """Add ``evaluate`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument
    """
    parser = add_command(
        commands, "evaluate", _cmd_evaluate, help="evaluate a saved policy (single-agent or team)",
        description="A single-agent policy ('hrc-asp train'): its greedy sequence, time, "
                    "verdict and gap to the best wanted time, and its mean time over EPISODES "
                    "stochastic episodes. A team policy ('hrc-asp train-hrc', or a study's "
                    "policies/ folder): the HRC study's table of the trained robot or pair "
                    "beside each --human-model (default: the human it was trained beside), "
                    "mean ± std over EPISODES episodes, under the rules it was trained with. "
                    "Episode e of --seed S is seeded 10000 S + e, as in the study.")
    parser.add_argument("policy", type=Path, metavar="POLICY",
                        help="a folder written by 'hrc-asp train' or 'hrc-asp train-hrc'")
    parser.add_argument("--human-model", type=_human_spec, action="append", metavar="MODEL",
                        help="team policies: a human to evaluate beside, MODEL or "
                             "MODEL:KEY=VALUE,... (repeatable: one row each)")
    parser.add_argument("--problem", default=None,
                        help=f"{problem_help} (default: the one the policy was trained on)")
    parser.add_argument("--episodes", type=_positive_int, default=DEFAULT_EPISODES,
                        help=f"evaluation episodes (default: {DEFAULT_EPISODES})")
    parser.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    parser.add_argument("--json", action="store_true", help="print one JSON document")
