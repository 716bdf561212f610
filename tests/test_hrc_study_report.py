"""The HRC study's fatigue columns, exact team optimum and gap, and ``hrc-compare``."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from hrc_asp.cli import main
from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.teams import (
    METHODS,
    HRCStudyConfig,
    compare_hrc_studies,
    is_complete,
    run_hrc_study,
    study_optimum,
    write_hrc_report,
)
from hrc_asp.humans.fatigue import over_limit
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.solver.team import solve_team

TINY = {"seeds": (0,), "robot_steps": 64, "joint_steps": 64, "episodes": 2}


def rows_of(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def penalty(tmp_path_factory):
    out = tmp_path_factory.mktemp("hrc") / "penalty"
    config = HRCStudyConfig(**TINY)
    run_hrc_study(config, out, jobs=1)
    write_hrc_report(out)
    return config, out


def test_fatigue_columns_are_recorded(penalty):
    _, out = penalty
    rows = rows_of(out / "trials" / "seed00.csv")
    assert len(rows) == len(METHODS) * TINY["episodes"]
    limit = 0.4  # the airplane's fatigued human
    for row in rows:
        assert row["fatigue_violation"] == str(int(float(row["peak_fatigue"]) > limit))
        assert row["rests"] == "0"  # a verdict, not a constraint: the team never rests
    # by hand: the human alone does the best wanted sequence without a break
    alone = next(r for r in rows if r["method"] == "human alone")
    assert float(alone["peak_fatigue"]) > limit and alone["fatigue_violation"] == "1"
    assert alone["unwanted"] == "1"  # the fatigued human's own verdict agrees
    assert over_limit(0.41, 0.4) and not over_limit(0.4, 0.4)
    assert not over_limit(5.0, None)
    record = json.loads((out / "trials" / "seed00.json").read_text())
    trace = record["fatigue_episode_0"]["trained pair"]
    assert trace[0] == [0.0, 0.0] and len(trace) > 2
    assert record["fatigue_limit_episode_0"]["greedy robot"] == limit


def test_the_gap_is_makespan_minus_the_exact_optimum(penalty):
    _, out = penalty
    facts = json.loads((out / "hrc_study.json").read_text())
    optimum = facts["optimum"]
    assert optimum == solve_team("airplane", time_limit=60).to_dict() | {
        "nodes": optimum["nodes"], "wall_time_s": optimum["wall_time_s"]}
    assert optimum["optimal"]
    for row in rows_of(out / "summary.csv"):
        assert float(row["gap"]) == pytest.approx(float(row["makespan"]) - optimum["makespan"])
        assert 0.0 <= float(row["violations"]) <= 1.0
    rows = rows_of(out / "trials" / "seed00.csv")
    summary = {r["method"]: r for r in rows_of(out / "summary.csv")}
    alone = [float(r["fatigue_violation"]) for r in rows if r["method"] == "human alone"]
    assert float(summary["human alone"]["violations"]) == pytest.approx(sum(alone) / len(alone))
    report = (out / "report.md").read_text()
    assert f"Exact team optimum: **{optimum['makespan']:.2f} t.u.** (proven optimal" in report
    assert "gap to optimum [t.u.]" in report and "fatigue violations" in report
    assert "Conflict rule: `redecide`" in report and "a **verdict**" in report
    assert (out / "figures" / "gantt_optimum.png").stat().st_size > 1000


def test_config_validation():
    with pytest.raises(ConfigurationError, match="conflict_rule"):
        HRCStudyConfig(rules=TeamRules(conflict_rule="coin flip"))
    with pytest.raises(ConfigurationError, match="fatigue_constraint"):
        HRCStudyConfig(rules=TeamRules(fatigue_constraint="yes"))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="rules must be a TeamRules"):
        HRCStudyConfig(rules="wait")  # type: ignore[arg-type]


def test_a_randomized_human_has_no_optimum():
    optimum, note = study_optimum(HRCStudyConfig(human_model="randomized", **TINY))
    assert optimum is None and "anew for each episode" in note


def test_the_constraint_reruns_and_compares(penalty, tmp_path, capsys):
    _, clean = penalty
    out = tmp_path / "constraint"
    shutil.copytree(clean, out)
    constrained = HRCStudyConfig(**TINY, rules=TeamRules(fatigue_constraint=True))
    assert not is_complete(out, constrained, 0)
    facts = run_hrc_study(constrained, out, jobs=1)
    assert facts["ran"] == 1 and facts["config"]["fatigue_constraint"] is True
    write_hrc_report(out)
    rows = rows_of(out / "trials" / "seed00.csv")
    alone = [r for r in rows if r["method"] == "human alone"]
    assert all(r["fatigue_violation"] == "0" and int(r["rests"]) > 0 for r in alone)
    assert "a hard **constraint**" in (out / "report.md").read_text()

    target = tmp_path / "compare.md"
    assert main(["hrc-compare", str(clean), str(out), "--label", "penalty",
                 "--label", "constraint", "--out", str(target)]) == 0
    text = target.read_text()
    assert "| | penalty | constraint |" in text and "## human alone" in text
    block = text.split("## human alone")[1].split("##")[0]
    assert "| fatigue violations | 1.00 ± 0.00 | 0.00 ± 0.00 |" in block
    assert "fatigue limit as constraint" in text and "verdict (penalty)" in text

    capsys.readouterr()
    assert main(["hrc-compare", str(clean), str(tmp_path / "missing"), "--out",
                 str(tmp_path / "x.md")]) == 2
    assert "missing: not an HRC study folder" in capsys.readouterr().err
    garbled = tmp_path / "garbled"
    shutil.copytree(clean, garbled)
    (garbled / "hrc_study.json").write_text("{not json")
    with pytest.raises(StudyError, match="garbled: unreadable HRC study"):
        compare_hrc_studies([clean, garbled])
    other = tmp_path / "other"
    shutil.copytree(clean, other)
    facts = json.loads((other / "hrc_study.json").read_text())
    facts["config"]["seeds"] = [0, 1]
    (other / "hrc_study.json").write_text(json.dumps(facts))
    with pytest.raises(StudyError, match=r"other: not comparable .*number of seeds"):
        compare_hrc_studies([clean, other])
    with pytest.raises(StudyError, match="one --label per folder"):
        compare_hrc_studies([clean, out], ["only one"])
    assert not (tmp_path / "x.md").exists()


def test_compare_says_where_the_budgets_differ_and_counts_in_words(penalty, tmp_path):
    _, clean = penalty
    assert "\n1 seed; per seed the robot trained for 64 steps" in (
        clean / "report.md").read_text()
    same = compare_hrc_studies([clean, clean], ["a", "b"])
    assert "1 seed each;" in same and "1 seeds" not in same
    assert ("Budgets, the same in every study: robot training steps 64; pair training steps "
            "64; evaluation episodes per team and seed 2.") in same
    longer = tmp_path / "longer"
    shutil.copytree(clean, longer)
    facts = json.loads((longer / "hrc_study.json").read_text())
    facts["config"].update(robot_steps=5000, episodes=20)
    (longer / "hrc_study.json").write_text(json.dumps(facts))
    text = compare_hrc_studies([clean, longer], ["short", "long"])
    assert ("**The studies differ in their budgets** (robot training steps 64 (short), 5000 "
            "(long); evaluation episodes per team and seed 2 (short), 20 (long))") in text
    assert "The same in every study: pair training steps 64." in text
