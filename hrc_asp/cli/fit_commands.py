"""The ``fit-human`` command of ``hrc-asp``: a human model fitted to recordings."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import SEED_HELP, _seed, add_command
from hrc_asp.output import terminal_safe


def _holdout(text: str) -> float:
    """A ``--holdout`` argument: a share of the episodes from 0 to 0.9."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0 <= value <= 0.9:
        raise argparse.ArgumentTypeError(f"expected a share from 0 to 0.9, got {text!r}")
    return value


def _cmd_fit_human(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.fitting import fit_human  # SciPy, this command only
    from hrc_asp.experiments.fitting.compare import LAPSE, compare_models
    from hrc_asp.experiments.fitting.files import write_fitted

    result = fit_human(args.recordings, holdout=args.holdout, seed=args.seed)
    comparison = compare_models(result) if result.heldout else []
    write_fitted(args.out, result, args.recordings, comparison)
    print(f"fitted to {len(result.train)} episodes ({result.n_decisions} decisions), "
          f"{len(result.heldout)} held out")
    print(f"{'parameter':<16}{'value':>10}{'std. error':>12}  note")
    for name, value in result.parameters.items():
        error = result.standard_errors.get(name)
        shown = "" if error is None else f"{error:.4g}"
        print(f"{name:<16}{value:>10.4g}{shown:>12}  {result.notes.get(name, '')}".rstrip())
    print(f"log-likelihood (training, choices and durations): {result.log_likelihood:.2f}; "
          f"duration error sigma {result.duration_sigma:.3g}")
    if comparison:
        print(f"held-out choices, per decision (every model with a lapse: a random valid "
              f"action with probability {LAPSE:g}):")
        print(f"{'model':<24}{'log-likelihood':>16}{'accuracy':>10}")
        for row in comparison:
            print(f"{row.model:<24}{row.log_likelihood:>16.4f}{row.accuracy:>10.3f}")
    print(f"wrote {terminal_safe(args.out)} (use it as --human-model "
          f"fitted:{terminal_safe(args.out)})")
    return 0


def add_fit_commands(commands: Any, problem_help: str) -> None:
    """Add ``fit-human``."""
    parser = add_command(
        commands, "fit-human", _cmd_fit_human,
        help="fit a human model to recordings of people (maximum likelihood)",
        description="Fit the fitted human (fatigue, recovery, slowdown, speed, a Boltzmann "
                    "choice and a soft rule for resting) to the recorded decisions and task "
                    "times by maximum likelihood, score it beside every preset on held-out "
                    "episodes and write the file that --human-model fitted:PATH loads.")
    parser.add_argument("recordings", nargs="+", type=Path, metavar="RECORDINGS",
                        help="recording files (.jsonl) or folders of them")
    parser.add_argument("-o", "--out", type=Path, required=True, metavar="HUMAN.toml",
                        help="the fitted file to write")
    parser.add_argument("--holdout", type=_holdout, default=0.2,
                        help="the share of the episodes held out to score the models "
                             "(default: 0.2)")
    parser.add_argument("--seed", type=_seed, default=0,
                        help=SEED_HELP + "; it draws the held-out episodes and the search's "
                             "starts")
