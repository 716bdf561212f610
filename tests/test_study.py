"""The study runner, its resumption, the report and the figures (on tiny studies)."""

from __future__ import annotations

import functools
import hashlib
import json

import numpy as np
import pytest

from hrc_asp.cli import main
from hrc_asp.envs import AssemblySequenceEnv
from hrc_asp.experiments.paper import StudyConfig, run_study
from hrc_asp.experiments.paper.metrics import moving_average, summarize, trial_metrics
from hrc_asp.experiments.paper.report import write_report
from hrc_asp.experiments.runner import signature_of, trial_paths
from hrc_asp.policies import get_learner, load_policy, rollout
from hrc_asp.policies.baselines import GreedyBaseline, RandomBaseline
from hrc_asp.policies.qlearning import QLearning

TINY = StudyConfig(algorithms=("qlearning", "random"), seeds=(0, 1), episodes=150)


def airplane_env():
    return functools.partial(AssemblySequenceEnv, "airplane", invalid_action="raise")


def logs_of(folder):
    return {p.name: p.read_bytes() for p in sorted((folder / "trials").glob("*.csv"))}


def test_same_seed_gives_byte_identical_logs(tmp_path):
    run_study(TINY, tmp_path / "a", jobs=1)
    run_study(TINY, tmp_path / "b", jobs=2)
    assert logs_of(tmp_path / "a") == logs_of(tmp_path / "b")
    assert len(logs_of(tmp_path / "a")) == 2 * 2 * 2


def test_interrupted_study_resumes_to_the_same_result(tmp_path):
    full = tmp_path / "full"
    run_study(TINY, full, jobs=1)
    part = tmp_path / "part"
    # "Interrupted": only some trials done, and one trial's log written without its record.
    first = StudyConfig(algorithms=("qlearning",), seeds=(0,), episodes=150)
    run_study(first, part, jobs=1)
    orphan = TINY.trials()[-1]
    log, _ = trial_paths(part, orphan)
    log.parent.mkdir(parents=True, exist_ok=True)
    log.write_text("half a file")
    facts = run_study(TINY, part, jobs=1)
    assert facts["ran"] == len(TINY.trials()) - 2  # both settings of qlearning seed 0 kept
    assert logs_of(part) == logs_of(full)
    assert run_study(TINY, part, jobs=1)["ran"] == 0  # nothing left to do


def test_changed_configuration_reruns_stale_trials(tmp_path):
    run_study(TINY, tmp_path, jobs=1)
    longer = StudyConfig(algorithms=TINY.algorithms, seeds=TINY.seeds, episodes=200)
    assert run_study(longer, tmp_path, jobs=1)["ran"] == len(longer.trials())


def test_report_and_figures_from_a_tiny_study(tmp_path):
    run_study(TINY, tmp_path, jobs=1)
    report = write_report(tmp_path)
    text = report.read_text()
    assert "| qlearning | deterministic | 2 |" in text and "64.3 ± 0.5" in text
    assert "Wall time:" in text and "on 1 worker." in text
    assert "Settled within 1 %: the first episode from which on every episode" in text
    assert "settled within 1 % [episode]" in text and "episodes to 1 %" not in text
    for name in ("sequence_times", "time_deterministic", "time_stochastic",
                 "unwanted_deterministic", "unwanted_stochastic"):
        png = tmp_path / "figures" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("algorithm,setting,seeds,final_time_mean")
    assert len(rows) == 1 + 4


def test_metrics_by_hand():
    from hrc_asp.experiments.paper.metrics import TrialLog

    times = np.array([70.0] * 100 + [67.5] * 100 + [67.0] * 50)
    finished = np.ones(times.size, dtype=bool)
    finished[:3] = False  # three cut-off episodes, not counted in times
    unwanted = np.zeros(times.size, dtype=bool)
    unwanted[[5, 6, 120]] = True
    log = TrialLog("x", "deterministic", 0, times, times, unwanted, finished,
                   np.zeros(times.size, dtype=int))
    m = trial_metrics(log, optimum=67.0)
    # Last 100 finished: 50 x 67.5 and 50 x 67.0 -> 67.25; gap 0.25 / 67 = 0.373 %.
    assert m.final_time == pytest.approx(67.25)
    assert m.gap_percent == pytest.approx(100 * 0.25 / 67)
    assert (m.unwanted, m.unfinished) == (3, 3)
    # Settled: the last unwanted episode is index 120, and from 121 on every window of 20 is
    # at 67.5 or 67.0, within 67.67: from the 1-based episode 122.
    assert m.settled_episode == 122
    assert moving_average(np.array([1.0, 2.0, 3.0]), window=2).tolist() == [1.0, 1.5, 2.5]
    summary = summarize([log, log], 67.0)[0]
    assert summary.final_time == (pytest.approx(67.25), 0.0) and summary.settled_seeds == 2


def test_qlearning_learns_beyond_random():
    # Over three seeds (single short runs may trade time for avoiding unwanted sequences).
    episodes, late = 1500, slice(-300, None)
    learned_times, random_times, learned_unwanted, random_unwanted = [], [], 0, 0
    for seed in range(3):
        # Its environment raises on an invalid action: a finished run took none.
        learned = QLearning("airplane", seed, epsilon_decay_fraction=0.53,
                            learning_rate=0.3).learn(episodes)
        floor = RandomBaseline("airplane", seed).learn(episodes)
        assert len(learned.records) == episodes
        assert sum(r.invalid_actions for r in learned.records) == 0
        learned_times += [r.deterministic_time for r in learned.records[late]]
        random_times += [r.deterministic_time for r in floor.records[late]]
        learned_unwanted += sum(r.unwanted for r in learned.records[late])
        random_unwanted += sum(r.unwanted for r in floor.records[late])
    assert np.mean(learned_times) < np.mean(random_times) - 0.5
    assert learned_unwanted < random_unwanted / 10


def test_baselines_and_policy_round_trip(tmp_path):
    greedy = GreedyBaseline("airplane").learn(5)
    # Quickest task first: 8 (9) < 1 (10) < 7 (11); then 1 (10); 4 (6); 2 (7 - 0.5 = 6.5);
    # 3 and 6 tie at 7 (lowest index first); 6 (7); 5 (12) < 7 (11 + 1 + change 2 = 14); 7.
    # 9 + 10 + 6 + 6.5 + 7 + 7 + 12 + 14 = 71.5.
    assert {r.sequence for r in greedy.records} == {(8, 1, 4, 2, 3, 6, 5, 7)}
    assert greedy.records[0].deterministic_time == 71.5
    learned = QLearning("airplane", 3).learn(300)
    for result in (greedy, learned):
        folder = result.policy.save(tmp_path / result.algorithm)
        loaded = load_policy(folder)
        env = airplane_env()()
        again, first = rollout(loaded, env, seed=0), rollout(result.policy, env, seed=0)
        assert again["sequence"] == first["sequence"] and again["finished"]


def test_qlearning_with_history_keys_its_table_on_the_full_state(tmp_path):
    factory = functools.partial(AssemblySequenceEnv, "airplane", invalid_action="raise",
                                observe_history=True)
    result = QLearning(factory).learn(200)
    assert {len(key) for key in result.policy.table} == {4}  # done, tool, last, broken
    loaded = load_policy(result.policy.save(tmp_path / "q"))
    assert loaded.table.keys() == result.policy.table.keys()
    assert rollout(loaded, factory(), seed=0)["sequence"] == \
        rollout(result.policy, factory(), seed=0)["sequence"]


def test_history_trials_are_separate_and_the_signature_hashes_the_trials_facts():
    paper = StudyConfig(algorithms=("qlearning",), seeds=(0,), episodes=150).trials()[0]
    history = StudyConfig(algorithms=("qlearning",), seeds=(0,), episodes=150,
                          observe_history=True).trials()[0]
    assert history.name == "qlearning-history-deterministic-seed00" != paper.name
    assert history.signature() != paper.signature()
    facts = paper.signature_facts()
    assert "observe_history" not in facts and history.signature_facts()["observe_history"]
    assert {k: facts[k] for k in ("algorithm", "version", "setting", "seed", "episodes")} == {
        "algorithm": "qlearning", "version": get_learner("qlearning").version,
        "setting": "deterministic", "seed": 0, "episodes": 150}
    # The learner's defaults: the study's values.
    assert facts["hyperparameters"] == QLearning.defaults
    assert facts["hyperparameters"]["learning_rate"] == 0.3
    # The problem as data (no TOML writer's bytes), without the team data.
    assert facts["problem"]["problem"]["name"] == "airplane"
    assert [t["id"] for t in facts["problem"]["tasks"]] == list(range(1, 9))
    assert not {"robot", "human"} & facts["problem"].keys()
    assert paper.signature() == signature_of(facts)
    # The hash of pinned facts is pinned: JSON with sorted keys, SHA-256, 16 hex digits.
    assert signature_of({"seed": 0, "algorithm": "qlearning", "x": [1.5, None]}) == \
        hashlib.sha256(b'{"algorithm": "qlearning", "seed": 0, "x": [1.5, null]}'
                       ).hexdigest()[:16] == "720997507df1cf69"


def test_cli_reproduce_train_sequence_plot(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["reproduce", "--algorithms", "random,greedy", "--seeds", "2",
                 "--episodes", "120", "--settings", "deterministic", "--out", str(out),
                 "--jobs", "1"])
    assert code == 0 and (out / "report.md").is_file()
    (out / "report.md").unlink()
    assert main(["plot", str(out)]) == 0 and (out / "report.md").is_file()
    policy = tmp_path / "policy"
    assert main(["train", "qlearning", "--episodes", "200", "--out", str(policy)]) == 0
    capsys.readouterr()
    assert main(["sequence", str(policy), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert sorted(doc["sequence"]) == list(range(1, 9))
    (policy / "environment.json").write_text("[true]")
    assert main(["sequence", str(policy)]) == 2
    assert "not a JSON object of environment options" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [
    ["reproduce", "--algorithms", "nope"], ["reproduce", "--settings", "windy"],
    ["reproduce", "--seeds", "x"], ["reproduce", "--episodes", "10"],
    ["plot", "/no/such/run"], ["sequence", "/no/such/policy"],
])
def test_cli_study_commands_reject_bad_input(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip()
