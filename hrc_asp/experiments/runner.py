"""The resumable trial loop every study runs on: signatures, atomic trial files, a parallel map.

A study is a list of trials. Each trial has a name, a signature (a hash of everything that
decides its numbers, :func:`signature_of`) and a function that produces its rows; the runner
writes them as ``trials/<name>.csv`` and then ``trials/<name>.json``, the trial's record, which
holds the signature and the log's row count and SHA-256. Both are written atomically
(temporary file, then rename). A rerun skips every trial whose record has the trial's current
signature and describes the log beside it, and produces the others again, so an interrupted
study resumes; since a trial's numbers depend only on its own seed, the trial logs equal an
uninterrupted run's byte for byte (the records differ only in their wall times).

Two backends run the pending trials: the local process pool (``backend="local"``, the
default), whose workers write their trials into ``out`` themselves, and Ray
(``backend="ray"``, :mod:`hrc_asp.experiments.ray_backend`), whose tasks write into a
temporary folder on their own machine and send every file back, which this process then writes
into ``out`` the same way, the trial's record last. The same code makes the bytes in both, so
the logs are the same.

Reading back, :func:`recorded_logs` trusts a log only when its record vouches for it, and names
the files it leaves out.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, ClassVar, Literal, Protocol, TypeVar

from hrc_asp.errors import ConfigurationError, StudyError
from hrc_asp.experiments.parallel import run_parallel
from hrc_asp.output import csv_text, terminal_safe, write_atomically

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
    data = csv_text(trial.columns, output.rows).encode("utf-8")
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


#: How :func:`run_trials` runs the pending trials.
Backend = Literal["local", "ray"]
BACKENDS: tuple[str, ...] = ("local", "ray")


def produce_detached(trial: Trial, run: Callable[[Trial, Path], dict[str, Any]],
                     ) -> dict[str, bytes]:
    """Run ``run(trial, folder)`` into a fresh temporary folder and return every file it wrote,
    by path relative to the folder (POSIX separators): what a worker on another machine sends
    back for :func:`write_detached`."""
    with tempfile.TemporaryDirectory(prefix="hrc-asp-trial-") as tmp:
        folder = Path(tmp)
        run(trial, folder)
        return {path.relative_to(folder).as_posix(): path.read_bytes()
                for path in sorted(folder.rglob("*")) if path.is_file()}


def write_detached(out: Path, trial: Trial, files: dict[str, bytes]) -> dict[str, Any]:
    """Write the files :func:`produce_detached` returned into ``out`` (each atomically; the
    trial's log next to last and its record last, so a record vouches only for a whole trial);
    return the record."""
    log, meta = (path.relative_to(out).as_posix() for path in trial_paths(out, trial))
    if log not in files or meta not in files:
        raise StudyError(f"trial {trial.name}: a worker sent back no log and record")
    root = out.resolve()
    for name in files:
        if Path(name).is_absolute() or not (out / name).resolve().is_relative_to(root):
            raise StudyError(f"trial {trial.name}: a worker sent back a file outside the "
                             f"results folder: {terminal_safe(name)}")
    for name in [*(n for n in files if n not in (log, meta)), log, meta]:
        write_atomically(out / name, files[name])
    record = json.loads(files[meta])
    return record if isinstance(record, dict) else {}


@dataclass(frozen=True)
class RunFacts:
    """What one pass of :func:`run_trials` did."""

    ran: int  # trials produced (the others were complete)
    jobs: int  # worker processes (or Ray tasks in flight) used
    wall_time_s: float


def check_backend(backend: str, address: str | None) -> None:
    """Refuse an unknown backend, an address without the Ray backend, or for Ray a missing Ray
    or an address that is not one or does not answer, as a
    :class:`~hrc_asp.errors.ConfigurationError`."""
    if backend not in BACKENDS:
        raise ConfigurationError(f"unknown backend {backend!r} (known: {', '.join(BACKENDS)})")
    if backend == "local":
        if address is not None:
            raise ConfigurationError("an address is for the Ray backend only (--backend ray)")
        return
    from hrc_asp.experiments import ray_backend

    ray_backend.require_ray()
    if address is not None:
        ray_backend.check_reachable(address)


def run_trials(trials: Sequence[T], out: Path, jobs: int | None = None,
               on_done: Callable[[T, dict[str, Any] | None], None] | None = None,
               run: Callable[[T, Path], dict[str, Any]] = run_trial,
               backend: Backend = "local", address: str | None = None) -> RunFacts:
    """Run every trial not already complete in ``out``, over ``jobs`` processes (default: one
    per core, at most one per trial).

    ``on_done(trial, record)`` is called in this process after each trial (``record`` is None
    for a trial that was already complete). ``run(trial, out)`` produces and writes one trial;
    it must be a module-level function when ``jobs`` exceeds one or the backend is Ray.

    :param backend: ``"local"`` (a pool of spawned processes, or this process for one job) or
        ``"ray"``: Ray tasks, at most ``jobs`` in flight, on a local Ray of ``jobs`` CPUs
        started here, or with ``address`` on that cluster (default ``jobs`` there: one per
        CPU of the cluster). Both write the same logs.
    :param address: the Ray cluster (``HOST:PORT``, ``ray://HOST:PORT`` or ``auto``; Ray only).
    """
    check_backend(backend, address)
    out.mkdir(parents=True, exist_ok=True)
    complete = [is_complete(out, trial) for trial in trials]
    pending = [trial for trial, done in zip(trials, complete, strict=True) if not done]
    if on_done is not None:
        for trial, done in zip(trials, complete, strict=True):
            if done:
                on_done(trial, None)
    start = time.perf_counter()
    if backend == "ray":
        used = _run_on_ray(pending, out, jobs, address, on_done, run) if pending else 1
        return RunFacts(len(pending), used, time.perf_counter() - start)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(pending) or 1))
    if jobs == 1:
        for trial in pending:
            record = run(trial, out)
            if on_done is not None:
                on_done(trial, record)
    elif pending:
        run_parallel(partial(run, out=out), pending, jobs, on_done)
    return RunFacts(len(pending), jobs, time.perf_counter() - start)


def _run_on_ray(pending: list[T], out: Path, jobs: int | None, address: str | None,
                on_done: Callable[[T, dict[str, Any] | None], None] | None,
                run: Callable[[T, Path], dict[str, Any]]) -> int:
    """The Ray backend of :func:`run_trials`: tasks produce detached, this process writes."""
    from hrc_asp.experiments.ray_backend import run_on_ray

    if address is None:  # a local Ray: as many CPUs as the local pool would have processes
        jobs = max(1, min(jobs or os.cpu_count() or 1, len(pending)))

    def write(trial: T, files: dict[str, bytes]) -> None:
        record = write_detached(out, trial, files)
        if on_done is not None:
            on_done(trial, record)

    return run_on_ray(partial(produce_detached, run=run), pending, jobs, address, write)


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


def warn_ignored(folder: Path, ignored: list[str], stacklevel: int = 2) -> None:
    """One warning naming the files of ``folder/trials`` that :func:`recorded_logs` left out
    (none left out: no warning); ``stacklevel`` counts from the caller, as for
    :func:`warnings.warn`."""
    if ignored:
        warnings.warn(f"{terminal_safe(str(folder / 'trials'))}: {ignored_note(ignored)}",
                      stacklevel=stacklevel + 1)


def require_logs(folder: Path, logs: Sequence[Any], ignored: list[str],
                 kind: str = "trial") -> None:
    """Raise :class:`~hrc_asp.errors.StudyError` when ``folder/trials`` holds no recorded
    ``kind`` log (naming the files left out), else :func:`warn_ignored` (for a report, which
    needs at least one)."""
    if not logs:
        raise StudyError(f"{terminal_safe(str(folder))}: no {kind} results in "
                         f"{terminal_safe(str(folder / 'trials'))}"
                         + (f" ({ignored_note(ignored)})" if ignored else ""))
    warn_ignored(folder, ignored, stacklevel=3)
