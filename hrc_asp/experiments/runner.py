"""The resumable trial loop every study runs on: signatures, atomic trial files, a parallel map.

A study is a list of trials. Each trial has a name, a signature (a hash of everything that
decides its numbers, :func:`signature_of`) and a function that produces its rows; the runner
writes them as ``trials/<name>.csv`` and then ``trials/<name>.json``, the trial's record, which
holds the signature and the log's row count and SHA-256. Both are written atomically
(temporary file, then rename). A rerun skips every trial whose record has the trial's current
signature and describes the log beside it, and produces the others again, so an interrupted
study resumes; since a trial's numbers depend only on its own seed, the trial logs equal an
uninterrupted run's byte for byte (the records differ only in their wall times).

Reading back, :func:`recorded_logs` trusts a log only when its record vouches for it, and names
the files it leaves out.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar

from hrc_asp.errors import StudyError
from hrc_asp.experiments.parallel import run_parallel
from hrc_asp.output import terminal_safe, write_atomically

Parsed = TypeVar("Parsed")


def signature_of(facts: dict[str, Any]) -> str:
    """16 hex digits of the SHA-256 of ``facts`` as JSON with sorted keys."""
    payload = json.dumps(facts, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TrialOutput:
    """What producing one trial gives: the log's rows and the record's own fields.

    The record written is ``{**trial.identity(), "signature": ..., **before, "rows": ...,
    "sha256": ..., **after}``.
    """

    rows: list[dict[str, Any]]
    before: dict[str, Any] = field(default_factory=dict)
    after: dict[str, Any] = field(default_factory=dict)


class Trial(Protocol):
    """One unit of a study the runner can skip, produce and record.

    A trial must pickle (the parallel map sends it to a worker process).
    """

    #: The log's columns, in order.
    columns: ClassVar[tuple[str, ...]]

    @property
    def name(self) -> str:
        """The trial's file name under ``trials/``, without suffix."""
        ...

    @property
    def expected_rows(self) -> int:
        """How many rows a complete log holds."""
        ...

    def signature(self) -> str:
        """Hash of everything that decides the trial's numbers (:func:`signature_of`)."""
        ...

    def identity(self) -> dict[str, Any]:
        """The record's first fields: which trial it is."""
        ...

    def produce(self, out: Path) -> TrialOutput:
        """Compute the trial: its rows and the record's fields (``out``: the results folder,
        for files a trial keeps beside its log, such as saved policies)."""
        ...


T = TypeVar("T", bound=Trial)


def trial_paths(out: Path, trial: Trial) -> tuple[Path, Path]:
    """The trial's log and record in the results folder ``out``."""
    folder = out / "trials"
    return folder / f"{trial.name}.csv", folder / f"{trial.name}.json"


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON, written atomically (a study's or a trial's record)."""
    write_atomically(path, json.dumps(data, indent=2, default=str) + "\n")


def log_matches_record(log: Path, record: dict[str, Any]) -> bool:
    """Whether ``log`` is the file its trial record describes (``rows`` rows, ``sha256``)."""
    rows, digest = record.get("rows"), record.get("sha256")
    if not isinstance(rows, int) or not isinstance(digest, str):
        return False
    try:
        data = log.read_bytes()
    except OSError:
        return False
    return data.count(b"\n") == rows + 1 and hashlib.sha256(data).hexdigest() == digest


def read_record(log: Path) -> dict[str, Any] | None:
    """The JSON object beside ``log`` (its record), or None when there is none."""
    try:
        record = json.loads(log.with_suffix(".json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def vouched_record(log: Path) -> dict[str, Any] | None:
    """The record beside ``log`` if it describes that log (length, checksum), else None."""
    record = read_record(log)
    return record if record is not None and log_matches_record(log, record) else None


def is_complete(out: Path, trial: Trial) -> bool:
    """Whether the trial's result is in ``out``, made with the trial's signature, and its log
    is the one recorded (length and checksum)."""
    log, _ = trial_paths(out, trial)
    record = vouched_record(log)
    return (record is not None and record.get("signature") == trial.signature()
            and record.get("rows") == trial.expected_rows)


def write_trial(out: Path, trial: Trial, output: TrialOutput) -> dict[str, Any]:
    """Write the trial's log, then its record (each atomically); return the record."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=trial.columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(output.rows)
    data = buffer.getvalue().encode("utf-8")
    log, meta = trial_paths(out, trial)
    write_atomically(log, data)
    record = {**trial.identity(), "signature": trial.signature(), **output.before,
              "rows": len(output.rows), "sha256": hashlib.sha256(data).hexdigest(),
              **output.after}
    write_json(meta, record)
    return record


def run_trial(trial: Trial, out: Path) -> dict[str, Any]:
    """Produce one trial and write its log and record; return the record."""
    return write_trial(out, trial, trial.produce(out))


@dataclass(frozen=True)
class RunFacts:
    """What one pass of :func:`run_trials` did."""

    ran: int  # trials produced (the others were complete)
    jobs: int  # worker processes used
    wall_time_s: float


def run_trials(trials: Sequence[T], out: Path, jobs: int | None = None,
               on_done: Callable[[T, dict[str, Any] | None], None] | None = None,
               run: Callable[[T, Path], dict[str, Any]] = run_trial) -> RunFacts:
    """Run every trial not already complete in ``out``, over ``jobs`` processes (default: one
    per core, at most one per trial).

    ``on_done(trial, record)`` is called in this process after each trial (``record`` is None
    for a trial that was already complete). ``run(trial, out)`` produces and writes one trial;
    it must be a module-level function when ``jobs`` exceeds one.
    """
    out.mkdir(parents=True, exist_ok=True)
    complete = [is_complete(out, trial) for trial in trials]
    pending = [trial for trial, done in zip(trials, complete, strict=True) if not done]
    if on_done is not None:
        for trial, done in zip(trials, complete, strict=True):
            if done:
                on_done(trial, None)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(pending) or 1))
    start = time.perf_counter()
    if jobs == 1:
        for trial in pending:
            record = run(trial, out)
            if on_done is not None:
                on_done(trial, record)
    elif pending:
        run_parallel(partial(run, out=out), pending, jobs, on_done)
    return RunFacts(len(pending), jobs, time.perf_counter() - start)


def read_rows(log: Path, columns: Sequence[str] | None = None) -> list[dict[str, str]]:
    """The rows of a trial log (raises OSError, ValueError or csv.Error for an unreadable one,
    and :class:`~hrc_asp.errors.StudyError` when ``columns`` is given and the header is not
    exactly those)."""
    with log.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        rows = list(reader)
    if columns is not None and tuple(reader.fieldnames or ()) != tuple(columns):
        raise StudyError(f"{log}: not the columns of this study's logs")
    return rows


def recorded_logs(folder: Path, parse: Callable[[Path, list[dict[str, str]]], Parsed], *,
                  names: Iterable[str] | None = None, columns: Sequence[str] | None = None,
                  kind: str | None = None, unchecked_length: str | None = None,
                  ) -> tuple[list[Parsed], list[str]]:
    """Every log in ``folder/trials`` that its record vouches for, parsed, and the names of the
    logs that are not one, which are left out.

    :param parse: ``parse(path, rows)`` turns one log's rows into what the study reads; raising
        OSError, ValueError, KeyError or csv.Error leaves the log out.
    :param names: the trials to read (a missing log is not named); None reads every
        ``*.csv`` in the folder, sorted by file name.
    :param columns: the header a log must have exactly (None: any).
    :param kind: a key every record of this study holds (a record without it is foreign).
    :param unchecked_length: for records written before logs were checksummed: the record's
        key holding the number of rows, which must then agree with the log (None: a record
        without a checksum vouches for nothing).
    """
    trials = folder / "trials"
    if names is None:
        paths = sorted(trials.glob("*.csv"))
    else:
        paths = [trials / f"{name}.csv" for name in names]
    parsed, ignored = [], []
    for path in paths:
        value = _recorded_log(path, parse, columns, kind, unchecked_length)
        if value is not None:
            parsed.append(value[0])
        elif names is None or path.exists():
            ignored.append(terminal_safe(path.name))
    return parsed, ignored


def _recorded_log(path: Path, parse: Callable[[Path, list[dict[str, str]]], Parsed],
                  columns: Sequence[str] | None, kind: str | None,
                  unchecked_length: str | None) -> tuple[Parsed] | None:
    """``(parse(path, rows),)`` if the record beside ``path`` vouches for it, else None."""
    record = read_record(path)
    if record is None or (kind is not None and kind not in record):
        return None
    checksummed = unchecked_length is None or "sha256" in record
    if checksummed and not log_matches_record(path, record):
        return None
    try:
        rows = read_rows(path, columns)
        value = parse(path, rows)
    except (OSError, ValueError, KeyError, csv.Error):
        return None
    if not checksummed and record.get(unchecked_length) != len(rows):
        return None
    return (value,)


def ignored_note(ignored: list[str]) -> str:
    """One line naming files left out as not recorded trials (the first five)."""
    shown = ", ".join(ignored[:5]) + (f" and {len(ignored) - 5} more" if len(ignored) > 5 else "")
    return f"ignored {len(ignored)} file(s) that are not recorded trials of this study: {shown}"
