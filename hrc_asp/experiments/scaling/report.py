"""The scaling study's report: one table over learners and problem sizes, its CSV and figures.

Per learner and size, over the seeds: the gap of the final wanted time to the reference, the
episode from which on it settled within 1 % of it, the cumulative unwanted assemblies and the
wall time per trial (each trial's record holds it). The gap and the settled episode are
:mod:`metrics`' own
(:func:`~hrc_asp.experiments.paper.metrics.trial_metrics`). The reference is the exact optimum (the
best wanted time) where the DP or CP-SAT proved it, and else CP-SAT's proven lower bound on it:
a gap to a bound is an upper bound on the true gap, and the gap to the best sequence CP-SAT
found is a lower one.
"""

from __future__ import annotations

import io
import json
import math
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display

import matplotlib.pyplot as plt
import matplotlib.ticker

from hrc_asp.checks import is_number
from hrc_asp.errors import StudyError
from hrc_asp.experiments.paper.metrics import (
    WINDOW,
    Summary,
    TrialMetrics,
    report_order,
    settled_definition,
    summarize,
    trial_metrics,
)
from hrc_asp.experiments.paper.report import SETTLED_HEADING, settled_cell
from hrc_asp.experiments.paper.trial import read_trial
from hrc_asp.experiments.runner import is_complete, read_record, trial_paths
from hrc_asp.experiments.scaling.config import (
    RECORD,
    ScalingConfig,
    config_from_record,
    problem_path,
    read_scaling_record,
    size_folder,
)
from hrc_asp.experiments.scaling.curves import (
    BLOCK,
    curve_name,
    curves_figure,
    learner_label,
    problem_logs,
)
from hrc_asp.experiments.scaling.references import (
    SHARE_SAMPLES,
    read_reference,
    reference_value,
    unwanted_share,
)
from hrc_asp.output import counted, markdown_text, terminal_safe, write_atomically, write_csv
from hrc_asp.problem.suite import is_suite_name, lookup


@dataclass(frozen=True)
class ProblemReference:
    """One size's problem and what its learners are measured against."""

    tasks: int
    name: str
    method: str  # "dp" or "cp-sat"
    status: str  # the solver's: optimal, feasible, unknown
    optimal: bool
    best_time: float | None  # the best wanted sequence found (None: none found)
    lower_bound: float | None
    value: float  # what gaps are measured against: the optimum, else the bound
    solve_time_s: float | None
    unwanted_share: dict[str, Any]  # of the sequences (see scaling.unwanted_share)
    trials: int  # complete trials
    expected: int  # trials of the configuration

    @property
    def against(self) -> str:
        """``"optimum"`` or ``"bound"``."""
        return "optimum" if self.optimal else "bound"


@dataclass(frozen=True)
class ScalingRow:
    """One learner on one problem size, mean and standard deviation over its seeds."""

    learner: str
    tasks: int
    episodes: int  # per trial (some learners run fewer than the study's)
    against: str  # "optimum" or "bound"
    summary: Summary  # metrics' summary against the reference value
    gap_to_best_found: tuple[float, float] | None  # for a bound: the gap to CP-SAT's best
    wall_time_s: tuple[float, float]  # per trial (NaN: a record without its wall time)
    problem: str = ""  # the reference's problem name (a suite entry's name for an entry)


@dataclass(frozen=True)
class TrialRow:
    """One trial's own numbers against its size's reference (``trials.csv``)."""

    learner: str
    tasks: int
    seed: int
    episodes: int
    against: str
    reference: float
    metrics: TrialMetrics
    wall_time_s: float | None
    problem: str = ""  # as in ScalingRow


def _mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    mean = sum(values) / len(values)
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))


def _float_or_none(value: Any) -> float | None:
    """A number read from a record as a float; None for anything else."""
    return float(value) if is_number(value) else None


def collect(out: Path) -> tuple[list[ProblemReference], list[ScalingRow], list[TrialRow]]:
    """The references, the table rows and the trials of the scaling run in ``out``: only the
    trials of its configuration whose records match them (signature, log length and checksum)
    count.

    Raises :class:`~hrc_asp.errors.StudyError` when ``out`` is not a scaling run, a size has
    no usable reference, or no trial is complete.
    """
    config = config_from_record(read_scaling_record(out))
    references, rows, trial_rows = [], [], []
    for size in config.problems():
        folder = size_folder(out, size)
        tasks = lookup(size).tasks if isinstance(size, str) else size
        record = read_reference(out, size)
        value = None if record is None else reference_value(record["reference"])
        if record is None or value is None:
            raise StudyError(f"{terminal_safe(folder)}: no usable reference.json (rerun "
                             "'hrc-asp scale' with the same arguments)")
        reference = record["reference"]
        name = str(reference.get("problem", folder.name))
        logs, walls = [], {}
        trials = config.trials(size, out)
        for trial in trials:
            if not is_complete(folder, trial):
                continue
            log_path, _ = trial_paths(folder, trial)
            logs.append(read_trial(log_path))
            wall = _float_or_none((read_record(log_path) or {}).get("wall_time_s"))
            walls.setdefault(trial.algorithm, []).append(math.nan if wall is None else wall)
            trial_rows.append(TrialRow(
                trial.algorithm, tasks, trial.seed, trial.episodes,
                "optimum" if reference.get("optimal") is True else "bound", value,
                trial_metrics(logs[-1], value), wall, name))
        optimal = reference.get("optimal") is True
        best = _float_or_none(reference.get("time"))
        references.append(ProblemReference(
            tasks, name, str(reference.get("method")),
            str(reference.get("status")), optimal, best,
            _float_or_none(reference.get("lower_bound")), value,
            _float_or_none(reference.get("wall_time_s")),
            unwanted_share(problem_path(out, size)), len(logs), len(trials)))
        if not logs:
            continue
        to_best = {} if optimal or best is None else {
            s.algorithm: s.gap_percent for s in summarize(logs, best)}
        for summary in summarize(logs, value):
            rows.append(ScalingRow(summary.algorithm, tasks, config.episodes_of(summary.algorithm),
                                   "optimum" if optimal else "bound",
                                   summary, to_best.get(summary.algorithm),
                                   _mean_std(walls[summary.algorithm]), name))
    if not rows:
        raise StudyError(f"{terminal_safe(out)}: no complete trial of the scaling study yet")
    rows.sort(key=lambda r: (report_order((r.learner, r.summary.setting)), r.tasks, r.problem))
    trial_rows.sort(key=lambda r: (report_order((r.learner, "deterministic")), r.tasks,
                                   r.problem, r.seed))
    return references, rows, trial_rows


def _pm(value: tuple[float, float] | None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value[0]):
        return "-"
    return f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"


def _maybe(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def references_table(references: list[ProblemReference]) -> str:
    """One row per problem size: its reference and how many trials are complete."""
    header = ["tasks", "problem", "unwanted sequences [%]", "method", "status",
              "best wanted time found [t.u.]", "proven bound [t.u.]", "solver gap [%]",
              "gaps measured against", "solve time [s]", "trials"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in references:
        gap = None if r.best_time is None or r.lower_bound is None or not r.best_time else \
            100 * (r.best_time - r.lower_bound) / r.best_time
        against = f"optimum {r.value:g}" if r.optimal else f"**bound {r.value:g}**"
        share = 100 * r.unwanted_share["fraction"]
        cells = [str(r.tasks), markdown_text(r.name),
                 f"{share:.2f}" if r.unwanted_share["exact"] else f"≈ {share:.1f}",
                 r.method, r.status,
                 "-" if r.best_time is None else f"{r.best_time:g}",
                 "-" if r.lower_bound is None else f"{r.lower_bound:g}", _maybe(gap, 2),
                 against, _maybe(r.solve_time_s), f"{r.trials}/{r.expected}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _tasks_cell(tasks: int, problem: str) -> str:
    """The tasks column: the count, with the entry's name for a suite entry."""
    return f"{tasks} ({markdown_text(problem)})" if is_suite_name(problem) else str(tasks)


def scaling_table(rows: list[ScalingRow]) -> str:
    """One row per learner and size (mean ± std over seeds)."""
    header = ["learner", "tasks", "seeds", "episodes", "against", "gap [%]",
              "gap to best found [%]",
              f"unwanted in last {WINDOW}", SETTLED_HEADING, "unwanted",
              "wall time per trial [s]"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        s = row.summary
        gap = _pm(s.gap_percent)
        if row.against == "bound" and gap != "-":
            gap = f"≤ {gap}"
        cells = [row.learner, _tasks_cell(row.tasks, row.problem), str(s.seeds),
                 str(row.episodes), row.against, gap,
                 _pm(row.gap_to_best_found) if row.against == "bound" else "=",
                 _pm(s.final_unwanted, 1), settled_cell(s), _pm(s.unwanted, 1),
                 _pm(row.wall_time_s, 1)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: The columns of ``scaling.csv``: one row per learner and size, means and deviations.
SCALING_COLUMNS = ("learner", "tasks", "seeds", "episodes", "against", "reference_time",
                   "gap_percent_mean", "gap_percent_std", "gap_to_best_found_mean",
                   "gap_to_best_found_std", "final_unwanted_mean", "settled_episode_mean",
                   "settled_episode_std", "settled_seeds", "unwanted_mean", "unwanted_std",
                   "wall_time_s_mean", "wall_time_s_std", "problem")
#: The columns of ``trials.csv``: one row per complete trial.
TRIAL_COLUMNS = ("learner", "tasks", "seed", "episodes", "against", "reference_time",
                 "gap_percent", "final_unwanted", "settled_episode", "unwanted", "unfinished",
                 "wall_time_s", "problem")


def scaling_csv_rows(rows: list[ScalingRow],
                     references: list[ProblemReference]) -> Iterator[list[Any]]:
    """The rows of ``scaling.csv`` (:data:`SCALING_COLUMNS`)."""
    values = {r.name: r.value for r in references}
    nan = (math.nan, math.nan)
    for row in rows:
        s = row.summary
        to_best = row.gap_to_best_found if row.against == "bound" else s.gap_percent
        yield [row.learner, row.tasks, s.seeds, row.episodes, row.against, values[row.problem],
               *s.gap_percent, *(to_best or nan), s.final_unwanted[0],
               *(s.settled_episode or nan), s.settled_seeds, *s.unwanted, *row.wall_time_s,
               row.problem]


def trial_csv_rows(trials: list[TrialRow]) -> Iterator[list[Any]]:
    """The rows of ``trials.csv`` (:data:`TRIAL_COLUMNS`): each complete trial's numbers
    against its reference (what the table's means are over, without the logs)."""
    for t in trials:
        m = t.metrics
        yield [t.learner, t.tasks, t.seed, t.episodes, t.against, t.reference,
               f"{m.gap_percent:.6g}", m.final_unwanted,
               "" if m.settled_episode is None else m.settled_episode, m.unwanted,
               m.unfinished, "" if t.wall_time_s is None else f"{t.wall_time_s:.3f}", t.problem]


def _save(fig: plt.Figure, path: Path) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    plt.close(fig)
    write_atomically(path, buffer.getvalue())
    return path


def _by_learner(rows: list[ScalingRow]) -> dict[str, list[ScalingRow]]:
    """Rows per learner, keyed by its legend label (with its episodes where it runs fewer)."""
    most = max(row.episodes for row in rows)
    groups: dict[str, list[ScalingRow]] = {}
    for row in rows:
        label = row.learner if row.episodes == most else f"{row.learner} ({row.episodes} ep.)"
        groups.setdefault(label, []).append(row)
    return groups


def _size_axis(ax: plt.Axes, sizes: list[int]) -> None:
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(sizes))
    ax.xaxis.set_major_formatter(matplotlib.ticker.FixedFormatter([str(s) for s in sizes]))
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("tasks")
    ax.grid(True, which="major", alpha=0.3)


def gap_figure(path: Path, rows: list[ScalingRow]) -> Path:
    """Gap to the reference against problem size, one line per learner (mean ± std; hollow
    markers where the reference is a bound, so the gap is an upper bound; a cross on the top
    edge where some seed had no wanted episode among the last ones, so there is no gap)."""
    sizes = sorted({r.tasks for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4.5))
    no_gap: list[tuple[int, str]] = []
    for learner, group in _by_learner(rows).items():
        x = [r.tasks for r in group]
        y = [r.summary.gap_percent[0] for r in group]
        err = [r.summary.gap_percent[1] for r in group]
        (line,) = ax.plot(x, y, label=learner, linewidth=1.2)
        ax.errorbar(x, y, yerr=err, fmt="none", ecolor=line.get_color(), alpha=0.5)
        for r, value in zip(group, y, strict=True):
            if not math.isfinite(value):
                no_gap.append((r.tasks, line.get_color()))
                continue
            ax.plot([r.tasks], [value], "o", color=line.get_color(),
                    markerfacecolor="white" if r.against == "bound" else line.get_color())
    _size_axis(ax, sizes)
    ax.set_yscale("symlog", linthresh=1.0)  # 0 (on the optimum) up to tens of percent
    # No wanted time beats the optimum, nor the bound below it: 0 is the floor, shown just
    # above the axis so that markers on it stay whole.
    ax.set_ylim(bottom=-0.15)
    if no_gap:
        top = ax.get_ylim()[1]
        same_size: dict[int, int] = {}
        for n, (tasks, color) in enumerate(no_gap):
            k = same_size[tasks] = same_size.get(tasks, -1) + 1
            ax.plot([tasks * 1.025**k], [top], "x", color=color, markersize=7, clip_on=False,
                    label=f"no wanted episode in the last {WINDOW}" if n == 0 else None)
        ax.set_ylim(top=top)
    ax.set_ylabel(f"gap of the final wanted time [%] (last {WINDOW} episodes)")
    ax.set_title("Gap to the optimum (hollow: to a proven bound, an upper bound on the gap)",
                 fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def wall_time_figure(path: Path, rows: list[ScalingRow]) -> Path:
    """Wall time per trial against problem size, one line per learner, both axes logarithmic."""
    sizes = sorted({r.tasks for r in rows})
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for learner, group in _by_learner(rows).items():
        points = [(r.tasks, *r.wall_time_s) for r in group
                  if math.isfinite(r.wall_time_s[0]) and r.wall_time_s[0] > 0]
        if points:
            x, y, err = zip(*points, strict=True)
            ax.errorbar(x, y, yerr=err, marker="o", label=learner, linewidth=1.2, capsize=2)
    _size_axis(ax, sizes)
    ax.set_yscale("log")
    ax.set_ylabel("wall time per trial [s]")
    ax.set_title("Training wall time per trial", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _overrides_text(config: ScalingConfig) -> str:
    parts = [f"{name}: " + ", ".join(f"`{key} = {json.dumps(value)}`"
                                     for key, value in given.items())
             for name, given in config.hyperparameters.items()
             if name in config.learners and given]
    return f" (and over them, {'; '.join(parts)})" if parts else ""


def _problems_text(config: ScalingConfig) -> str:
    """What the study ran on: product-like sizes, suite entries, or both."""
    parts = []
    if config.sizes:
        parts.append(f"product-like problems of {', '.join(map(str, sorted(config.sizes)))} "
                     "tasks")
    if config.entries:
        parts.append(f"the benchmark suite's {', '.join(config.entries)}")
    return " and ".join(parts)


def _origin_text(config: ScalingConfig) -> str:
    """Where the study's problems come from."""
    parts = []
    if config.sizes:
        parts.append(f"Problem k is `hrc-asp generate --structure product --tasks k --seed "
                     f"{config.problem_seed}` (its file is `tasks-kk/problem.toml`, the "
                     f"generator's arguments are in `{RECORD}`).")
    if config.entries:
        parts.append("A suite entry's problem is read from the published data (each file "
                     "checked against its sha256; `hrc-asp problems` lists the entries and "
                     "their sources) into `suite/<entry>/problem.toml`.")
    return " ".join(parts)


def write_scaling_report(out: Path) -> Path:
    """Summarize the scaling run in ``out``: ``report.md``, ``scaling.csv``, ``trials.csv`` and
    ``figures/gap.png``, ``figures/wall_time.png`` and each problem's learning curves
    (``figures/curves-*.png``); return the report's path."""
    record = read_scaling_record(out)
    config = config_from_record(record)
    references, rows, trials = collect(out)
    missing = [r for r in references if r.trials < r.expected]
    if missing:
        warnings.warn(f"{terminal_safe(out)}: trials not complete yet: " + ", ".join(
            f"{_tasks_cell(r.tasks, r.name)} tasks {r.trials}/{r.expected}" for r in missing),
            stacklevel=2)
    figures = {"gap": gap_figure(out / "figures" / "gap.png", rows),
               "wall time": wall_time_figure(out / "figures" / "wall_time.png", rows)}
    learning = {}
    for size, reference in zip(config.problems(), references, strict=True):
        logs = problem_logs(config, out, size)
        if logs:
            what = f"{reference.name} ({reference.tasks} tasks)" if isinstance(size, str) \
                else f"{reference.tasks} tasks"
            title = f"{what}, against the {reference.against} {reference.value:g}"
            learning[title] = curves_figure(out / "figures" / curve_name(size), title, config,
                                            logs, reference.value)
    bounded = [r for r in references if not r.optimal]
    signals = [learner_label(config, name) for name in config.learners
               if learner_label(config, name) != name]
    wall = record.get("wall_time_s")
    lines = [
        "# Scaling study",
        "",
        f"Learners {', '.join(config.learners)} on {_problems_text(config)}, "
        f"{counted(len(config.seeds), 'seed')} "
        f"({', '.join(map(str, config.seeds))}), {config.episodes_text(' per trial')}, "
        f"deterministic setting, each learner with its study "
        f"hyperparameters{_overrides_text(config)}. {_origin_text(config)}",
        "",
        "## References",
        "",
        "The exact DP where its memory estimate fits "
        f"{config.memory_limit / 2**30:g} GiB, else CP-SAT within {config.time_limit:g} s. "
        "Gaps are measured against the optimum (the best wanted time) where it is proven, "
        "else against CP-SAT's proven lower bound on it (**bound**). Unwanted sequences: "
        "their share of all feasible sequences, counted by the DP, or (≈) estimated from "
        f"{SHARE_SAMPLES} random sequences where it does not fit; an agent exploring at random "
        "meets a wanted sequence this rarely.",
        "",
        references_table(references),
        "## Learners",
        "",
        f"Gap: of the mean deterministic time of the wanted episodes among the last {WINDOW} "
        "finished ones to the reference, in percent (mean ± std over seeds; -: a seed had no "
        "wanted one among them). "
        + ("Against a bound (≤, rows marked `bound`) the gap is an **upper bound on the true "
           "gap**, and the gap to the best sequence CP-SAT found is a lower bound on it: the "
           "true gap lies between the two. " if bounded else "")
        + f"Unwanted in last {WINDOW}: unwanted episodes among those. "
        + settled_definition("the reference")
        + (" Against a bound a learner may never settle within it." if bounded else "")
        + " Unwanted: cumulative "
        "unwanted assemblies over the run (of the learner's own episodes: see `episodes`). "
        "Wall time: training time of one trial (its record's "
        "`wall_time_s`), on one worker each. The same numbers are in `scaling.csv`; each trial's "
        "own are in `trials.csv`.",
        "",
        scaling_table(rows),
    ]
    if is_number(wall):
        lines += [f"Wall time of the last `hrc-asp scale` pass: {wall / 60:.1f} min for "
                  f"{record.get('ran')} of {counted(record.get('trials'), 'trial')} on "
                  f"{counted(record.get('jobs'), 'worker')}.", ""]
    lines += ["## Figures", ""]
    lines += [f"![{name}](figures/{path.name})" for name, path in figures.items()]
    lines += ["", "## Learning curves", "",
              f"Per problem, the gap of the mean time of each {BLOCK} episodes' wanted ones "
              "(mean over the seeds that had one) and the cumulative unwanted assemblies, "
              "against episodes; each learner is named with the time signal it learns from "
              "where it has one" + (f" ({', '.join(signals)})" if signals else "") + ".", ""]
    lines += [f"![{name}](figures/{path.name})" for name, path in learning.items()]
    write_atomically(out / "report.md", "\n".join(lines) + "\n")
    write_csv(out / "scaling.csv", SCALING_COLUMNS, scaling_csv_rows(rows, references))
    write_csv(out / "trials.csv", TRIAL_COLUMNS, trial_csv_rows(trials))
    return out / "report.md"
