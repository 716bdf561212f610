"""The scaling study's learning curves: gap and cumulative unwanted against episodes, one
figure per problem, one line per learner (the model-based ones named by their time signal)."""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display

import matplotlib.pyplot as plt
import numpy as np

from hrc_asp.experiments.paper.metrics import TrialLog
from hrc_asp.experiments.paper.trial import read_trial
from hrc_asp.experiments.runner import is_complete, trial_paths
from hrc_asp.experiments.scaling.config import ScalingConfig, size_folder
from hrc_asp.output import counted, write_atomically
from hrc_asp.policies.registry import get_learner

#: Episodes per point of a gap curve (the mean time of the block's wanted episodes).
BLOCK = 10


def learner_label(config: ScalingConfig, learner: str) -> str:
    """A learner's name, with the time signal it learns from where it has one."""
    given = config.hyperparameters.get(learner, {})
    signal = get_learner(learner).merged_hyperparameters(given).get("time_signal")
    return learner if signal is None else f"{learner} ({signal} signal)"


def problem_logs(config: ScalingConfig, out: Path, size: int | str) -> dict[str, list[TrialLog]]:
    """The complete trial logs of one problem, per learner (study order)."""
    folder = size_folder(out, size)
    logs: dict[str, list[TrialLog]] = {}
    for trial in config.trials(size, out):
        if is_complete(folder, trial):
            logs.setdefault(trial.algorithm, []).append(
                read_trial(trial_paths(folder, trial)[0]))
    return logs


def block_gaps(log: TrialLog, reference: float, block: int = BLOCK) -> np.ndarray:
    """Gap [%] of each block's mean wanted finished deterministic time (NaN: none wanted)."""
    wanted = log.finished & ~log.unwanted
    gaps = []
    for start in range(0, len(wanted), block):
        part = slice(start, start + block)
        times = log.deterministic_time[part][wanted[part]]
        gaps.append(100 * (times.mean() - reference) / reference if times.size else np.nan)
    return np.array(gaps, dtype=float)


def curves(logs: list[TrialLog], reference: float,
           block: int = BLOCK) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Over the seeds: block ends and mean gap, episodes and mean cumulative unwanted."""
    length = min(len(log.unwanted) for log in logs)
    gaps = np.array([block_gaps(log, reference, block)[:length // block] for log in logs])
    with warnings.catch_warnings():  # a block without a wanted episode in any seed: NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        gap = np.nanmean(gaps, axis=0)
    unwanted = np.mean([np.cumsum(log.unwanted[:length]) for log in logs], axis=0)
    return (np.arange(1, gap.size + 1) * block, gap, np.arange(1, length + 1), unwanted)


def curves_figure(path: Path, title: str, config: ScalingConfig,
                  logs: dict[str, list[TrialLog]], reference: float) -> Path:
    """Gap (left) and cumulative unwanted (right) against episodes, one line per learner."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    for learner, runs in logs.items():
        x, gap, episodes, unwanted = curves(runs, reference)
        label = f"{learner_label(config, learner)}, {counted(len(runs), 'seed')}"
        (line,) = left.plot(x, gap, linewidth=1.2, label=label)
        right.plot(episodes, unwanted, linewidth=1.2, color=line.get_color(), label=label)
    left.set_ylim(bottom=min(0.0, left.get_ylim()[0]))  # no wanted time beats the optimum
    left.set_ylabel(f"gap [%] (wanted episodes, per {BLOCK})")
    right.set_ylabel("cumulative unwanted (mean over seeds)")
    for ax in (left, right):
        ax.set_xlabel("episode")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    write_atomically(path, buffer.getvalue())
    return path


def curve_name(size: int | str) -> str:
    """The figure's file name of one problem: ``curves-tasks-08.png``, ``curves-salbp-x.png``."""
    stem = size.replace("/", "-") if isinstance(size, str) else f"tasks-{size:02d}"
    return f"curves-{stem}.png"
