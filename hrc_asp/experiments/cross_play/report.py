"""The cross-play report: ``matrix.csv`` (one row per robot and evaluation human) and
``report.md`` (matrices of makespan, unwanted rate and peak fatigue, the robot's best response
beside each human and every robot's gap to it, and the own-partner vs other-partner
summary)."""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import StudyError
from hrc_asp.experiments import runner
from hrc_asp.experiments.cross_play.config import RECORD, CrossPlayConfig, read_config
from hrc_asp.experiments.cross_play.run import best_responses
from hrc_asp.experiments.cross_play.trial import COLUMNS, GREEDY
from hrc_asp.output import counted, markdown_text, terminal_safe, write_atomically, write_csv
from hrc_asp.problem.io import load_problem

MATRIX_COLUMNS = ("trained_with", "evaluated_with", "heldout", "seeds", "makespan",
                  "makespan_std", "unwanted", "unwanted_std", "peak_fatigue",
                  "peak_fatigue_std", "conflicts", "conflicts_std", "rests", "rests_std",
                  "invalid_actions", "best_response", "gap_to_best_response")
_METRICS = ("makespan", "unwanted", "peak_fatigue", "conflicts", "rests")


def _per_seed(rows: Iterable[dict[str, str]]) -> dict[tuple[str, str], dict[int, np.ndarray]]:
    """Per (robot, evaluation human) and seed: the means of :data:`_METRICS` over episodes."""
    grouped: dict[tuple[str, str], dict[int, list[list[float]]]] = {}
    for row in rows:
        cell = grouped.setdefault((row["robot"], row["evaluated_with"]), {})
        cell.setdefault(int(row["seed"]), []).append([float(row[m]) for m in _METRICS])
    return {key: {seed: np.mean(values, axis=0) for seed, values in seeds.items()}
            for key, seeds in grouped.items()}


def cross_play_matrix(config: CrossPlayConfig, rows: list[dict[str, str]],
                      responses: dict[str, float | None] | None = None,
                      ) -> list[dict[str, Any]]:
    """One entry per robot (the greedy one first) and evaluation human: mean ± std over seeds
    of the per-seed means (the rows of ``matrix.csv``); cells with no rows are left out.
    ``responses``: per human's label the makespan of the robot's best response beside it
    (None: none), giving each entry's ``best_response`` and ``gap_to_best_response``."""
    responses = responses or {}
    per_seed = _per_seed(rows)
    invalid: dict[tuple[str, str], int] = {}
    for row in rows:
        key = (row["robot"], row["evaluated_with"])
        invalid[key] = invalid.get(key, 0) + int(row["invalid_actions"])
    heldout = {s.label for s in config.heldout_humans}
    table = []
    for robot in (GREEDY, *(s.label for s in config.train_humans)):
        for human in (s.label for s in config.evaluated):
            seeds = per_seed.get((robot, human))
            if not seeds:
                continue
            means = np.array(list(seeds.values()))
            entry: dict[str, Any] = {"trained_with": robot, "evaluated_with": human,
                                     "heldout": human in heldout, "seeds": len(seeds)}
            for i, metric in enumerate(_METRICS):
                entry[metric] = float(means[:, i].mean())
                entry[f"{metric}_std"] = float(means[:, i].std())
            entry["invalid_actions"] = invalid[(robot, human)]
            response = responses.get(human)
            entry["best_response"] = response
            entry["gap_to_best_response"] = None if response is None else \
                entry["makespan"] - response
            table.append(entry)
    return table


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _shown(value: float | None, digits: int = 2, sign: bool = False) -> str:
    if value is None:
        return "n/a"
    return f"{value:+.{digits}f}" if sign else f"{value:.{digits}f}"


def own_partner_summary(config: CrossPlayConfig, table: list[dict[str, Any]],
                        ) -> list[dict[str, Any]]:
    """Per trained robot: mean makespan beside its own training human, beside the other
    training humans and beside the held-out humans, each also as the difference to the greedy
    robot beside the same humans (which removes how fast the humans themselves are)."""
    cell = {(r["trained_with"], r["evaluated_with"]): r["makespan"] for r in table}
    train = [s.label for s in config.train_humans]
    heldout = [s.label for s in config.heldout_humans]
    summary = []
    for robot in train:
        groups = {"own": [robot], "other": [h for h in train if h != robot], "heldout": heldout}
        entry: dict[str, Any] = {"robot": robot}
        for group, humans in groups.items():
            pairs = [(cell[(robot, h)], cell.get((GREEDY, h))) for h in humans
                     if (robot, h) in cell]
            entry[group] = _mean([m for m, _ in pairs])
            entry[f"{group}_vs_greedy"] = _mean([m - g for m, g in pairs if g is not None])
        summary.append(entry)
    return summary


def _matrix_lines(config: CrossPlayConfig, table: list[dict[str, Any]], metric: str,
                  ids: dict[str, str], digits: int,
                  reference: dict[str, str] | None = None) -> list[str]:
    """One matrix: a row per robot, a column per human; ``reference``: a first row (its
    label, then its text per human's label)."""
    cells = {(r["trained_with"], r["evaluated_with"]): r for r in table}
    humans = [s.label for s in config.evaluated]
    lines = _matrix_head(config, ids, "robot trained beside")
    if reference is not None:
        lines.append(f"| {reference['']} | " + " | ".join(reference[h] for h in humans) + " |")
    for robot in (*(s.label for s in config.train_humans), GREEDY):
        shown = []
        for human in humans:
            r = cells.get((robot, human))
            if r is None:
                text = "n/a"
            elif r["seeds"] == 1:  # no spread to show
                text = f"{r[metric]:.{digits}f}"
            else:
                text = f"{r[metric]:.{digits}f} ± {r[f'{metric}_std']:.{digits}f}"
            shown.append(f"**{text}**" if robot == human and r is not None else text)
        name = "greedy robot (untrained)" if robot == GREEDY else ids[robot]
        lines.append(f"| {name} | " + " | ".join(shown) + " |")
    return lines


def _matrix_head(config: CrossPlayConfig, ids: dict[str, str], corner: str) -> list[str]:
    heldout = {s.label for s in config.heldout_humans}
    header = [f"{ids[s.label]}{' †' if s.label in heldout else ''}" for s in config.evaluated]
    return [f"| {corner} | " + " | ".join(header) + " |", "|---|" + "---|" * len(header)]


def _gap_lines(config: CrossPlayConfig, table: list[dict[str, Any]], ids: dict[str, str],
               ) -> list[str]:
    """The matrix of each robot's mean makespan minus the best response beside each human."""
    cells = {(r["trained_with"], r["evaluated_with"]): r for r in table}
    lines = _matrix_head(config, ids, "robot")
    for robot in (*(s.label for s in config.train_humans), GREEDY):
        shown = []
        for spec in config.evaluated:
            r = cells.get((robot, spec.label))
            gap = None if r is None else r["gap_to_best_response"]
            text = "n/a" if gap is None else f"{gap:+.2f}"
            shown.append(f"**{text}**" if robot == spec.label and gap is not None else text)
        name = "greedy robot" if robot == GREEDY else ids[robot]
        lines.append(f"| {name} | " + " | ".join(shown) + " |")
    return lines


def _response_text(found: dict[str, Any]) -> str:
    """A best response's cell: its makespan, ``*`` where not proven, its sample size."""
    response = found.get("best_response")
    if response is None:
        return "n/a"
    text = f"{response['makespan']:.2f}" + ("" if response["optimal"] else "*")
    return text + (f" (K={response['samples']})" if response["samples"] else "")


def write_cross_play_report(out: Path) -> Path:
    """``report.md`` and ``matrix.csv`` from the trials in ``out`` that are complete under the
    configuration ``cross_play.json`` records."""
    facts = json.loads((out / RECORD).read_text(encoding="utf-8"))
    config = read_config(out)
    trials = config.trials()
    complete = [t for t in trials if runner.is_complete(out, t)]
    missing = [t.name for t in trials if t not in complete]
    logs, ignored = runner.recorded_logs(out, lambda _, rows: rows,
                                         names=[t.name for t in complete], columns=COLUMNS)
    rows = [row for log in logs for row in log]
    folder = terminal_safe(str(out / "trials"))
    if not rows:
        raise StudyError(f"{terminal_safe(str(out))}: no cross-play trial results in {folder}")
    if missing or ignored:
        warnings.warn(f"{folder}: {len(missing)} trial(s) not complete under the recorded "
                      "configuration are left out of the report: "
                      + ", ".join([*missing, *ignored][:5]), stacklevel=2)
    found = facts.get("best_responses") or best_responses(config)
    responses = {label: None if entry.get("best_response") is None
                 else float(entry["best_response"]["makespan"])
                 for label, entry in found.items()}
    table = cross_play_matrix(config, rows, responses)
    write_csv(out / "matrix.csv", MATRIX_COLUMNS, table)

    problem = load_problem(config.problem)
    ids = {s.label: f"H{i + 1}" for i, s in enumerate(config.evaluated)}
    records = [runner.vouched_record(runner.trial_paths(out, t)[0]) or {} for t in complete]
    compute = sum(float(r.get("wall_time_s", 0.0)) for r in records)
    rules = config.rules.label()
    lines = [
        f"# Cross-play: {markdown_text(problem.name)}",
        "",
        f"{counted(len(config.seeds), 'seed')}; per seed and training human a robot trained "
        f"for {counted(config.robot_steps, 'step')} on `RobotAssist-v0` beside that human "
        f"(MaskablePPO), then played {counted(config.episodes, 'evaluation episode')} beside "
        "every human below "
        f"({'stochastic' if config.rules.stochastic else 'deterministic'} task times; {rules}). "
        "Every robot played the same episodes (episode seed 10000 · seed + episode). "
        "Cells: mean ± std over seeds of the per-seed means (the mean alone for one "
        "seed); rows: the human the robot trained "
        "beside; columns: the human it played beside; **bold**: its own training human; "
        "† held-out: no robot trained beside that human. The greedy robot (critical path "
        "first, untrained) is the reference row.",
        "",
        "## Humans",
        "",
        "| id | model and options | role |",
        "|---|---|---|",
    ]
    heldout = {s.label for s in config.heldout_humans}
    for spec in config.evaluated:
        role = "held out" if spec.label in heldout else "trained beside"
        lines.append(f"| {ids[spec.label]} | `{terminal_safe(spec.label)}` | {role} |")
    reference = {"": "*best response (reference)*",
                 **{s.label: _response_text(found.get(s.label, {})) for s in config.evaluated}}
    for title, metric, digits in (("Makespan [t.u.]", "makespan", 2),
                                  ("Unwanted rate", "unwanted", 2),
                                  ("Peak fatigue", "peak_fatigue", 3)):
        lines += ["", f"## {title}", "", *_matrix_lines(
            config, table, metric, ids, digits,
            reference if metric == "makespan" else None)]
    notes = [f"{ids[s.label]}: {markdown_text(found[s.label]['note'])}"
             for s in config.evaluated if found.get(s.label, {}).get("note")]
    lines += [
        "", "## Gap to the best response [t.u.]", "",
        "Each robot's mean makespan minus the robot's best response beside that human "
        "(`hrc-asp solve --team --robot-only`: the best any robot can do beside it, the "
        "human choosing by its own model; deterministic times; beside a stochastic human the "
        "best robot acting on what it observes over K sampled episodes, its mean, which are "
        "not the evaluation's episodes, so a gap can be negative; `*`: not proven optimal "
        "within the time limit). What a robot leaves beside a human is this gap, not its "
        "distance to the team optimum.", "", *_gap_lines(config, table, ids)]
    if notes:
        lines += ["", "No best response: " + "; ".join(notes) + "."]
    summary = own_partner_summary(config, table)
    lines += [
        "", "## Own partner vs other partners", "",
        "Mean makespan of each trained robot beside its own training human, beside the other "
        "training humans and beside the held-out humans; \"vs greedy\" is the same mean of the "
        "difference to the greedy robot beside the same humans (negative: the trained robot is "
        "quicker), which takes out how fast the humans themselves work.", "",
        "| robot trained beside | own | others | held out | own vs greedy | others vs greedy "
        "| held out vs greedy |", "|---|---|---|---|---|---|---|"]
    for entry in summary:
        lines.append(f"| {ids[entry['robot']]} | {_shown(entry['own'])} | "
                     f"{_shown(entry['other'])} | {_shown(entry['heldout'])} | "
                     f"{_shown(entry['own_vs_greedy'], sign=True)} | "
                     f"{_shown(entry['other_vs_greedy'], sign=True)} | "
                     f"{_shown(entry['heldout_vs_greedy'], sign=True)} |")
    overall = {key: _mean([e[key] for e in summary if e[key] is not None])
               for key in ("own_vs_greedy", "other_vs_greedy", "heldout_vs_greedy")}
    lines += ["", _verdict(overall), *_best_lines(config, table, ids)]
    lines += ["", f"Compute: {compute / 60:.1f} min over {counted(len(complete), 'trial')} "
              f"(last pass: {counted(facts.get('ran', 0), 'trial')} in "
              f"{float(facts.get('wall_time_s', 0)) / 60:.1f} min on "
              f"{counted(facts.get('jobs', 1), 'worker')}).", "",
              "Command:", "", "```sh", config.command(), "```"]
    write_atomically(out / "report.md", "\n".join(lines) + "\n")
    return out / "report.md"


def _verdict(overall: dict[str, float | None]) -> str:
    """One sentence on how the trained robots' margin over the greedy robot changes away
    from their own partner."""
    own, other, held = (overall[k] for k in ("own_vs_greedy", "other_vs_greedy",
                                             "heldout_vs_greedy"))
    if own is None:
        return ""
    text = (f"Averaged over the trained robots, the makespan minus the greedy robot's is "
            f"{own:+.2f} t.u. beside their own training human")
    if other is not None:
        text += f", {other:+.2f} beside the other training humans"
    if held is not None:
        text += f" and {held:+.2f} beside the held-out humans"
    worst = max((v for v in (other, held) if v is not None), default=None)
    if worst is None:
        return text + "."
    change = worst - own
    if change > 0:
        return text + (f": away from their own partner the robots lose up to {change:.2f} "
                       "t.u. of their margin.")
    return text + ": the robots keep their margin away from their own partner."


def _best_lines(config: CrossPlayConfig, table: list[dict[str, Any]],
                ids: dict[str, str]) -> list[str]:
    """Which robots are quickest beside each human (all of them on a tie), and whether the
    one trained there is among them."""
    best: list[str] = []
    own_wins = 0
    train = {s.label for s in config.train_humans}
    for spec in config.evaluated:
        column = [r for r in table if r["evaluated_with"] == spec.label]
        if not column:
            continue
        quickest = min(r["makespan"] for r in column)
        winners = [r["trained_with"] for r in column if r["makespan"] <= quickest + 1e-9]
        names = ", ".join("greedy" if w == GREEDY else ids[w] for w in winners)
        best.append(f"{ids[spec.label]}: {names} ({quickest:.2f})")
        own_wins += spec.label in train and spec.label in winners
    return ["", f"Quickest robot beside each human: {'; '.join(best)}. The robot trained beside "
            f"a training human is among the quickest beside it in {own_wins} of {len(train)} "
            "columns."]
