"""The model-based learner: it learns from what the environment shows, plans exactly, and
reads its saved files safely."""

from __future__ import annotations

import json
import sys
import warnings
from typing import Any

import numpy as np
import pytest

from hrc_asp import AssemblyProblem, PositionRule, Task, generate, solve
from hrc_asp.cli import main
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv
from hrc_asp.errors import PolicyFileError, ProblemWarning
from hrc_asp.policies import load_policy, rollout
from hrc_asp.policies.baselines import RandomBaseline
from hrc_asp.policies.model_based import ModelBased, ModelBasedPolicy
from hrc_asp.policies.model_based.costs import StepCosts, transition_matrix
from hrc_asp.policies.model_based.planner import Model, plan
from hrc_asp.policies.model_based.preferences import RuleBelief, broken_rules

BEST_AIRPLANE = 67.0


def airplane_env(**options: Any) -> AssemblySequenceEnv:
    return AssemblySequenceEnv("airplane", invalid_action="raise", **options)


class EnvironmentOnly:
    """Stands for an object that only the environment's own code (``hrc_asp.envs`` and
    ``hrc_asp.mdp``) may touch: any other reader raises, and is remembered."""

    def __init__(self, target: Any, what: str, readers: list[str]) -> None:
        object.__setattr__(self, "_target", target)
        object.__setattr__(self, "_what", what)
        object.__setattr__(self, "_readers", readers)

    def _check(self, key: str) -> None:
        caller = sys._getframe(2).f_globals.get("__name__", "?")
        if not caller.startswith(("hrc_asp.envs", "hrc_asp.mdp")):
            object.__getattribute__(self, "_readers").append(f"{caller}: {key}")
            raise AssertionError(f"{caller} read {key!r} of the "
                                 f"{object.__getattribute__(self, '_what')}")

    def __getattribute__(self, key: str) -> Any:
        object.__getattribute__(self, "_check")(key)
        return getattr(object.__getattribute__(self, "_target"), key)

    def __setattr__(self, key: str, value: Any) -> None:
        object.__getattribute__(self, "_check")(key)
        setattr(object.__getattribute__(self, "_target"), key, value)


def guarded_airplane(readers: list[str]) -> AssemblySequenceEnv:
    """An airplane environment whose problem (and MDP, which holds the problem's numbers)
    raise on any access from outside the environment's code."""
    env = airplane_env()
    problem = env.problem
    env.mdp.problem = EnvironmentOnly(problem, "problem", readers)
    env.problem = EnvironmentOnly(problem, "problem", readers)
    env.mdp = EnvironmentOnly(env.mdp, "MDP", readers)
    return env


def test_the_guard_refuses_a_reader_outside_the_environment():
    readers: list[str] = []
    env = guarded_airplane(readers)
    with pytest.raises(AssertionError, match="n_tasks"):
        _ = env.problem.n_tasks
    with pytest.raises(AssertionError, match="_base"):
        _ = env.unwrapped.mdp._base
    assert len(readers) == 2


def test_it_learns_without_reading_the_problem():
    readers: list[str] = []
    result = ModelBased(lambda: guarded_airplane(readers), 0).learn(100)
    assert readers == []
    assert len(result.records) == 100 and all(r.finished for r in result.records)
    times = np.array([r.deterministic_time for r in result.records])
    unwanted = np.array([r.unwanted for r in result.records])
    assert times[80:].mean() <= BEST_AIRPLANE * 1.01
    assert unwanted[80:].sum() <= 1 and unwanted.sum() <= 10
    floor = RandomBaseline(airplane_env, 0).learn(100)
    assert times[50:].mean() < np.mean([r.deterministic_time for r in floor.records[50:]]) - 2


def test_the_planner_finds_the_best_wanted_sequence_of_a_known_model(airplane):
    problem = airplane
    n = problem.n_tasks
    prereq = np.array([[m >> b & 1 for b in range(n)] for m in problem.prerequisite_masks],
                      dtype=bool)
    rules = problem.constraints
    forbidden = np.zeros((3, n, n), dtype=bool)
    for a in range(n):
        for k in rules.forbidden_positions[a]:
            forbidden[0, a, k] = True
        for first in rules.forbidden_after[a]:
            forbidden[1, first, a] = True
        for t in range(n):
            forbidden[2, a, t] = bool(rules.must_be_done[a] >> t & 1)
    zero = np.zeros((n, n))
    tools = np.array(problem.tools)[:, None]
    costs = StepCosts(np.array([t.base_time for t in problem.tasks]),
                      np.asarray(problem.correction_matrix, dtype=float),
                      transition_matrix(tools, np.array([problem.tool_change_time])))
    model = Model(costs, prereq, (zero, zero, zero), (forbidden[0], forbidden[1], forbidden[2]))
    found = plan(model)
    assert found is not None and found.exact
    ids = problem.ids_of(found.sequence)
    assert not problem.is_unwanted(ids)
    best = solve(problem).best_wanted_time
    assert problem.sequence_time(found.sequence) == pytest.approx(best)
    # the step costs give eq. 18's time (the airplane's first pickup is free)
    assert costs.sequence_time(found.sequence) == pytest.approx(best)


def test_broken_rules_and_the_belief():
    # 3 tasks done as 0, 2, 1: positions (0,0), (2,1), (1,2); adjacent 0->2, 2->1;
    # before: 0 while 1 and 2 open, 2 while 1 open.
    n = 3
    got = set(broken_rules([0, 2, 1], n).tolist())
    expected = {0 * n + 0, 2 * n + 1, 1 * n + 2, 9 + 0 * n + 2, 9 + 2 * n + 1,
                18 + 0 * n + 1, 18 + 0 * n + 2, 18 + 2 * n + 1}
    assert got == expected
    belief = RuleBelief(n, 1.0)
    belief.update([0, 2, 1], unwanted=False)
    assert not belief.live[list(expected)].any()
    belief.update([0, 1, 2], unwanted=True)  # new: position (1,1), (2,2); 0->1, 1->2; 1 before 2
    p = belief.probabilities()
    clause = [1 * n + 1, 2 * n + 2, 9 + 0 * n + 1, 9 + 1 * n + 2, 18 + 1 * n + 2]
    assert p[clause] == pytest.approx(belief.p0 / (1 - (1 - belief.p0) ** 5))
    assert p[list(expected)].max() == 0.0


def test_a_saved_policy_acts_the_same_after_loading(tmp_path):
    result = ModelBased(airplane_env, 1).learn(60)
    folder = result.policy.save(tmp_path / "policy")
    loaded = load_policy(folder)
    assert isinstance(loaded, ModelBasedPolicy)
    info = rollout(result.policy, airplane_env(), seed=0)
    assert rollout(loaded, airplane_env(), seed=0)["sequence"] == info["sequence"]
    assert not info["unwanted"] and info["deterministic_time"] <= BEST_AIRPLANE * 1.01


def test_the_commands_train_and_sequence(tmp_path, capsys):
    folder = tmp_path / "mb"
    assert main(["train", "model-based", "--out", str(folder), "--episodes", "40"]) == 0
    capsys.readouterr()
    assert main(["sequence", str(folder), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert "sequence" in json.dumps(doc)


def _saved(tmp_path) -> tuple[Any, dict[str, Any]]:
    result = ModelBased(airplane_env, 0).learn(5)
    folder = result.policy.save(tmp_path / "p")
    return folder, json.loads((folder / "policy.json").read_text())


@pytest.mark.parametrize(("key", "value"), [("n_tasks", 0), ("n_tasks", "8"), ("format", 1),
                                            ("found_wanted", 1), ("model", "../x.npz"),
                                            ("max_states", -1)])
def test_a_malformed_policy_json_is_refused(tmp_path, key, value):
    folder, meta = _saved(tmp_path)
    meta[key] = value
    (folder / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(PolicyFileError):
        load_policy(folder)


@pytest.mark.parametrize("change", ["shape", "dtype", "pickle", "nan", "negative", "missing",
                                    "garbage", "inf"])
def test_a_malformed_model_file_is_refused(tmp_path, change):
    folder, _ = _saved(tmp_path)
    path = folder / "model.npz"
    arrays = dict(np.load(path, allow_pickle=False))
    if change == "shape":
        arrays["corrections"] = np.zeros((3, 3))
    elif change == "dtype":
        arrays["risk"] = arrays["risk"].astype(np.int64)
    elif change == "pickle":
        arrays["base"] = np.array([object()] * 8, dtype=object)
    elif change == "nan":
        arrays["transition"][0, 1] = np.nan
    elif change == "negative":
        arrays["risk"][0, 0, 0] = -1.0
    elif change == "missing":
        del arrays["prereq"]
    elif change == "inf":
        arrays["corrections"][0, 1] = np.inf
    if change == "garbage":
        path.write_bytes(b"not an npz file")
    else:
        np.savez(path, **arrays)
    with pytest.raises(PolicyFileError):
        load_policy(folder)


def test_a_problem_where_every_sequence_is_unwanted_ends_each_episode_and_says_so(tmp_path):
    problem = AssemblyProblem("all unwanted", (Task(1, "a", 1.0, 1), Task(2, "b", 2.0, 2)), 1.0,
                              preferences=(PositionRule(1, 1), PositionRule(2, 1)))
    with pytest.warns(ProblemWarning, match="no wanted sequence") as caught:
        result = ModelBased(problem, 0).learn(12)
    assert caught[0].filename == __file__  # it names the line that called learn()
    assert len(result.records) == 12
    assert all(r.finished and r.unwanted for r in result.records)
    assert result.policy.found_wanted is False
    loaded = load_policy(result.policy.save(tmp_path / "p"))
    assert loaded.found_wanted is False
    assert rollout(loaded, AssemblySequenceEnv(problem, invalid_action="raise"))["finished"]


def test_a_problem_too_large_for_the_dp_is_planned_by_local_search_without_a_warning():
    problem = generate(12, 0, n_preferences=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = ModelBased(problem, 0, max_states=8, beam_width=4).learn(20)
    assert not [w for w in caught if issubclass(w.category, ProblemWarning)]
    assert len(result.records) == 20 and all(r.finished for r in result.records)
    # the plans follow the learned model: a few episodes in, sequences repeat or improve
    times = [r.deterministic_time for r in result.records]
    assert min(times[10:]) <= min(times[:2])
    flat = StepCosts(np.ones(3), np.zeros((3, 3)), np.zeros((4, 3)))
    found = plan(Model(flat, np.zeros((3, 3), dtype=bool), (np.zeros((3, 3)),) * 3),
                 max_states=1, beam_width=1)
    assert found is not None and not found.exact and sorted(found.sequence) == [0, 1, 2]
