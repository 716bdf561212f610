"""The preference belief at product size: a structured prior, exact clause marginals, and the
report of the rules it holds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hrc_asp import generate
from hrc_asp.cli import main
from hrc_asp.envs.assembly_sequence import AssemblySequenceEnv
from hrc_asp.errors import ConfigurationError, PolicyFileError
from hrc_asp.policies import load_policy
from hrc_asp.policies.model_based import ModelBased
from hrc_asp.policies.model_based.preferences import RuleBelief, broken_rules, describe_rules
from hrc_asp.policies.model_based.rule_prior import possible_rules, rule_prior
from hrc_asp.problem.suite import load_entry

CHAIN = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=bool)  # 1 waits for 0, 2 for 1


def test_the_prior_of_a_chain_by_hand():
    # one rule per kind; of a kind: 0.6 by weight over the possible rules, 0.3 uniformly
    # over them, 0.1 uniformly over all candidates of the kind
    prior = rule_prior(CHAIN, 3.0).reshape(3, 3, 3)
    position, adjacent, before = possible_rules(CHAIN)
    assert np.array_equal(position, np.eye(3, dtype=bool))  # each task has one place
    assert adjacent[0, 1] and adjacent[1, 2] and adjacent.sum() == 2  # not 0 -> 2: 1 between
    assert not before.any()  # every order is fixed
    # position: end weights 1, 1/2, 1 (sum 2.5) on the diagonal
    assert prior[0, 0, 0] == pytest.approx(0.6 / 2.5 + 0.3 / 3 + 0.1 / 9)
    assert prior[0, 1, 1] == pytest.approx(0.6 * 0.5 / 2.5 + 0.3 / 3 + 0.1 / 9)
    assert prior[0, 0, 1] == pytest.approx(0.1 / 9)
    # adjacent: places 0, 1, 2; both possible pairs one place apart (weight 1/2 each)
    assert prior[1, 0, 1] == pytest.approx(0.3 + 0.15 + 0.1 / 6)
    assert prior[1, 0, 2] == pytest.approx(0.1 / 6) and prior[1, 1, 1] == 0.0
    # before: nothing possible, so the kind's rule is spread over all six candidates
    assert prior[2, 0, 1] == pytest.approx(1 / 6)
    assert prior.sum() == pytest.approx(3.0)


def test_the_prior_favours_the_ends_and_near_pairs():
    free = np.zeros((10, 10), dtype=bool)
    prior = rule_prior(free, 3.0).reshape(3, 10, 10)
    assert prior[0, 4, 0] > prior[0, 4, 4] and prior[0, 4, 9] == pytest.approx(prior[0, 4, 0])
    # two chains 0 -> ... -> 4 and 5 -> ... -> 9: 5 and 0 (both first in places 0..5) are
    # nearer than 5 and 4 (places 4..9)
    chain = np.eye(10, k=-1, dtype=bool)
    chain[5, 4] = False
    near = rule_prior(chain, 3.0).reshape(3, 10, 10)[2]
    assert near[5, 0] > near[5, 4] > 0.0 and near[5, 6] < near[5, 4]  # 6 waits for 5


def test_exact_marginals_of_two_overlapping_clauses_by_hand():
    # rules a, b, c (adjacent 0->1, 1->2, 2->0 of 3 tasks), each a priori 0.1;
    # clauses {a, b} and {b, c}: P(both) = P(b) + P(not b) P(a) P(c) = 0.109
    n = 3
    a, b, c = n * n + 1, n * n + 5, n * n + 6
    belief = RuleBelief(n, 1.0)
    belief.set_prior(np.full(3 * n * n, 0.1))
    belief.clauses = [np.array([a, b]), np.array([b, c])]
    p = belief.probabilities()
    assert p[b] == pytest.approx(0.1 / 0.109)
    assert p[a] == pytest.approx(0.1 * (1 - 0.9 * 0.9) / 0.109)
    assert p[c] == pytest.approx(p[a])
    assert p[0] == pytest.approx(0.1)  # in no clause: the prior
    # the largest one-clause value would say 0.1 / 0.19 for b: half as sure as it is
    assert p[b] > 0.9


def test_a_clause_holding_another_adds_nothing():
    n = 3
    belief = RuleBelief(n, 1.0)
    belief.set_prior(np.full(3 * n * n, 0.1))
    belief.clauses = [np.array([1, 2]), np.array([1, 2, 3])]
    implied = belief.probabilities()
    belief.clauses = [np.array([1, 2])]
    assert np.allclose(implied, belief.probabilities())
    assert implied[3] == pytest.approx(0.1)


def _random_episode(env: AssemblySequenceEnv, rng: np.random.Generator
                    ) -> tuple[list[int], bool, list[int]]:
    _, info = env.reset(seed=int(rng.integers(1 << 30)))
    actions: list[int] = []
    while True:
        valid = np.flatnonzero(info["action_mask"])
        action = int(valid[rng.integers(valid.size)])
        _, _, terminated, _, info = env.step(action)
        actions.append(action)
        if terminated:
            return actions, bool(info["unwanted"]), env.sequence()


def _rule_index(rule, index_of: dict[int, int], n: int) -> int:
    if rule.kind == "position":
        return index_of[rule.task] * n + rule.position - 1
    block = 1 if rule.kind == "adjacent" else 2
    return block * n * n + index_of[rule.first] * n + index_of[rule.then]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(3, 7), seed=st.integers(0, 10_000), episodes=st.integers(1, 25))
def test_the_belief_keeps_what_the_verdicts_say(n, seed, episodes):
    problem = generate(n, seed, n_preferences=3)
    env = AssemblySequenceEnv(problem, invalid_action="raise")
    rng = np.random.default_rng(seed)
    belief = RuleBelief(n, 3.0)
    prereq = ~np.eye(n, dtype=bool)
    ruled_out = np.zeros(3 * n * n, dtype=bool)
    index_of: dict[int, int] = {}
    for _ in range(episodes):
        actions, unwanted, ids = _random_episode(env, rng)
        index_of.update({task: a for a, task in zip(actions, ids, strict=True)})
        done = np.zeros(n, dtype=bool)
        for a in actions:  # what the mask showed: a waits for at most the tasks done before
            prereq[a] &= done
            done[a] = True
        belief.set_prior(rule_prior(prereq, 3.0))
        belief.update(actions, unwanted)
        if not unwanted:
            ruled_out[broken_rules(actions, n)] = True
        p = belief.probabilities()
        assert ((p >= 0) & (p <= 1)).all()
        assert (p[ruled_out] == 0).all()  # a wanted sequence's rules stay ruled out
    true = [_rule_index(rule, index_of, n) for rule in problem.preferences]
    p = belief.probabilities()
    assert (p[true] > 0).all() and belief.live[true].all()  # never ruled out
    if belief.clauses and not any(np.isin(true, c).any() for c in belief.clauses):
        pytest.fail("an unwanted sequence that breaks no true rule")


def test_the_training_result_and_the_saved_policy_report_the_rules(tmp_path):
    result = ModelBased("airplane", 1).learn(60)
    held = result.belief["rules"]
    # the airplane's two rules: task 2 directly after 8, task 8 directly after 7
    assert held[0] == {"kind": "adjacent", "first": 8, "then": 2, "actions": [7, 1],
                       "probability": pytest.approx(1.0, abs=1e-3)}
    assert {"kind": "adjacent", "first": 7, "then": 8} in [
        {k: r[k] for k in ("kind", "first", "then") if k in r} for r in held[:2]]
    assert all(0.1 <= r["probability"] <= 1 for r in held)
    assert result.belief["live"] < result.belief["candidates"]
    folder = result.policy.save(tmp_path / "p")
    saved = json.loads((folder / "rules.json").read_text())["rules"]
    assert saved == held and load_policy(folder).rules == held
    assert describe_rules(held[:1]) == "task 2 directly after task 8 (100%)"


def test_hrc_asp_train_prints_the_rules_it_believes(tmp_path, capsys):
    assert main(["train", "model-based", "--out", str(tmp_path / "mb"), "--episodes", "60",
                 "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "unwanted as it believes: task 2 directly after task 8 (100%)" in out


@pytest.mark.parametrize("text", ["not json", '{"rules": 3}', '{"rules": [1]}', "{}"])
def test_a_malformed_rules_file_is_refused(tmp_path, text):
    folder = ModelBased("airplane", 0).learn(5).policy.save(tmp_path / "p")
    (folder / "rules.json").write_text(text)
    with pytest.raises(PolicyFileError, match=r"rules\.json"):
        load_policy(folder)


def test_few_unwanted_assemblies_on_a_30_task_problem():
    # the uniform prior over 2 700 candidates with the largest one-clause value and the
    # episode-total time model: 4 unwanted in the first 50 episodes; now 3
    problem = generate(30, 0, n_preferences=3)
    result = ModelBased(problem, 0, max_states=2000, beam_width=500).learn(50)
    unwanted = [r.unwanted for r in result.records]
    assert sum(unwanted) <= 3
    assert all(r.finished for r in result.records)


def test_an_unknown_rule_prior_is_refused():
    with pytest.raises(ConfigurationError, match="rule_prior must be one of"):
        ModelBased("airplane", 0, rule_prior="flat").learn(1)


def _brute_chance(belief: RuleBelief, clauses: list[list[int]], broken: list[int]) -> float:
    """P(a member of ``broken`` present | every clause has a present member), by summing over
    every set of the live candidates."""
    live = np.flatnonzero(belief.live)
    prior = belief.prior
    hit = total = 0.0
    for bits in range(1 << live.size):
        present = {int(r) for j, r in enumerate(live) if bits >> j & 1}
        weight = np.prod([prior[r] if r in present else 1 - prior[r] for r in live])
        if all(present & set(c) for c in clauses):
            total += weight
            if present & set(broken):
                hit += weight
    return hit / total


@given(st.integers(0, 10_000))
@settings(max_examples=15, deadline=None)
def test_the_chance_of_an_unwanted_sequence_is_exact_over_the_verdicts(seed):
    # two tasks: 8 live candidates (4 positions, 2 adjacencies, 2 "before"), any prior
    rng = np.random.default_rng(seed)
    belief = RuleBelief(2, 1.0)
    belief.set_prior(np.where(belief.live, rng.uniform(0.01, 0.6, belief.live.size), 0.0))
    belief.update([0, 1], unwanted=True)
    clause = broken_rules([0, 1], 2)
    assert belief.chance_unwanted(clause) == 1.0  # the same sequence again: certain
    for broken in ([0, 1], clause[:2], broken_rules([1, 0], 2), np.concatenate(
            [clause[:1], broken_rules([1, 0], 2)[:1]])):
        broken = [int(r) for r in broken]
        expected = _brute_chance(belief, [list(map(int, clause))], broken)
        assert belief.chance_unwanted(np.array(broken)) == pytest.approx(expected, rel=1e-9)


def test_after_unwanted_assemblies_the_learner_plays_safer(shared_data):
    # Mukherjee's 94 tasks, seed 0: with the risk bound alone, the first 50 assemblies are
    # all unwanted (each plan's chance 0.6-0.9 stays under the bound); halving the bound per
    # unwanted assembly in a row finds a wanted one by the 14th
    problem = load_entry("salbp/mukherje", shared_data)
    result = ModelBased(problem, 0).learn(50)
    unwanted = [r.unwanted for r in result.records]
    assert sum(unwanted) <= 25 and not all(unwanted[:15])
