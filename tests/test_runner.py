"""The resumable trial loop both studies run on, with a toy study, and the studies' errors."""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from hrc_asp.errors import ConfigurationError, HrcAspError, StudyError
from hrc_asp.experiments import paper, runner
from hrc_asp.experiments.paper.figures import sequence_time_bins
from hrc_asp.experiments.paper.report import write_report
from hrc_asp.experiments.runner import (
    TrialOutput,
    is_complete,
    recorded_logs,
    run_trials,
    signature_of,
    trial_paths,
)
from hrc_asp.experiments.teams import HRCStudyConfig, write_hrc_report

PRODUCED: list[str] = []


@dataclass(frozen=True)
class Toy:
    """Three rows drawn from its seed; ``scale`` is part of its signature."""

    columns: ClassVar[tuple[str, ...]] = ("seed", "step", "value")

    seed: int
    scale: float = 1.0

    @property
    def name(self) -> str:
        return f"toy-seed{self.seed:02d}"

    @property
    def expected_rows(self) -> int:
        return 3

    def signature(self) -> str:
        return signature_of({"seed": self.seed, "scale": self.scale})

    def identity(self) -> dict[str, Any]:
        return {"toy": self.seed}

    def produce(self, out: Path) -> TrialOutput:
        PRODUCED.append(self.name)
        values = np.random.default_rng(self.seed).random(3) * self.scale
        rows = [{"seed": self.seed, "step": n, "value": repr(float(v))}
                for n, v in enumerate(values)]
        return TrialOutput(rows, before={"note": "before"}, after={"tail": [1, 2]})


def parse(path: Path, rows: list[dict[str, str]]) -> tuple[str, float]:
    return path.stem, sum(float(r["value"]) for r in rows)


@pytest.fixture(autouse=True)
def _clear():
    PRODUCED.clear()


def test_the_record_holds_identity_signature_fields_length_and_checksum_in_order(tmp_path):
    import hashlib

    facts = run_trials([Toy(0), Toy(1)], tmp_path, jobs=1)
    assert (facts.ran, facts.jobs) == (2, 1)
    log, meta = trial_paths(tmp_path, Toy(0))
    record = json.loads(meta.read_text())
    assert list(record) == ["toy", "signature", "note", "rows", "sha256", "tail"]
    assert record["signature"] == Toy(0).signature() and record["rows"] == 3
    assert record["sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    assert log.read_text().splitlines()[0] == "seed,step,value"
    assert meta.read_text().endswith("}\n")


def test_a_rerun_skips_complete_trials_and_redoes_stale_or_damaged_ones(tmp_path):
    done: list[tuple[str, bool]] = []
    run_trials([Toy(0), Toy(1), Toy(2)], tmp_path, jobs=1)
    first = {p.name: p.read_bytes() for p in (tmp_path / "trials").glob("*.csv")}
    PRODUCED.clear()
    facts = run_trials([Toy(0), Toy(1), Toy(2)], tmp_path, jobs=1,
                       on_done=lambda t, r: done.append((t.name, r is None)))
    assert facts.ran == 0 and PRODUCED == [] and all(skipped for _, skipped in done)
    log, _ = trial_paths(tmp_path, Toy(1))
    log.write_text(log.read_text()[:-3])  # damaged
    assert not is_complete(tmp_path, Toy(1))
    assert not is_complete(tmp_path, Toy(2, scale=2.0))  # stale
    facts = run_trials([Toy(0), Toy(1), Toy(2, scale=2.0)], tmp_path, jobs=1)
    assert facts.ran == 2 and PRODUCED == ["toy-seed01", "toy-seed02"]
    again = {p.name: p.read_bytes() for p in (tmp_path / "trials").glob("*.csv")}
    assert again["toy-seed01.csv"] == first["toy-seed01.csv"]
    assert again["toy-seed02.csv"] != first["toy-seed02.csv"]


def test_reading_back_trusts_only_vouched_logs_and_names_the_others(tmp_path):
    run_trials([Toy(0), Toy(1), Toy(2)], tmp_path, jobs=1)
    trials = tmp_path / "trials"
    (trials / "toy-seed01.csv").write_text("seed,step,value\n1,0,0.5\n")  # not the recorded one
    (trials / "stray.csv").write_text("seed,step,value\n")  # no record
    parsed, ignored = recorded_logs(tmp_path, parse)
    assert [name for name, _ in parsed] == ["toy-seed00", "toy-seed02"]
    assert ignored == ["stray.csv", "toy-seed01.csv"]
    # By name: a missing log is not named; a header other than the columns is not trusted.
    parsed, ignored = recorded_logs(tmp_path, parse, names=["toy-seed00", "toy-seed09"])
    assert [name for name, _ in parsed] == ["toy-seed00"] and ignored == []
    parsed, ignored = recorded_logs(tmp_path, parse, names=["toy-seed00"], columns=("a",))
    assert parsed == [] and ignored == ["toy-seed00.csv"]
    # A key every record of the study holds; a record without it is foreign.
    assert recorded_logs(tmp_path, parse, kind="trial")[0] == []
    assert len(recorded_logs(tmp_path, parse, kind="toy")[0]) == 2


def test_a_record_without_a_checksum_vouches_only_where_the_study_allows_it(tmp_path):
    run_trials([Toy(0)], tmp_path, jobs=1)
    log, meta = trial_paths(tmp_path, Toy(0))
    record = json.loads(meta.read_text())
    meta.write_text(json.dumps({"toy": 0, "length": record["rows"]}))
    assert recorded_logs(tmp_path, parse)[0] == []
    assert len(recorded_logs(tmp_path, parse, unchecked_length="length")[0]) == 1
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:2]))
    assert recorded_logs(tmp_path, parse, unchecked_length="length")[1] == [log.name]


@pytest.mark.parametrize("make", [
    lambda: paper.StudyConfig(settings=("windy",)),
    lambda: paper.StudyConfig(seeds=()),
    lambda: paper.StudyConfig(episodes=10),
    lambda: HRCStudyConfig(seeds=()),
    lambda: HRCStudyConfig(episodes=0),
    lambda: sequence_time_bins(np.array([])),
])
def test_bad_configuration_values_are_configuration_errors(make):
    with pytest.raises(ConfigurationError):
        make()


def test_results_folders_that_cannot_be_read_are_study_errors(tmp_path):
    (tmp_path / "trials").mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(StudyError, match="no trial results"):
            write_report(tmp_path, "airplane")
    (tmp_path / "study.json").write_text("[1]")
    with pytest.raises(StudyError, match="not a study record"):
        write_report(tmp_path)
    runner.write_json(tmp_path / "hrc_study.json",
                      {"config": {"seeds": [0], "problem": "airplane"}})
    with pytest.raises(StudyError, match="no HRC trial results"):
        write_hrc_report(tmp_path)
    assert issubclass(StudyError, HrcAspError) and issubclass(StudyError, ValueError)


@dataclass(frozen=True)
class ToyWithFile(Toy):
    """A toy trial that also keeps a file beside its log, as saved policies are."""

    def produce(self, out: Path) -> TrialOutput:
        (out / "extras").mkdir(parents=True, exist_ok=True)
        (out / "extras" / f"{self.name}.txt").write_text(f"kept by {self.name}\n")
        return super().produce(out)


def test_a_detached_trial_writes_the_same_files_as_one_written_in_place(tmp_path):
    # what a Ray task sends back and the driver writes equals what a local worker writes
    in_place, detached = tmp_path / "in-place", tmp_path / "detached"
    for seed in (0, 1):
        runner.run_trial(ToyWithFile(seed), in_place)
        files = runner.produce_detached(ToyWithFile(seed), runner.run_trial)
        assert sorted(files) == ["extras/" + ToyWithFile(seed).name + ".txt",
                                 f"trials/{ToyWithFile(seed).name}.csv",
                                 f"trials/{ToyWithFile(seed).name}.json"]
        record = runner.write_detached(detached, ToyWithFile(seed), files)
        assert record == json.loads(trial_paths(detached, ToyWithFile(seed))[1].read_text())
        assert is_complete(detached, ToyWithFile(seed))

    def contents(folder: Path) -> dict[str, bytes]:
        return {p.relative_to(folder).as_posix(): p.read_bytes()
                for p in sorted(folder.rglob("*")) if p.is_file() and p.suffix != ".json"}

    assert contents(in_place) == contents(detached) and len(contents(detached)) == 4
    for seed in (0, 1):  # the records differ only in what the trial itself put there
        records = [json.loads(trial_paths(folder, ToyWithFile(seed))[1].read_text())
                   for folder in (in_place, detached)]
        assert records[0] == records[1]


def test_files_sent_back_must_be_the_trial_s_and_inside_the_results_folder(tmp_path):
    files = runner.produce_detached(Toy(0), runner.run_trial)
    log = trial_paths(tmp_path, Toy(0))[0].relative_to(tmp_path).as_posix()
    with pytest.raises(StudyError, match="no log and record"):
        runner.write_detached(tmp_path / "a", Toy(0), {log: files[log]})
    for bad in ("../outside.txt", "/tmp/outside.txt", "extras/../../outside.txt"):
        with pytest.raises(StudyError, match="outside the results folder"):
            runner.write_detached(tmp_path / "b", Toy(0), {"extras/ok.txt": b"x", **files,
                                                           bad: b"x"})
        assert not (tmp_path / "b").exists()  # nothing written before the check
    assert not (tmp_path / "outside.txt").exists()


def test_backend_arguments_are_checked_before_any_work(tmp_path):
    with pytest.raises(ConfigurationError, match="unknown backend"):
        run_trials([Toy(0)], tmp_path / "x", jobs=1, backend="dask")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="--backend ray"):
        run_trials([Toy(0)], tmp_path / "x", jobs=1, address="auto")
    assert not (tmp_path / "x").exists() and not PRODUCED


def test_a_ray_run_with_nothing_pending_starts_no_ray(tmp_path):
    ray = pytest.importorskip("ray")
    run_trials([Toy(0), Toy(1)], tmp_path, jobs=1)
    PRODUCED.clear()
    facts = run_trials([Toy(0), Toy(1)], tmp_path, backend="ray")
    assert (facts.ran, facts.jobs) == (0, 1) and not PRODUCED and not ray.is_initialized()
