"""The best response (`solve_best_response`): against an exhaustive enumeration of the robot's
decisions through RobotAssist-v0, replays, the team optimum, time limits and the CLI."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

import hrc_asp
from hrc_asp.cli import main
from hrc_asp.envs.robot_assist import RobotAssistEnv
from hrc_asp.errors import ConfigurationError
from hrc_asp.humans import FatiguedHuman
from hrc_asp.mdp.rules import TeamRules
from hrc_asp.problem.parts import RobotSpec
from hrc_asp.solver import BestResponse, solve_best_response, solve_team

#: The roster humans whose choices never draw (checked exhaustively on the airplane).
DETERMINISTIC = ["fatigued", "fatigued-fast", "fatigued-slow", "fatigued-slow-recovery"]
#: The stochastic roster humans, with the sample size they are checked with.
STOCHASTIC = [("boltzmann-fatigued", {}, 4), ("adaptive", {}, 6)]


def observed(env: RobotAssistEnv) -> tuple:
    """What the robot has observed: every start with its agent and times, the done set, the
    clock, the human's fatigue."""
    team = env.team
    return (tuple(team.works), team.done_mask, team.clock, team.human.fatigue)


def enumerate_policies(envs: list[RobotAssistEnv]) -> tuple[int, float]:
    """The best (unwanted count, summed makespan) over every robot policy that gives the
    environments it cannot tell apart one action: each valid action is tried in all of
    them, the episodes then split by what the robot observes and each part is enumerated on
    its own (nothing pruned; one environment: every valid action sequence)."""
    best = (math.inf, math.inf)
    for action in np.flatnonzero(envs[0].action_masks()):
        done, parts = (0, 0.0), {}
        for env in envs:
            child = copy.deepcopy(env)
            _, _, terminated, truncated, info = child.step(int(action))
            assert not truncated
            if terminated:
                done = (done[0] + int(info["unwanted"]), done[1] + info["makespan"])
            else:
                parts.setdefault(observed(child), []).append(child)
        for part in parts.values():
            value = enumerate_policies(part)
            done = (done[0] + value[0], done[1] + value[1])
        best = min(best, done)
    return best


def started_envs(problem, model, options, seeds) -> list[RobotAssistEnv]:
    envs = []
    for seed in seeds:
        env = RobotAssistEnv(problem, human_model=model, human_options=options)
        env.reset(seed=seed)
        envs.append(env)
    return envs


def brute_force(problem, model, options, seeds) -> tuple[int, float]:
    """:func:`enumerate_policies` over the episodes of ``seeds`` (split by what the robot sees
    before its first decision)."""
    parts: dict[tuple, list[RobotAssistEnv]] = {}
    for env in started_envs(problem, model, options, seeds):
        parts.setdefault(observed(env), []).append(env)
    total = (0, 0.0)
    for part in parts.values():
        value = enumerate_policies(part)
        total = (total[0] + value[0], total[1] + value[1])
    return total


def replayed(problem, model, options, seed, actions) -> tuple[bool, float]:
    """(unwanted, makespan) of ``actions`` stepped in RobotAssist-v0 reset with ``seed``."""
    env = RobotAssistEnv(problem, human_model=model, human_options=options)
    env.reset(seed=seed)
    terminated = False
    for action in actions:
        assert not terminated
        _, _, terminated, _, info = env.step(action)
    assert terminated
    return bool(info["unwanted"]), float(info["makespan"])


def check_replays(result: BestResponse, problem, model, options) -> None:
    seeds = result.sample_seeds if result.samples is not None else [result.seed]
    assert len(result.actions) == len(seeds) == len(result.makespans)
    unwanted = 0
    for seed, actions, makespan in zip(seeds, result.actions, result.makespans, strict=True):
        bad, replay = replayed(problem, model, options, seed, actions)
        assert replay == pytest.approx(makespan, abs=1e-9)
        unwanted += bad
    assert unwanted == result.unwanted
    assert result.makespan == pytest.approx(np.mean(result.makespans))


# ---------------------------------------------------------------- exhaustive on the airplane
@pytest.mark.parametrize("model", DETERMINISTIC)
def test_beside_a_deterministic_human_it_is_the_exhaustive_optimum(airplane, model):
    result = solve_best_response(airplane, model)
    assert result.optimal and result.samples is None
    assert (result.unwanted, result.lower_bound, result.unwanted_lower_bound) == \
        (result.unwanted, result.makespan, result.unwanted)
    unwanted, makespan = brute_force(airplane, model, {}, [0])
    assert (result.unwanted, result.makespan) == (unwanted, pytest.approx(makespan, abs=1e-9))
    check_replays(result, airplane, model, {})


def test_beside_the_fatigued_human_the_trained_robot_makespan_is_the_best(airplane):
    # The trained robot's 47.71 t.u. beside the fatigued human is the robot's best: the gap
    # to the team optimum (45.00) is the human's choices, not the robot's.
    result = solve_best_response(airplane, "fatigued")
    assert result.makespan == pytest.approx(47.7125, abs=1e-4) and result.unwanted == 0
    assert solve_team(airplane, "fatigued").makespan == pytest.approx(45.0)


@pytest.mark.parametrize(("model", "options", "samples"), STOCHASTIC)
def test_beside_a_stochastic_human_it_is_the_best_non_anticipative_policy(airplane, model,
                                                                         options, samples):
    result = solve_best_response(airplane, model, options, samples=samples, seed=3)
    assert result.optimal and result.samples == samples and len(result.sample_seeds) == samples
    unwanted, total = brute_force(airplane, model, options, result.sample_seeds)
    assert result.unwanted == unwanted
    assert result.makespan == pytest.approx(total / samples, abs=1e-9)
    check_replays(result, airplane, model, options)


def test_beside_the_adaptive_human_one_lucky_episode_is_not_the_best_response(airplane):
    # 45.09 t.u. is the best response in an episode where the adaptive human leaves the
    # robot the task it plans (as with adaptability 1); where it keeps it, the best is the
    # fatigued human's 47.71. Over a sample the robot acts on what it sees and, on the
    # airplane, loses nothing by not knowing the draws: the mean of the per-episode bests.
    one = solve_best_response(airplane, "adaptive", samples=1)
    always = solve_best_response(airplane, "adaptive", {"adaptability": 1.0})
    never = solve_best_response(airplane, "adaptive", {"adaptability": 0.0})
    assert one.makespan == pytest.approx(45.0858, abs=1e-4) == always.makespan
    assert never.makespan == pytest.approx(47.7125, abs=1e-4)
    many = solve_best_response(airplane, "adaptive", samples=8)
    assert many.optimal and set(np.round(many.makespans, 6)) == \
        {round(always.makespan, 6), round(never.makespan, 6)}
    assert always.makespan < many.makespan < never.makespan


def test_a_deterministic_human_gives_the_same_answer_in_every_sample(airplane):
    plain = solve_best_response(airplane, "fatigued")
    sampled = solve_best_response(airplane, "fatigued", samples=3)
    assert sampled.makespans == pytest.approx([plain.makespan] * 3)
    assert sampled.actions == plain.actions * 3


@pytest.mark.parametrize(("n", "seed", "model", "options"), [
    (6, 3, "boltzmann-fatigued", {"beta": 0.5, "fatigue_rate": 0.08}),
    (7, 1, "adaptive", {"adaptability": 0.5}),
])
def test_the_sampled_answer_is_the_enumerated_one_and_does_not_anticipate(n, seed, model,
                                                                          options):
    problem = loaded(n, seed)
    result = solve_best_response(problem, model, options, samples=5, seed=1)
    unwanted, total = brute_force(problem, model, options, result.sample_seeds)
    assert result.optimal and result.unwanted == unwanted
    assert result.makespan == pytest.approx(total / 5, abs=1e-9)
    check_replays(result, problem, model, options)
    # A robot that knew each episode's draws would do better here: the grouping matters.
    knowing = [brute_force(problem, model, options, [s]) for s in result.sample_seeds]
    assert sum(u for u, _ in knowing) == unwanted
    assert np.mean([m for _, m in knowing]) < result.makespan - 0.5


def loaded(n: int, seed: int) -> hrc_asp.AssemblyProblem:
    """A generated problem with ergonomic loads and a robot that cannot do a third of it."""
    problem = hrc_asp.generate(n, seed)
    rng = np.random.default_rng(seed)
    loads = rng.uniform(0.2, 1.0, n)
    tasks = tuple(dataclasses.replace(t, ergonomic_load=round(float(load), 2))
                  for t, load in zip(problem.tasks, loads, strict=True))
    cannot = tuple(t.id for t in problem.tasks[: n // 3])
    return problem.replace(tasks=tasks, robot=RobotSpec(speed_factor=1.2, cannot_do=cannot))


# ---------------------------------------------------------------- soundness
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_never_below_the_team_optimum_and_the_memo_changes_nothing(seed):
    problem = loaded(7, seed)
    options = {"fatigue_rate": 0.06, "slowdown": 1.0}
    result = solve_best_response(problem, "fatigued", options)
    plain = solve_best_response(problem, OpaqueChooser, options)  # no memo: every node
    team = solve_team(problem, "fatigued", options)
    assert result.optimal and plain.optimal
    assert (plain.unwanted, plain.makespan) == (result.unwanted, pytest.approx(result.makespan))
    assert plain.nodes >= result.nodes
    if not result.unwanted:
        assert result.makespan >= team.makespan - 1e-9
    unwanted, makespan = brute_force(problem, "fatigued", options, [0])
    assert (result.unwanted, result.makespan) == (unwanted, pytest.approx(makespan, abs=1e-9))


@pytest.mark.parametrize("dynamics", [{"conflict_rule": "wait"}, {"fatigue_constraint": True},
                                      {"fatigue_constraint": True, "conflict_rule": "wait"}])
def test_under_other_team_rules_it_is_the_enumerated_optimum(dynamics):
    problem, rules = loaded(7, 1), TeamRules(**dynamics)
    for model, options, samples in (("fatigued", {"fatigue_rate": 0.06, "slowdown": 1.0}, None),
                                    ("adaptive", {"adaptability": 0.5}, 3)):
        result = solve_best_response(problem, model, options, rules=rules, samples=samples)
        seeds = result.sample_seeds or [result.seed]
        parts: dict[tuple, list[RobotAssistEnv]] = {}
        for seed in seeds:
            env = RobotAssistEnv(problem, human_model=model, human_options=options, rules=rules)
            env.reset(seed=seed)
            parts.setdefault(observed(env), []).append(env)
        values = [enumerate_policies(part) for part in parts.values()]
        assert result.optimal
        assert result.unwanted == sum(u for u, _ in values)
        # equal up to the search's tolerance (a relative 1e-9: rests are computed times)
        assert result.makespan == pytest.approx(sum(m for _, m in values) / len(seeds),
                                                rel=1e-8)


class OpaqueChooser(FatiguedHuman):
    """The fatigued human behind a choice rule the search does not know: no memo."""

    name = "opaque-chooser"

    def choose(self, decision) -> int:
        return super().choose(decision)


def test_a_time_limit_gives_the_best_found_and_a_sound_bound():
    problem = loaded(9, 4)
    exact = solve_best_response(problem, "fatigued")
    cut = solve_best_response(problem, "fatigued", time_limit=0.0)
    assert exact.optimal and not cut.optimal
    assert cut.nodes <= 1
    assert (cut.unwanted, cut.makespan) >= (exact.unwanted, exact.makespan - 1e-9)
    assert cut.unwanted_lower_bound <= exact.unwanted
    if cut.unwanted_lower_bound == exact.unwanted:
        assert cut.lower_bound <= exact.makespan + 1e-9
    check_replays(cut, problem, "fatigued", {})
    sampled = solve_best_response(problem, "adaptive", samples=3, time_limit=0.0)
    assert not sampled.optimal and len(sampled.actions) == 3
    check_replays(sampled, problem, "adaptive", {})


def test_a_stochastic_human_needs_samples(airplane):
    for model in ("adaptive", "boltzmann-fatigued", "boltzmann"):
        with pytest.raises(ConfigurationError, match="pass samples="):
            solve_best_response(airplane, model)
    randomized = {"inner": "fatigued", "fatigue_rate": "uniform(0.01, 0.04)"}
    with pytest.raises(ConfigurationError, match="pass samples="):
        solve_best_response(airplane, "randomized", randomized)
    drawn = solve_best_response(airplane, "randomized", randomized, samples=2)
    assert drawn.optimal and drawn.samples == 2
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigurationError, match="samples must be"):
            solve_best_response(airplane, "fatigued", samples=bad)


def test_the_answer_is_deterministic_and_json_ready(airplane):
    first = solve_best_response(airplane, "adaptive", samples=4, seed=5)
    again = solve_best_response(airplane, "adaptive", samples=4, seed=5)
    assert (first.actions, first.makespans, first.sample_seeds) == \
        (again.actions, again.makespans, again.sample_seeds)
    doc = json.loads(json.dumps(first.to_dict()))
    assert doc["samples"] == 4 and doc["makespan"] == first.makespan
    assert hrc_asp.solve_best_response is solve_best_response


# ---------------------------------------------------------------- the command line
def test_the_command_line_json(capsys, airplane):
    code = main(["solve", "airplane", "--team", "--robot-only", "--human-model", "fatigued",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["status"] == "optimal" and doc["samples"] is None
    assert doc["makespan"] == pytest.approx(47.7125, abs=1e-4) and doc["unwanted"] == 0
    ids = airplane.task_ids
    assert doc["actions"] == [[ids[a] if a < len(ids) else None
                               for a in solve_best_response(airplane, "fatigued").actions[0]]]


def test_the_command_line_text_with_samples(capsys):
    code = main(["solve", "airplane", "--team", "--robot-only", "--human-model", "adaptive",
                 "--samples", "3"])
    out = capsys.readouterr().out
    assert code == 0
    assert "optimal for 3 sampled episodes" in out and "mean makespan" in out


@pytest.mark.parametrize(("argv", "message"), [
    (["--robot-only"], "--robot-only applies to --team only"),
    (["--team", "--samples", "3"], "--samples applies to --team --robot-only only"),
    (["--samples", "3"], "--samples applies to --team --robot-only only"),
    (["--team", "--robot-only", "--human-model", "adaptive"], "pass samples="),
])
def test_the_command_line_refuses_bad_combinations(capsys, argv, message):
    assert main(["solve", "airplane", *argv]) == 2
    assert message in capsys.readouterr().err


# ---------------------------------------------------------------- the reports' references
def test_the_studies_reference_is_the_best_response_sampled_where_the_human_draws(airplane):
    from hrc_asp.experiments.teams.run import REFERENCE_SAMPLES, best_response

    found, note = best_response(airplane, "fatigued", {}, TeamRules())
    assert note is None and found["samples"] is None and found["optimal"]
    assert found["makespan"] == solve_best_response(airplane, "fatigued").makespan
    sampled, note = best_response(airplane, "adaptive", {}, TeamRules())
    assert note is None and sampled["samples"] == REFERENCE_SAMPLES
    assert sampled["makespan"] == solve_best_response(airplane, "adaptive",
                                                      samples=REFERENCE_SAMPLES).makespan


def test_the_hrc_report_gives_every_team_its_gap_to_the_best_response():
    from hrc_asp.experiments.teams.report import (
        best_response_lines,
        reference_entry,
        summarize_hrc,
        summary_table,
    )

    rows = [{"method": method, "seed": seed, "makespan": makespan, "unwanted": 0,
             "peak_fatigue": 0.3, "conflicts": 0, "fatigue_violation": 0, "rests": 0,
             "invalid_actions": 0}
            for method, makespans in (("greedy robot", (54.0, 54.0)),
                                      ("trained robot", (47.0, 49.0)))
            for seed, makespan in enumerate(makespans)]
    response = solve_best_response("airplane", "fatigued").to_dict()
    optimum = {"makespan": 45.0}
    table = summarize_hrc(rows, 45.0, best_response=response["makespan"])
    trained = next(r for r in table if r["method"] == "trained robot")
    assert trained["response_gap"] == pytest.approx(48.0 - response["makespan"])
    assert trained["gap"] == pytest.approx(3.0)
    lines = summary_table(table, gap=True, response_gap=True,
                          reference=reference_entry(response, optimum))
    assert "gap to best response [t.u.]" in lines[0]
    assert lines[2].startswith("| *best response (robot beside this human)* | 47.71 | 2.71 | "
                               "0.00 | 0.00 |")
    assert f"| {trained['response_gap']:.2f} ± 1.00 |" in lines[-1]
    (text,) = best_response_lines(response, None, stochastic=False)
    assert "**47.71 t.u.**" in text and "proven optimal" in text
    assert "the human's choices, which no robot can change" in text
    assert "not computed" in best_response_lines(None, None, stochastic=False)[0]


def test_cross_play_gives_each_robot_its_gap_to_the_best_response_beside_each_human():
    from hrc_asp.experiments.cross_play import CrossPlayConfig
    from hrc_asp.experiments.cross_play.report import _gap_lines, cross_play_matrix
    from hrc_asp.experiments.cross_play.run import best_responses
    from hrc_asp.experiments.cross_play.trial import GREEDY

    config = CrossPlayConfig(train_humans=("fatigued",), heldout_humans=("boltzmann-fatigued",),
                             seeds=(0,), robot_steps=64, episodes=1)
    found = best_responses(config)
    assert set(found) == {"fatigued", "boltzmann-fatigued"}
    assert found["fatigued"]["best_response"]["samples"] is None
    assert found["boltzmann-fatigued"]["best_response"]["samples"] == 20
    responses = {label: entry["best_response"]["makespan"] for label, entry in found.items()}
    rows = [{"robot": robot, "evaluated_with": human, "seed": "0", "makespan": "50.0",
             "unwanted": "0", "peak_fatigue": "0.3", "conflicts": "0", "rests": "0",
             "invalid_actions": "0"}
            for robot in (GREEDY, "fatigued") for human in responses]
    table = cross_play_matrix(config, rows, responses)
    assert len(table) == 4
    for entry in table:
        assert entry["best_response"] == responses[entry["evaluated_with"]]
        assert entry["gap_to_best_response"] == pytest.approx(
            50.0 - responses[entry["evaluated_with"]])
    lines = _gap_lines(config, table, {"fatigued": "H1", "boltzmann-fatigued": "H2"})
    assert lines[0] == "| robot | H1 | H2 † |"
    assert lines[2] == f"| H1 | **{50.0 - responses['fatigued']:+.2f}** | " \
                       f"{50.0 - responses['boltzmann-fatigued']:+.2f} |"
    assert lines[3].startswith("| greedy robot | ")
