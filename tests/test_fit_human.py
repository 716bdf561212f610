"""Fitting a human model to recordings: the timeline, the fit, the comparison with the presets,
and ``hrc-asp fit-human``."""

from __future__ import annotations

import json
import re
import tomllib

import numpy as np
import pytest
from problems import AIRPLANE

from hrc_asp.cli import main
from hrc_asp.experiments.fitting import fit_human, recorded_timelines, replay_fatigue
from hrc_asp.experiments.fitting.compare import PRESETS, compare_models
from hrc_asp.experiments.fitting.likelihood import fit_data, fitted_fatigue
from hrc_asp.experiments.recordings import simulate_recordings
from hrc_asp.humans import make_human
from hrc_asp.humans.fitted import FittedHuman

#: The simulated human whose parameters the fit must find. beta 1 (rather than the noisier
#: 0.3): on the airplane the relative precision of beta is best near 1 (its standard error
#: relative to beta, 100 episodes: 16 % at 0.3, 13 % at 0.6, 10 % at 1 and at 1.5), since a
#: choice says most about beta when it is neither a coin toss nor certain; fatigue_rate 0.04
#: (twice the default) tires the human past its rest threshold 0.3 within an episode, so it
#: rests often and its fatigue spans the range where the durations show the slowdown.
TRUE = {"beta": 1.0, "fatigue_rate": 0.04, "recovery_rate": 0.05, "slowdown": 0.5,
        "rest_threshold": 0.3, "speed": 1.0}
SIMULATED = ("boltzmann-fatigued", {"beta": 1.0, "fatigue_rate": 0.04})
#: Episodes that pin every identified parameter within 10 %: beta's standard error falls as
#: 1 / sqrt(episodes), about 15 % of beta at 50 episodes, 7 % at 200 and 5 % at 400.
EPISODES = 400


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recordings")
    return {n: simulate_recordings("airplane", *SIMULATED, episodes=n, seed=0, out=folder,
                                   participant=f"sim{n}") for n in (50, EPISODES)}


@pytest.fixture(scope="module")
def fitted(recordings):
    return fit_human([recordings[EPISODES]], seed=0)


def test_the_replayed_fatigue_is_the_one_the_environment_had(recordings):
    # The fatigue is not read from the recording: replayed by the simulated model's own
    # equations over the recorded work and rest, it is what the environment had.
    path = recordings[50]
    recorded = [e["fatigue"] for e in map(json.loads, path.read_text().splitlines())
                if e["event"] == "step" and e["asked"]]
    timelines = recorded_timelines([path])
    human = make_human(SIMULATED[0], timelines[0].problem, **SIMULATED[1])
    replayed = [f for t in timelines for f in replay_fatigue(human, t)]
    assert len(replayed) == len(recorded) and max(recorded) > 0.3
    np.testing.assert_allclose(replayed, recorded, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("rate", "recovery"), [(0.04, 0.05), (0.013, 0.2), (0.3, 0.001)])
def test_the_fits_quick_fatigue_is_the_fitted_humans(recordings, rate, recovery):
    timelines = recorded_timelines([recordings[50]])
    human = FittedHuman(timelines[0].problem, fatigue_rate=rate, recovery_rate=recovery)
    expected = [f for t in timelines for f in replay_fatigue(human, t)]
    assert fitted_fatigue(fit_data(timelines), rate, recovery).tolist() == expected


def test_the_simulated_humans_parameters_are_fitted_back_within_ten_percent(fitted):
    for name, value in TRUE.items():
        assert fitted.parameters[name] == pytest.approx(value, rel=0.10), name
    for name in ("beta", "fatigue_rate", "recovery_rate", "slowdown", "speed"):
        assert name not in fitted.notes
        assert fitted.standard_errors[name] is not None
    assert fitted.parameters["beta"] == pytest.approx(1.0, abs=2 * fitted.standard_errors["beta"])
    # Exact simulated times pin the fatigue (the durations' error has a floor of 0.01 %).
    for name in ("fatigue_rate", "recovery_rate", "slowdown", "speed"):
        assert fitted.parameters[name] == pytest.approx(TRUE[name], rel=1e-3), name


def rest_gap(note: str) -> tuple[float, float]:
    """The interval ``(low, high]`` a step-rest note gives."""
    found = re.search(r"threshold in \(([0-9.]+), ([0-9.]+)\]", note)
    assert found, note
    return float(found.group(1)), float(found.group(2))


def test_a_hard_rest_threshold_is_given_as_the_gap_the_rests_leave(fitted):
    # The simulated human rests at fatigue 0.3 exactly: any threshold between the highest
    # fatigue it worked on at and the lowest it rested at explains the rests equally.
    low, high = rest_gap(fitted.notes["rest_threshold"])
    assert low < TRUE["rest_threshold"] <= high
    assert fitted.parameters["rest_threshold"] == pytest.approx((low + high) / 2, abs=1e-4)
    assert fitted.standard_errors["rest_threshold"] is None


def test_what_the_data_cannot_identify_is_said_and_left_at_a_default_or_a_bound(fitted):
    # No rule-breaking task is ever taken (rule_penalty 100 beside times of about 10), the
    # rest rule is a hard threshold (sharpness without end) and the fatigue limit only shapes
    # the verdict.
    assert "lower limit only" in fitted.notes["rule_penalty"]
    assert fitted.parameters["rule_penalty"] == 100.0
    assert "at the bound 10000" in fitted.notes["rest_sharpness"]
    assert "not fitted" in fitted.notes["fatigue_limit"]
    assert fitted.parameters["fatigue_limit"] == FittedHuman.defaults["fatigue_limit"]
    assert set(fitted.notes) == {"rule_penalty", "rest_sharpness", "rest_threshold",
                                 "fatigue_limit"}


def test_the_fitted_model_predicts_held_out_choices_better_than_every_preset(fitted):
    scores = compare_models(fitted)
    assert [s.model for s in scores] == ["fitted", *PRESETS]
    assert scores[0].decisions == sum(len(t.decisions) for t in fitted.heldout) > 300
    best_preset = max(s.log_likelihood for s in scores[1:])
    assert scores[0].log_likelihood > best_preset
    assert all(np.isfinite(s.log_likelihood) for s in scores)  # the lapse
    # Accuracy is no test here: fatigued-fast's deterministic choice is the simulated human's
    # most probable action (the quickest task, a rest past 0.3), so it is as accurate.
    fast = next(s for s in scores if s.model == "fatigued-fast")
    assert scores[0].accuracy == pytest.approx(fast.accuracy, abs=0.02)


def test_fifty_episodes_fit_the_fatigue_and_beat_every_preset(recordings):
    result = fit_human([recordings[50]], seed=0)
    for name in ("fatigue_rate", "recovery_rate", "slowdown", "rest_threshold", "speed"):
        assert result.parameters[name] == pytest.approx(TRUE[name], rel=0.10), name
    # beta: within twice the standard error the fit reports (about 15 % of it here).
    assert result.parameters["beta"] == pytest.approx(1.0, abs=2 * result.standard_errors["beta"])
    scores = compare_models(result)
    assert scores[0].log_likelihood > max(s.log_likelihood for s in scores[1:])


def test_the_fit_is_deterministic_and_its_held_out_episodes_follow_the_seed(recordings):
    first = fit_human([recordings[50]], seed=3)
    again = fit_human([recordings[50]], seed=3)
    assert first.parameters == again.parameters
    assert [t.episode for t in first.heldout] == [t.episode for t in again.heldout]
    other = fit_human([recordings[50]], seed=4, holdout=0.5)
    assert len(other.heldout) == 25 and {t.episode for t in other.heldout} != {
        t.episode for t in first.heldout}


# ------------------------------------------------------------------ the command
def test_fit_human_writes_a_file_that_loads_as_a_fitted_human(recordings, tmp_path, capsys):
    out = tmp_path / "human.toml"
    code = main(["fit-human", str(recordings[50]), "-o", str(out)])
    printed = capsys.readouterr().out
    assert code == 0 and out.is_file()
    assert "fatigue_rate" in printed and "boltzmann-fatigued" in printed
    assert "lapse" in printed and f"fitted:{out}" in printed
    written = tomllib.loads(out.read_text())
    assert written["fit"]["format"] == "hrc-asp-fitted-human"
    assert [row["model"] for row in written["fit"]["comparison"]] == ["fitted", *PRESETS]
    human = make_human(f"fitted:{out}", AIRPLANE)
    assert human.options == {**FittedHuman.defaults, **written["model"]}
    assert written["model"]["beta"] == pytest.approx(1.0, rel=0.5)


@pytest.mark.parametrize("given", ["missing.jsonl", "empty", "no-decisions.jsonl"])
def test_fit_human_refuses_unknown_or_empty_recordings(tmp_path, capsys, given):
    (tmp_path / "empty").mkdir()
    (tmp_path / "no-decisions.jsonl").write_text(
        json.dumps({"event": "participant", "participant": "p", "seq": 0}) + "\n")
    code = main(["fit-human", str(tmp_path / given), "-o", str(tmp_path / "human.toml")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("hrc-asp: error: ")
    assert given in err or "no decision" in err
    assert not (tmp_path / "human.toml").exists()


def test_fit_human_refuses_a_holdout_out_of_range(recordings, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["fit-human", str(recordings[50]), "-o", str(tmp_path / "h.toml"),
              "--holdout", "1.5"])
    assert exit_.value.code == 2 and "--holdout" in capsys.readouterr().err


def test_a_fitted_humans_own_recordings_give_its_speed_soft_rest_and_rule_penalty_back(
        tmp_path):
    # The fitted human as the simulated one: quicker than eq. 18 (speed 1.2), a soft rest rule
    # (sharpness 20) and a rule penalty it sometimes pays (3 time units). With these the data
    # identifies every parameter but the fatigue limit; each estimate is within two of the
    # standard errors the fit reports.
    truth = {"beta": 1.0, "fatigue_rate": 0.04, "speed": 1.2, "rest_sharpness": 20.0,
             "rule_penalty": 3.0}
    path = simulate_recordings("airplane", "fitted", truth, episodes=200, seed=1, out=tmp_path,
                               participant="p")
    result = fit_human([path])
    assert set(result.notes) == {"fatigue_limit"}
    assert result.parameters["speed"] == pytest.approx(1.2, rel=0.01)
    for name, value in {**FittedHuman.defaults, **truth}.items():
        if name != "fatigue_limit":
            assert abs(result.parameters[name] - value) <= 2 * result.standard_errors[name], name
