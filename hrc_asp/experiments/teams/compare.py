"""Side-by-side tables of HRC studies that differ in the team dynamics (e.g. penalty vs constraint).

Each study folder is one written by ``hrc-asp hrc-study`` (its ``hrc_study.json`` and the
``summary.csv`` of its report). The studies must be comparable: the same problem, human model
(and options), task-time setting (and spread) and number of seeds; what may differ is the
rest of the team's rules (:class:`~hrc_asp.mdp.rules.TeamRules`: the conflict rule, the
fatigue limit as verdict or constraint) and the budgets (the report names each budget that
differs, with its value in every study). For every team the table gives each
study's makespan, unwanted rate, fatigue-violation rate, peak fatigue, constraint rests
and gap to the exact team optimum, mean ± std over seeds, side by side.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hrc_asp.errors import StudyError
from hrc_asp.experiments.teams.trial import METHODS
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.output import counted, markdown_text, terminal_safe, write_atomically
from hrc_asp.problem.io import load_problem

#: What must agree between compared studies (a key of their config).
SAME = ("problem", "human_model", "human_options", "stochastic")
#: The budgets that may differ (a key of their config), as the report names them.
BUDGETS = {"robot_steps": "robot training steps", "joint_steps": "pair training steps",
           "episodes": "evaluation episodes per team and seed"}
#: The compared quantities: (summary.csv column, table heading, digits).
QUANTITIES = (("makespan", "makespan [t.u.]", 2), ("unwanted", "unwanted rate", 2),
              ("violations", "fatigue violations", 2), ("peak_fatigue", "peak fatigue", 3),
              ("rests", "rests", 2), ("gap", "gap to optimum [t.u.]", 2))


def read_study(folder: Path) -> tuple[dict[str, Any], dict[str, dict[str, str]]]:
    """A study folder's ``hrc_study.json`` facts and its summary rows by team; a missing or
    garbled folder raises :class:`StudyError` naming it."""
    folder = Path(folder)
    name = terminal_safe(str(folder))
    facts_file, summary_file = folder / "hrc_study.json", folder / "summary.csv"
    for path in (facts_file, summary_file):
        if not path.is_file():
            raise StudyError(f"{name}: not an HRC study folder (no {path.name}; run "
                             "'hrc-asp hrc-study' with --out there)")
    try:
        facts = json.loads(facts_file.read_text(encoding="utf-8"))
        with summary_file.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, ValueError, csv.Error) as error:
        raise StudyError(f"{name}: unreadable HRC study ({error})") from None
    config = facts.get("config") if isinstance(facts, dict) else None
    if not isinstance(config, dict) or not isinstance(config.get("seeds"), list) \
            or any(key not in config for key in (*SAME, *BUDGETS)):
        raise StudyError(f"{name}: hrc_study.json is not an HRC study record")
    table = {row.get("method"): row for row in rows}
    missing = [c for c, _, _ in QUANTITIES if c != "gap" and rows and c not in rows[0]]
    if not rows or None in table or missing:
        raise StudyError(f"{name}: summary.csv is not an HRC study summary"
                         + (f" (no {', '.join(missing)} column; rerun the study)"
                            if missing else ""))
    return facts, table


def _cell(row: dict[str, str] | None, column: str, digits: int) -> str:
    if row is None or not row.get(column):
        return "n/a"
    try:
        mean, std = float(row[column]), float(row.get(f"{column}_std") or 0.0)
    except ValueError:
        return "n/a"
    if not math.isfinite(mean):
        return "n/a"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _code(text: str) -> str:
    """``text`` as a markdown code span (backticks and line breaks taken out)."""
    return "`" + terminal_safe(text).replace("`", "'").replace("\n", " ") + "`"


def budget_lines(names: Sequence[str], configs: Sequence[dict[str, Any]]) -> list[str]:
    """The report's line on the studies' budgets: what every study shares, and a warning that
    names each budget that differs with its value in every study."""
    differ = [key for key in BUDGETS if len({str(c[key]) for c in configs}) > 1]
    same = "; ".join(f"{BUDGETS[key]} {configs[0][key]}" for key in BUDGETS if key not in differ)
    if not differ:
        return [f"Budgets, the same in every study: {same}."]
    values = "; ".join(f"{BUDGETS[key]} " + ", ".join(
        f"{c[key]} ({name})" for name, c in zip(names, configs, strict=True)) for key in differ)
    return [f"**The studies differ in their budgets** ({values}), so a difference below may "
            "come from the budget as much as from the rules."
            + (f" The same in every study: {same}." if same else "")]


def compare_hrc_studies(folders: Sequence[Path], labels: Sequence[str] | None = None,
                        ) -> str:
    """The markdown comparison of two or more HRC study folders (see the module docstring).

    :param labels: one name per folder (default: the folders' names).
    """
    if len(folders) < 2:
        raise StudyError("hrc-compare needs at least two study folders")
    labels = list(labels) if labels else [Path(f).name or str(f) for f in folders]
    if len(labels) != len(folders):
        raise StudyError(f"{len(labels)} label(s) for {len(folders)} study folders: give one "
                         "--label per folder, or none")
    studies = [read_study(Path(f)) for f in folders]
    first = studies[0][0]["config"]
    for folder, (facts, _) in zip(folders[1:], studies[1:], strict=True):
        config = facts["config"]
        differ = [key for key in SAME if config[key] != first[key]]
        spread = TeamRules.from_dict(config).std_fraction
        if config["stochastic"] and spread != TeamRules.from_dict(first).std_fraction:
            differ.append("std_fraction")
        if len(config["seeds"]) != len(first["seeds"]):
            differ.append("number of seeds")
        if differ:
            raise StudyError(f"{terminal_safe(str(folder))}: not comparable with "
                             f"{terminal_safe(str(folders[0]))} (different "
                             f"{', '.join(differ)})")
    names = [markdown_text(label) for label in labels]
    model = first["human_model"] or load_problem(first["problem"]).human_options.get(
        "model", "preference")
    options = ", ".join(f"{key}={value}" for key, value in sorted(first["human_options"].items()))
    human = _code(str(model)) + " human" + (f" ({_code(options)})" if options else "")
    lines = [f"# HRC studies compared: {markdown_text(str(first['problem']))}, {human}", "",
             f"{counted(len(first['seeds']), 'seed')} each; mean ± std over seeds of the "
             "per-seed means (violations: share of episodes whose peak fatigue passed the "
             "human's limit; rests: constraint rests per episode; gap: makespan minus the exact "
             "team optimum of that study's dynamics).", ""]
    for name, (facts, _) in zip(names, studies, strict=True):
        optimum = facts.get("optimum")
        best = "no optimum" if not optimum else (
            f"optimum {optimum['makespan']:.2f} t.u."
            + ("" if optimum.get("optimal") else " (not proven)"))
        lines.append(f"- **{name}**: {TeamRules.from_dict(facts['config']).label()}; {best}")
    lines += ["", *budget_lines(names, [facts["config"] for facts, _ in studies])]
    for method in METHODS:
        if not any(method in table for _, table in studies):
            continue
        lines += ["", f"## {method}", "", "| | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for column, heading, digits in QUANTITIES:
            cells = [_cell(table.get(method), column, digits) for _, table in studies]
            lines.append(f"| {heading} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_hrc_comparison(folders: Sequence[Path], out: Path,
                         labels: Sequence[str] | None = None) -> Path:
    """Write :func:`compare_hrc_studies`' markdown to ``out`` (atomically)."""
    write_atomically(Path(out), compare_hrc_studies(folders, labels))
    return Path(out)
