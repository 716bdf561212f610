"""The team study's report: makespan, unwanted rate, fatigue, rests and conflicts of every
team, mean ± std over seeds, its gaps to the exact team optimum and to the robot's best
response beside the study's human, and Gantt charts of the trained teams (and of the optimum)
with the human's fatigue under them."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.experiments import runner
from hrc_asp.experiments.teams.config import OPTIMUM_TIME_LIMIT
from hrc_asp.experiments.teams.trial import METHODS, recorded_results, trial_log
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import counted, markdown_text, write_atomically, write_csv
from hrc_asp.problem.io import load_problem

_MEANS = ("makespan", "unwanted", "peak_fatigue", "conflicts", "fatigue_violation", "rests")


def summarize_hrc(rows: list[dict[str, Any]], optimum: float | None = None,
                  by: str = "seed", best_response: float | None = None) -> list[dict[str, Any]]:
    """Per method: mean ± std over seeds of the per-seed means.

    ``violations`` is the share of episodes whose peak fatigue passed the human's limit,
    ``rests`` the constraint's rests per episode; with the team ``optimum``'s makespan given,
    ``gap``/``gap_std`` are over seeds of the per-seed mean makespan minus it, and with the
    robot's ``best_response`` makespan ``response_gap``/``response_gap_std`` likewise.
    ``by="episode"`` groups by episode instead (mean ± std over the episodes of one seed;
    ``seeds`` then counts the episodes).
    """
    table = []
    for method in METHODS:
        per_seed: dict[str, list[list[float]]] = {}
        for row in rows:
            if row["method"] == method:
                values = per_seed.setdefault(row[by], [[] for _ in _MEANS])
                for column, value in zip(values, _MEANS, strict=True):
                    column.append(float(row[value]))
        if not per_seed:
            continue
        means = np.array([[np.mean(v) for v in values] for values in per_seed.values()])
        invalid = sum(int(r["invalid_actions"]) for r in rows if r["method"] == method)
        entry = {"method": method, "seeds": len(per_seed),
                 "makespan": means[:, 0].mean(), "makespan_std": means[:, 0].std(),
                 "unwanted": means[:, 1].mean(), "unwanted_std": means[:, 1].std(),
                 "peak_fatigue": means[:, 2].mean(), "peak_fatigue_std": means[:, 2].std(),
                 "invalid_actions": invalid,
                 "conflicts": means[:, 3].mean(), "conflicts_std": means[:, 3].std(),
                 "violations": means[:, 4].mean(), "violations_std": means[:, 4].std(),
                 "rests": means[:, 5].mean(), "rests_std": means[:, 5].std()}
        if optimum is not None:
            gaps = means[:, 0] - optimum
            entry.update(gap=gaps.mean(), gap_std=gaps.std())
        if best_response is not None:
            gaps = means[:, 0] - best_response
            entry.update(response_gap=gaps.mean(), response_gap_std=gaps.std())
        table.append(entry)
    return table


def summary_table(table: list[dict[str, Any]], *, gap: bool, heading: str = "team",
                  label: str = "method", response_gap: bool = False,
                  reference: dict[str, Any] | None = None) -> list[str]:
    """The markdown lines of :func:`summarize_hrc`'s ``table``: one row per entry, named by its
    ``label`` key under ``heading``; with ``gap`` (``response_gap``), the column of the gap to
    the optimum (to the best response), ``n/a`` for an entry without one; with the best
    response's :func:`reference_entry` as ``reference``, its row first."""
    lines = [f"| {heading} | makespan [t.u.] |" + (" gap to optimum [t.u.] |" if gap else "")
             + (" gap to best response [t.u.] |" if response_gap else "")
             + " unwanted rate | fatigue violations | peak fatigue | rests | conflicts "
               "| invalid actions |",
             "|---|---|" + ("---|" if gap else "") + ("---|" if response_gap else "")
             + "---|---|---|---|---|---|"]
    if reference is not None:
        lines.append(_reference_row(reference, gap=gap, response_gap=response_gap))
    for r in table:
        shown_gap = f"{r['gap']:.2f} ± {r['gap_std']:.2f} | " if "gap" in r else "n/a | "
        shown_response = f"{r['response_gap']:.2f} ± {r['response_gap_std']:.2f} | " \
            if "response_gap" in r else "n/a | "
        lines.append(f"| {r[label]} | {r['makespan']:.2f} ± {r['makespan_std']:.2f} | "
                     + (shown_gap if gap else "") + (shown_response if response_gap else "")
                     + f"{r['unwanted']:.2f} ± {r['unwanted_std']:.2f} | "
                     f"{r['violations']:.2f} ± {r['violations_std']:.2f} | "
                     f"{r['peak_fatigue']:.3f} ± {r['peak_fatigue_std']:.3f} | "
                     f"{r['rests']:.2f} ± {r['rests_std']:.2f} | "
                     f"{r['conflicts']:.2f} ± {r['conflicts_std']:.2f} | "
                     f"{r['invalid_actions']} |")
    return lines


def reference_entry(response: dict[str, Any], optimum: dict[str, Any] | None,
                    ) -> dict[str, Any]:
    """The best response's row of :func:`summary_table`: its makespan (the mean over its
    episodes), gap to the optimum, unwanted rate and peak fatigue."""
    entry = {"label": "*best response (robot beside this human)*",
             "makespan": float(response["makespan"]),
             "unwanted": response["unwanted"] / (response["samples"] or 1),
             "peak_fatigue": float(response["peak_fatigue"])}
    if optimum is not None:
        entry["gap"] = entry["makespan"] - float(optimum["makespan"])
    return entry


def _reference_row(reference: dict[str, Any], *, gap: bool, response_gap: bool) -> str:
    shown_gap = f"{reference['gap']:.2f} | " if "gap" in reference else "n/a | "
    return (f"| {reference['label']} | {reference['makespan']:.2f} | "
            + (shown_gap if gap else "") + ("0.00 | " if response_gap else "")
            + f"{reference['unwanted']:.2f} | n/a | {reference['peak_fatigue']:.3f} | n/a | "
              "n/a | 0 |")


def best_response_lines(response: dict[str, Any] | None, note: str | None,
                        stochastic: bool) -> list[str]:
    """The report's paragraph on the robot's best response beside the study's human."""
    if response is None:
        return [f"Best response: {markdown_text(note or 'none: not computed')} (no column of "
                "the gap to it)."]
    proof = ("proven optimal" if response["samples"] is None else
             f"optimal for its {response['samples']} sampled episodes") if response["optimal"] \
        else (f"not proven optimal within {OPTIMUM_TIME_LIMIT:g} s; lower bound "
              f"{response['lower_bound']:.2f} t.u.")
    what = "makespan" if response["samples"] is None else \
        f"mean makespan over {response['samples']} sampled episodes"
    return [f"Best response: **{response['makespan']:.2f} t.u.** ({what}; {proof}; "
            f"{response['unwanted']} unwanted; {response['nodes']} nodes searched): the best "
            "a robot alone can do beside this human, who still chooses by its own model "
            "(`hrc-asp solve --team --robot-only`)"
            + (", with deterministic (expected) task times." if stochastic else ".")
            + ("" if response["samples"] is None else
               " Its sampled episodes are not the evaluation's, so a gap to it can be "
               "negative.")
            + " A robot learner is measured by its gap to it; the rest of the gap to the team "
              "optimum is the human's choices, which no robot can change."]


def start_order(schedule: dict[str, list[list[float]]]) -> str:
    """The tasks of a team schedule in the order they start, each marked with its agent's
    initial (the human's first at a common start)."""
    works = [(float(start), agent != "human", tid, agent[:1])
             for agent, rows in schedule.items() for tid, start, _ in rows]
    return " ".join(f"{tid}{initial}" for _, _, tid, initial in sorted(works))


def _figure(save_gantt: Callable[..., Path], path: Path, schedule: dict[str, Any], title: str,
            fatigue: list[list[float]] | None, limit: float | None) -> None:
    """One Gantt chart of the report (the human's fatigue under it when recorded)."""
    end = max((e for rows_ in schedule.values() for _, _, e in rows_), default=0.0)
    save_gantt(path, {agent: [tuple(x) for x in rows_] for agent, rows_ in schedule.items()},
               f"{title}: makespan {end:.1f} t.u.", end,
               fatigue=None if fatigue is None else [tuple(p) for p in fatigue],
               fatigue_limit=limit)


def optimum_fatigue(config: dict[str, Any], problem: Any, optimum: dict[str, Any],
                    ) -> tuple[list[list[float]] | None, float | None]:
    """The human's fatigue trace along the optimum's schedule (its joint actions replayed in
    the team dynamics, as the search reset them) and the human's fatigue limit."""
    from hrc_asp.humans import make_human
    from hrc_asp.mdp.team import TeamAssembly

    human = make_human(config["human_model"], problem, **config["human_options"])
    team = TeamAssembly(problem, human, TeamRules.from_dict(config).deterministic())
    team.reset(np.random.default_rng(0))
    limit = human.fatigue_limit
    for action in optimum.get("actions") or []:
        team.step(action)
    if not team.finished:
        return None, limit
    return [list(point) for point in team.fatigue_trace], limit


def _optimum_lines(optimum: dict[str, Any] | None, note: str | None, stochastic: bool,
                   ) -> list[str]:
    """The report's paragraph on the exact team optimum."""
    if optimum is None:
        return [f"Exact team optimum: {markdown_text(note or 'none: not computed')} "
                "(no gap column)."]
    proof = "proven optimal" if optimum["optimal"] else (
        f"not proven optimal within {OPTIMUM_TIME_LIMIT:g} s; lower bound "
        f"{optimum['lower_bound']:.2f} t.u.")
    return [f"Exact team optimum: **{optimum['makespan']:.2f} t.u.** ({proof}; peak fatigue "
            f"{optimum['peak_fatigue']:.3f}; {optimum['nodes']} nodes searched); start order "
            f"{start_order(optimum['schedule'])} (h: human, r: robot)"
            + (". It is the optimum with deterministic (expected) task times; the episodes "
               "drew stochastic ones." if stochastic else "."),
            "The optimum chooses the human's tasks too: it is the best any team could do "
            "under these dynamics, so a team's gap to it is not the robot's alone."]


def write_hrc_report(out: Path) -> Path:
    """``report.md``, ``summary.csv`` and Gantt charts from the trials in ``out``."""
    from hrc_asp.envs.gantt import save_gantt

    facts = json.loads((out / "hrc_study.json").read_text())
    config = facts["config"]
    seeds = tuple(config["seeds"])
    rows, ignored = recorded_results(out, seeds)
    runner.require_logs(out, rows, ignored, kind="HRC trial")
    optimum = facts.get("optimum")
    response = facts.get("best_response")
    table = summarize_hrc(rows, None if optimum is None else float(optimum["makespan"]),
                          best_response=None if response is None
                          else float(response["makespan"]))
    problem = load_problem(config["problem"])
    human = config["human_model"] or problem.human_options.get("model", "preference")
    rules = TeamRules.from_dict(config)
    gap = optimum is not None
    lines = [
        f"# Human-robot study: {markdown_text(problem.name)}, {markdown_text(str(human))} human",
        "",
        f"{counted(len(seeds), 'seed')}; per seed the robot trained for "
        f"{counted(config['robot_steps'], 'step')} on "
        f"`RobotAssist-v0` and the shared pair policy for {counted(config['joint_steps'], 'step')} "
        "(SuperSuit + MaskablePPO; steps of all agent slots together); "
        f"{counted(config['episodes'], 'evaluation episode')} per team and "
        f"seed ({'stochastic' if rules.stochastic else 'deterministic'} task times). "
        "Mean ± std over seeds of the per-seed means; unwanted is the share of assemblies "
        "the human judged unwanted; violations the share whose peak fatigue passed the "
        "human's limit; rests: times per episode the fatigue constraint stopped the team for "
        "a rest; conflicts: times per episode both picked the same task; gap to optimum: "
        "makespan minus the exact team optimum, the best *wanted* assembly of robot and "
        "human together, over every episode (an unwanted assembly can be quicker, so a gap "
        "can be negative); gap to best response: makespan minus the robot's best response "
        "beside this human, what the robot itself leaves (its gap to the optimum less the "
        "share the human's own choices cost; the pair, which chooses the human's tasks too, "
        "can beat it).",
        "",
        rules.description(),
        "",
        *_optimum_lines(optimum, facts.get("optimum_note"), rules.stochastic),
        "",
        *best_response_lines(response, facts.get("best_response_note", "none: not computed "
                                                 "(a study record from before it)"),
                             rules.stochastic),
        "",
        *summary_table(table, gap=gap, response_gap=response is not None,
                       reference=None if response is None else
                       reference_entry(response, optimum)),
    ]
    # The Gantt charts: the first seed whose trial is recorded (its rows were read above).
    shown, record = next((s, r) for s in seeds
                         if (r := runner.vouched_record(trial_log(out, s))) is not None)
    lines += ["", f"Wall time: {facts['wall_time_s'] / 60:.1f} min for "
              f"{counted(facts['ran'], 'seed')} on {counted(facts['jobs'], 'worker')}.", ""]
    if optimum is not None:
        trace, limit = optimum_fatigue(config, problem, optimum)
        _figure(save_gantt, out / "figures" / "gantt_optimum.png", optimum["schedule"],
                "exact team optimum (deterministic times)", trace, limit)
        lines += ["## Gantt chart of the exact team optimum", "",
                  "![exact team optimum](figures/gantt_optimum.png)", ""]
    lines += [f"## Gantt charts (seed {shown}, first evaluation episode)", ""]
    traces = record.get("fatigue_episode_0", {})
    limits = record.get("fatigue_limit_episode_0", {})
    for method in ("trained pair", "trained robot", "human alone"):
        schedule = record["gantt_episode_0"].get(method)
        if schedule is None:
            continue
        slug = method.replace(" ", "_")
        _figure(save_gantt, out / "figures" / f"gantt_{slug}.png", schedule, method,
                traces.get(method), limits.get(method))
        lines.append(f"![{method}](figures/gantt_{slug}.png)")
    text = "\n".join(lines) + "\n"
    write_atomically(out / "report.md", text)
    write_csv(out / "summary.csv", list(table[0]), table)
    return out / "report.md"
