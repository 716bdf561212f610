"""The study report: a Markdown table beside the paper's numbers, a summary CSV and figures,
and the budget table (gap and unwanted after 50, 100, ... episodes) with its CSV."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hrc_asp.errors import StudyError
from hrc_asp.experiments.paper.figures import draw_figures
from hrc_asp.experiments.paper.metrics import (
    BUDGET_WINDOW,
    NEAR,
    WINDOW,
    BudgetSummary,
    Summary,
    reference_optimum,
    reference_solution,
    settled_definition,
    summarize,
    summarize_budgets,
)
from hrc_asp.experiments.paper.trial import recorded_trials
from hrc_asp.experiments.runner import require_logs
from hrc_asp.output import counted, csv_text, markdown_text, write_atomically
from hrc_asp.problem.io import load_problem
from hrc_asp.solver.dp import Solution

#: Neves & Neto (2022), section 5: final mean assembly time and cumulative unwanted
#: (mean ± std over 20 seeds). The paper's own optimum is 64.0 t.u.
PAPER_OPTIMUM = 64.0
PAPER: dict[tuple[str, str], dict[str, tuple[float, float]]] = {
    ("qlearning", "deterministic"): {"time": (64.3, 0.5), "unwanted": (56, 17)},
    ("dqn", "deterministic"): {"time": (67.6, 2.0), "unwanted": (154, 32)},
    ("a2c", "deterministic"): {"time": (64.3, 0.7), "unwanted": (39, 15)},
    ("rainbow", "deterministic"): {"time": (64.5, 0.7), "unwanted": (31, 14)},
    ("qlearning", "stochastic"): {"time": (64.4, 0.7), "unwanted": (54, 20)},
    ("dqn", "stochastic"): {"time": (67.7, 2.7), "unwanted": (192, 75)},
    ("a2c", "stochastic"): {"time": (64.4, 0.9), "unwanted": (77, 14)},
    ("rainbow", "stochastic"): {"time": (64.5, 0.7), "unwanted": (31, 14)},
}


def _pm(value: tuple[float, float] | None, digits: int = 2) -> str:
    if value is None or not math.isfinite(value[0]):
        return "-"
    return f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"


def _paper_gap(time: tuple[float, float]) -> float:
    return 100 * (time[0] - PAPER_OPTIMUM) / PAPER_OPTIMUM


def _paper_cells(summary: Summary) -> list[str]:
    paper = PAPER.get((summary.algorithm, summary.setting))
    if paper is None:
        return ["-", "-", "-"]
    time = paper["time"]
    return [_pm(time, 1), f"{_paper_gap(time):.2f}", _pm(paper["unwanted"], 0)]


def settled_cell(summary: Summary) -> str:
    """The "settled within 1 %" cell: mean ± std episode over the seeds that settled (k/n)."""
    if summary.settled_episode is None:
        return f"never (0/{summary.seeds})"
    return f"{_pm(summary.settled_episode, 0)} ({summary.settled_seeds}/{summary.seeds})"


#: The heading of the column of :func:`~hrc_asp.experiments.paper.metrics.settled_episode`.
SETTLED_HEADING = f"settled within {100 * NEAR:g} % [episode]"


def markdown_table(summaries: list[Summary], paper: bool = True) -> str:
    """The results table, ours beside the paper's (``paper``: for the paper's airplane)."""
    header = ["algorithm", "setting", "seeds", "final time [t.u.]", f"unwanted in last {WINDOW}",
              "final time, wanted [t.u.]", "gap [%]", "unwanted", SETTLED_HEADING,
              "cut off", *(["paper: time", "paper: gap [%]", "paper: unwanted"] if paper else [])]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for s in summaries:
        cells = [s.algorithm, s.setting, str(s.seeds), _pm(s.final_time),
                 _pm(s.final_unwanted, 1), _pm(s.final_wanted_time), _pm(s.gap_percent),
                 _pm(s.unwanted, 1), settled_cell(s), _pm(s.unfinished, 1),
                 *(_paper_cells(s) if paper else [])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _episodes(budget: int) -> str:
    return f"{budget:,}".replace(",", " ") + " episodes"


def budget_table(summaries: list[BudgetSummary], paper: bool = True) -> str:
    """The budget table: one row per (algorithm, setting), one "gap % / unwanted" column per
    budget reached, and (``paper``: for the paper's airplane) the paper's gap and unwanted
    after 10 000 episodes."""
    budgets = sorted({s.budget for s in summaries})
    rows: dict[tuple[str, str], dict[int, BudgetSummary]] = {}
    for s in summaries:
        rows.setdefault((s.algorithm, s.setting), {})[s.budget] = s
    header = ["algorithm", "setting", "seeds", *map(_episodes, budgets),
              *([f"paper, {_episodes(10_000)}"] if paper else [])]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (algorithm, setting), at in rows.items():
        cells = [algorithm, setting, str(next(iter(at.values())).seeds)]
        cells += [f"{_pm(at[b].gap_percent)} / {_pm(at[b].unwanted, 1)}" if b in at else "-"
                  for b in budgets]
        if paper:
            theirs = PAPER.get((algorithm, setting))
            cells.append("-" if theirs is None else
                         f"{_paper_gap(theirs['time']):.2f} / {_pm(theirs['unwanted'], 0)}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def budget_csv(summaries: list[BudgetSummary]) -> str:
    """``budget.csv``: one row per (algorithm, setting, budget), mean and std over seeds."""
    return csv_text(["algorithm", "setting", "budget", "seeds", "gap_percent_mean",
                     "gap_percent_std", "unwanted_mean", "unwanted_std"],
                    ([s.algorithm, s.setting, s.budget, s.seeds, *s.gap_percent, *s.unwanted]
                     for s in summaries))


def summary_csv(summaries: list[Summary]) -> str:
    """``summary.csv``: one row per (algorithm, setting), mean and std over seeds."""
    nan = (float("nan"), float("nan"))
    return csv_text(["algorithm", "setting", "seeds", "final_time_mean", "final_time_std",
                     "gap_percent_mean", "gap_percent_std", "unwanted_mean", "unwanted_std",
                     "unfinished_mean", "settled_episode_mean", "settled_episode_std",
                     "settled_seeds", "invalid_actions", "final_unwanted_mean",
                     "final_unwanted_std", "final_wanted_time_mean", "final_wanted_time_std"],
                    ([s.algorithm, s.setting, s.seeds, *s.final_time, *s.gap_percent,
                      *s.unwanted, s.unfinished[0], *(s.settled_episode or nan),
                      s.settled_seeds, s.invalid_actions, *s.final_unwanted,
                      *s.final_wanted_time] for s in summaries))


def _study_facts(run_dir: Path) -> dict[str, Any]:
    """The run's ``study.json`` ({} without one); a malformed one raises a StudyError naming it."""
    path = run_dir / "study.json"
    if not path.is_file():
        return {}
    try:
        facts = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyError(f"{path}: not a study record ({type(exc).__name__})") from None
    config = facts.get("config") if isinstance(facts, dict) else None
    if not isinstance(config, dict) or not isinstance(config.get("problem", ""), str) or not \
            isinstance(facts.get("wall_time_s", 0.0), int | float):
        raise StudyError(f"{path}: not a study record (expected an object with a 'config' "
                         "object naming the problem)")
    return facts


def write_report(run_dir: Path, problem: str | None = None,
                 reference: Solution | None = None) -> Path:
    """Summarize the trials in ``run_dir``: ``report.md``, ``summary.csv``, ``budget.csv`` and
    ``figures/``.

    ``reference``: the problem's :func:`reference_solution` if the caller has it already (it
    is the study's longest computation besides the trials); None computes it.
    """
    facts = _study_facts(run_dir)
    problem = problem or facts.get("config", {}).get("problem", "airplane")
    solution = reference_solution(problem) if reference is None else reference
    optimum = reference_optimum(solution)
    logs, ignored = recorded_trials(run_dir)
    require_logs(run_dir, logs, ignored)
    summaries = summarize(logs, optimum)
    budgets = summarize_budgets(logs, optimum)
    figures = draw_figures(run_dir / "figures", logs, load_problem(problem), optimum,
                           solution.sequences)
    # The paper's numbers are of its airplane: beside another problem's they would mislead.
    paper = problem == "airplane"

    wall = facts.get("wall_time_s")
    lines = [
        f"# Study report: {markdown_text(solution.problem)}",
        "",
        f"Exact optimum (best wanted sequence, deterministic): **{optimum:g} t.u.** "
        f"({solution.sequences} feasible sequences, {solution.min_time:g}-"
        f"{solution.max_time:g} t.u., mean {solution.mean_time:.2f} t.u.)."
        + (f" The paper's text gives an optimum of {PAPER_OPTIMUM:g} t.u. that its printed "
           "tables do not produce; gaps are measured against each one's own optimum."
           if paper else ""),
        "",
        f"Final time: mean deterministic time of the last {WINDOW} finished episodes, wanted "
        f"and unwanted alike, as the paper's (mean ± std over seeds); unwanted in last {WINDOW}:"
        f" how many of them were unwanted; final time, wanted: the mean over the wanted ones "
        f"among them. **The gap is of the wanted final time** to the optimum, itself the best "
        "wanted time, since an unwanted sequence may be quicker than it (-: a seed had no "
        "wanted episode among its last ones)"
        + ("; the paper's gap is of its own final time. " if paper else ". ") +
        "Unwanted: cumulative unwanted assemblies over the run. " + settled_definition() +
        " Cut off: episodes truncated before the assembly was finished (unmasked agents only).",
        "",
        markdown_table(summaries, paper),
    ]
    if facts.get("config", {}).get("observe_history"):
        lines[-1:-1] = ["Observation: the paper's (done digits, tool) plus the last task and "
                        "whether a preference rule is already broken (`--observe-history`).", ""]
    if wall is not None:
        lines += [f"Wall time: {wall / 60:.1f} min for {facts.get('ran')} of "
                  f"{counted(facts.get('trials'), 'trial')} on "
                  f"{counted(facts.get('jobs'), 'worker')}.", ""]
    lines += [
        "## Budget curves",
        "",
        f"After the first N episodes, for each budget the study reaches: the gap to the optimum "
        f"of the mean deterministic time of the wanted episodes among the last {BUDGET_WINDOW} "
        f"finished ones (the gap above, over {BUDGET_WINDOW} episodes instead of {WINDOW}; -: "
        "a seed had no wanted one among them), then the cumulative unwanted assemblies up to "
        "episode N; mean ± std over seeds, as \"gap % / unwanted\". "
        + (f"The paper's column: its gap (of its final time over the last {WINDOW} episodes, "
           f"wanted and unwanted alike, to its {PAPER_OPTIMUM:g} t.u.) and its unwanted after "
           "10 000 episodes. " if paper else "")
        + "The same numbers are in `budget.csv`.",
        "",
        budget_table(budgets, paper) if budgets else "No budget reached.\n",
    ]
    lines += ["## Figures", ""]
    lines += [f"![{name}](figures/{path.name})" for name, path in figures.items()]
    text = "\n".join(lines) + "\n"
    write_atomically(run_dir / "report.md", text)
    write_atomically(run_dir / "summary.csv", summary_csv(summaries))
    write_atomically(run_dir / "budget.csv", budget_csv(budgets))
    return run_dir / "report.md"
