"""``hrc-asp tune``: the ``[search]`` tables, and a study that is reproducible and resumes."""

from __future__ import annotations

import dataclasses
import tomllib
import warnings
from pathlib import Path

import optuna
import pytest
from optuna.storages import JournalStorage
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from hrc_asp.cli import main
from hrc_asp.cli.common import _seeds
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.tuning import (
    BEST_FILE,
    STUDY_FILE,
    TRIALS_FILE,
    TuneConfig,
    evaluate,
    run_tune,
)
from hrc_asp.policies import get_learner, learner_names
from hrc_asp.policies.search_space import search_file, search_space, tunable_names
from hrc_asp.seeding import seeds_text

optuna.logging.set_verbosity(optuna.logging.WARNING)
TINY = TuneConfig("qlearning", episodes=50, seeds=(0, 1), trials=3, seed=7)


def _with_trials(config: TuneConfig, trials: int) -> TuneConfig:
    return dataclasses.replace(config, trials=trials)


def _search_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "space.toml"
    path.write_text("[params]\nlearning_rate = 0.3\n\n[search]\n" + body, encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- [search]


def test_every_shipped_search_table_is_valid_and_names_the_learners_hyperparameters() -> None:
    tuned = []
    for name in learner_names():
        space = search_space(name)
        if space:
            tuned.append(name)
        for dimension in space:
            assert dimension.name in get_learner(name).defaults
    assert {"qlearning", "dqn"} <= set(tuned)
    assert tuple(tuned) == tunable_names()  # what the command line offers


def test_the_shipped_files_hold_only_search_tables() -> None:
    """The defaults live on the learner classes, so a file cannot disagree with them."""
    files = sorted(search_file(name).name for name in learner_names()
                   if search_file(name).is_file())
    assert files == sorted(f"{name}.toml" for name in ("a2c", "dqn", "ppo", "qlearning",
                                                       "rainbow", "rainbow-masked"))
    for name in learner_names():
        if search_file(name).is_file():
            assert tomllib.loads(search_file(name).read_text(encoding="utf-8")).keys() == \
                {"search"}, name


@pytest.mark.parametrize(("body", "key", "why"), [
    ("learning_rat = { low = 0.1, high = 0.5 }\n", "learning_rat", "not a qlearning hyper"),
    ("learning_rate = { choices = ['fast', 0.1] }\n", "learning_rate", "choice 'fast'"),
    ("learning_rate = { low = 'a', high = 0.5 }\n", "learning_rate", "low must be a finite"),
    ("learning_rate = { low = 0.5, high = 0.1 }\n", "learning_rate", "low must be below high"),
    ("learning_rate = { low = 0.0, high = 0.5, log = true }\n", "learning_rate", "low > 0"),
    ("learning_rate = { low = 0.1, hgh = 0.5 }\n", "learning_rate", "unknown field 'hgh'"),
    ("learning_rate = 0.3\n", "learning_rate", "must be a table"),
    ("gamma = { choices = [] }\n", "gamma", "non-empty list"),
])
def test_a_bad_search_entry_names_the_file_and_the_key(tmp_path: Path, body: str, key: str,
                                                       why: str) -> None:
    path = _search_file(tmp_path, body)
    with pytest.raises(ConfigurationError) as caught:
        search_space("qlearning", path)
    message = str(caught.value)
    assert message.startswith(f"{path}: [search] {key}: ")
    assert why in message


def test_an_integer_hyperparameter_takes_an_integer_range_only(tmp_path: Path) -> None:
    path = _search_file(tmp_path, "batch_size = { low = 16.5, high = 64 }\n")
    with pytest.raises(ConfigurationError, match=r"\[search\] batch_size: low must be an "
                                                 r"integer like the default"):
        search_space("dqn", path)
    good = _search_file(tmp_path, "batch_size = { low = 16, high = 64, step = 16 }\n"
                                  "net_arch = { choices = [[64], [32, 32]] }\n")
    batch, net = search_space("dqn", good)
    assert (batch.kind, batch.low, batch.high, batch.step) == ("int", 16, 64, 16)
    assert net.choices == ([64], [32, 32])


# ----------------------------------------------------------------------------- the study


def test_same_seed_same_trials_and_best_toml_trains_to_the_best_value(tmp_path: Path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    result = run_tune(TINY, first)
    run_tune(TINY, second)
    assert (result.complete, result.ran) == (3, 3)
    table = (first / TRIALS_FILE).read_text()
    assert table == (second / TRIALS_FILE).read_text()
    assert len(table.splitlines()) == 4
    other = run_tune(TuneConfig("qlearning", episodes=50, seeds=(0, 1), trials=3, seed=8),
                     tmp_path / "c")
    assert other.best != result.best  # another sampler seed samples other values

    text = (first / BEST_FILE).read_text()
    assert "hrc-asp tune qlearning --problem airplane --episodes 50 --seeds 0-1 --trials 3 " \
           "--seed 7" in text
    params = tomllib.loads(text)["params"]
    learner = get_learner("qlearning")
    assert params.keys() == learner.defaults.keys()
    learner.merged_hyperparameters(params)  # loads as hyperparameters
    assert result.best is not None
    again = evaluate(TINY, params, result.optimum)
    assert again["value"] == result.best["value"]


def test_a_rerun_resumes_and_an_interrupted_trial_is_run_again(tmp_path: Path,
                                                               monkeypatch) -> None:
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    run_tune(TINY, whole)
    run_tune(_with_trials(TINY, 2), resumed)
    before = (resumed / TRIALS_FILE).read_text()
    # A process killed mid-trial leaves a trial RUNNING in the journal.
    storage = JournalStorage(JournalFileBackend(str(resumed / STUDY_FILE)))
    optuna.load_study(study_name=TINY.study_name, storage=storage).ask()
    # A trial interrupted with Ctrl-C is marked failed by Optuna.
    from hrc_asp.experiments.tuning import run as tuning_run

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(tuning_run, "evaluate", interrupted)
        with pytest.raises(KeyboardInterrupt):
            run_tune(TINY, resumed)
    result = run_tune(TINY, resumed)
    assert (result.complete, result.ran) == (3, 1)
    after = (resumed / TRIALS_FILE).read_text()
    assert after.startswith(before)
    assert after == (whole / TRIALS_FILE).read_text()
    states = [t.state for t in optuna.load_study(study_name=TINY.study_name,
                                                 storage=storage).trials]
    assert states.count(TrialState.FAIL) == 2 and states.count(TrialState.COMPLETE) == 3
    assert run_tune(TINY, resumed).ran == 0  # --trials is a total


def test_a_journal_cut_by_a_kill_is_mended_and_the_study_resumes(tmp_path: Path) -> None:
    """A process killed while it appends a record leaves the journal's last line cut: the
    record is dropped (its trial runs again) and the study ends as an uninterrupted one."""
    whole, cut, unended = tmp_path / "whole", tmp_path / "cut", tmp_path / "unended"
    run_tune(TINY, whole)
    for folder in (cut, unended):
        run_tune(_with_trials(TINY, 2), folder)
    journal = (cut / STUDY_FILE).read_bytes()
    assert journal.endswith(b"}\n")
    (cut / STUDY_FILE).write_bytes(journal[:-30])
    last_line = journal.count(b"\n")
    with pytest.warns(UserWarning, match=r"study\.log: dropped the cut record at its end \(line "
                                         rf"{last_line}, "):
        result = run_tune(TINY, cut)
    assert result.complete == 3
    assert (cut / TRIALS_FILE).read_text() == (whole / TRIALS_FILE).read_text()
    # A last record whole but for its line end is kept, without a word.
    (unended / STUDY_FILE).write_bytes((unended / STUDY_FILE).read_bytes()[:-1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = run_tune(TINY, unended)
    assert (result.complete, result.ran) == (3, 1)
    assert (unended / TRIALS_FILE).read_text() == (whole / TRIALS_FILE).read_text()


@pytest.mark.parametrize(("damage", "said"), [
    (lambda lines: [*lines[:4], b"garbage{", *lines[5:]], "line 5 is not a journal record"),
    (lambda lines: [*lines[:4], lines[4][:20], *lines[5:]], "line 5 is not a journal record"),
    (lambda lines: [*lines[:-1], b"[1, 2]", lines[-1]], "line 13 is not a journal record"),
    (lambda lines: [*lines[:4], b'{"op_code": 99}', *lines[5:]], "its records do not replay"),
], ids=["garbage", "a-line-cut-inside", "not-a-record", "an-unknown-operation"])
def test_a_damaged_journal_is_refused_in_one_line_naming_the_file(tmp_path: Path, capsys,
                                                                   damage, said) -> None:
    argv = ["tune", "qlearning", "--episodes", "10", "--seeds", "0-0", "--trials", "1",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    journal = tmp_path / STUDY_FILE
    lines = journal.read_bytes().split(b"\n")[:-1]
    assert len(lines) == 13  # the table above counts on it
    damaged = b"\n".join(damage(lines)) + b"\n"
    journal.write_bytes(damaged)
    capsys.readouterr()
    assert main([*argv[:-3], "2", *argv[-2:]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"hrc-asp: error: {journal}: {said}")
    assert journal.read_bytes() == damaged  # refused, not rewritten


def test_a_study_made_otherwise_is_not_resumed(tmp_path: Path) -> None:
    run_tune(_with_trials(TINY, 1), tmp_path)
    other = TuneConfig("qlearning", episodes=60, seeds=(0, 1), trials=2, seed=7)
    with pytest.raises(ConfigurationError, match="made with other episodes"):
        run_tune(other, tmp_path)


def test_another_study_in_the_same_folder_is_refused(tmp_path: Path) -> None:
    run_tune(_with_trials(TINY, 1), tmp_path)
    stochastic = TuneConfig("qlearning", stochastic=True, episodes=50, seeds=(0, 1), trials=1,
                            seed=7)
    before = (tmp_path / TRIALS_FILE).read_text()
    with pytest.raises(ConfigurationError, match="holds another study"):
        run_tune(stochastic, tmp_path)
    assert (tmp_path / TRIALS_FILE).read_text() == before


def test_the_command_reports_a_broken_trial_and_goes_on(tmp_path: Path, monkeypatch,
                                                        capsys) -> None:
    from hrc_asp.experiments.tuning import run as tuning_run

    def broken(config, hyperparameters, optimum):
        raise ValueError("loss is NaN")

    monkeypatch.setattr(tuning_run, "evaluate", broken)
    out = tmp_path / "run"
    assert main(["tune", "qlearning", "--episodes", "10", "--seeds", "0-0", "--trials", "2",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("training failed, scored worst (ValueError: loss is NaN)") == 3
    rows = (out / TRIALS_FILE).read_text().splitlines()
    assert rows[0].endswith(",error") and rows[1].endswith(",ValueError: loss is NaN")
    assert "--seeds 0-0" in (out / BEST_FILE).read_text()


def test_a_trial_whose_training_breaks_is_scored_worst_and_the_study_goes_on(
        tmp_path: Path, monkeypatch) -> None:
    from hrc_asp.experiments.tuning import run as tuning_run

    calls = []
    real = tuning_run.evaluate

    def diverging_first(config, hyperparameters, optimum):
        calls.append(hyperparameters["learning_rate"])
        if len(calls) == 1:
            raise ValueError("loss is NaN")
        return real(config, hyperparameters, optimum)

    monkeypatch.setattr(tuning_run, "evaluate", diverging_first)
    result = run_tune(_with_trials(TINY, 2), tmp_path)
    assert (result.complete, result.ran) == (2, 2) and len(set(calls)) == 2
    storage = JournalStorage(JournalFileBackend(str(tmp_path / STUDY_FILE)))
    first = optuna.load_study(study_name=TINY.study_name, storage=storage).trials[0]
    assert first.value == float("inf") and first.user_attrs["error"] == "ValueError: loss is NaN"


def test_seeds_text_is_what_seeds_takes() -> None:
    assert seeds_text((0, 1, 2)) == "0-2"
    assert seeds_text((1, 3, 4, 5, 9)) == "1,3-5,9"
    assert seeds_text((3,)) == "3-3" and _seeds("3-3") == (3,)  # "3" would mean 3 seeds
    for seeds in ((0, 1, 2), (1, 3, 4, 5, 9), (7,), (0, 2)):
        assert _seeds(seeds_text(seeds)) == seeds


# ----------------------------------------------------------------------------- the command


@pytest.mark.parametrize(("argv", "expected"), [
    (["tune", "greedy"], "argument ALGO: invalid choice: 'greedy'"),
    (["tune", "nosuch"], "argument ALGO: invalid choice"),
    (["tune", "qlearning", "--seeds", "3-1"], "argument --seeds: the range 3-1 is empty"),
    (["tune", "qlearning", "--trials", "0"], "argument --trials: expected a positive integer"),
    (["tune", "qlearning", "--timeout", "-5"], "argument --timeout: expected a positive"),
    (["tune", "qlearning", "--problem", "no/such.toml"], "no/such.toml"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], expected: str, tmp_path: Path,
                                          capsys) -> None:
    try:
        status = main([*argv, "--out", str(tmp_path / "out")])
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err
    assert expected in err
    assert err.strip().splitlines()[-1].startswith(("hrc-asp: error:", "hrc-asp tune: error:"))
    assert not (tmp_path / "out").exists()


def test_the_command_prints_the_best_trial_and_resumes(tmp_path: Path, capsys) -> None:
    argv = ["tune", "qlearning", "--episodes", "50", "--seeds", "0-1", "--trials", "2",
            "--seed", "7", "--out", str(tmp_path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "trial 2/2: gap " in out and "best: trial " in out
    assert main([*argv[:7], "3", *argv[8:]]) == 0
    assert "3 trials complete (1 run now, 2 kept from before)" in capsys.readouterr().out
    assert main([*argv[:3], "60", *argv[4:]]) == 2
    assert "made with other episodes" in capsys.readouterr().err
