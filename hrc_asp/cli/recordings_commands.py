"""The ``recordings`` command of ``hrc-asp``: check, summarize and export the recordings of
people playing beside a robot (``validate``, ``summary``, ``export``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import add_command
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments.recordings import read_recordings, recording_paths, validate_recording
from hrc_asp.experiments.recordings_tables import (
    GROUPS,
    SUMMARY_COLUMNS,
    TABLES,
    summarize,
    table_columns,
    table_format,
    table_rows,
    write_table,
)
from hrc_asp.output import terminal_safe

_PATHS_HELP = "recording files (.jsonl) or folders of them"


def recording_files(paths: list[Path]) -> list[Path]:
    """The recording files ``paths`` name (files as given, folders by their ``*.jsonl``); a
    path that is not there, or a folder without recordings, is refused."""
    files: list[Path] = []
    for path in paths:
        if not path.exists():
            raise ConfigurationError(f"{path}: no such file or folder")
        found = recording_paths([path])
        if not found:
            raise ConfigurationError(f"{path}: no recordings (*.jsonl) in this folder")
        files += found
    return files


def _cmd_validate(args: argparse.Namespace) -> int:
    files = recording_files(args.paths)
    bad = 0
    for path in files:
        notes: list[str] = []
        problems = validate_recording(path, notes=notes)
        shown = terminal_safe(path)
        for problem in map(terminal_safe, problems):  # each names the file
            print(problem if problem.startswith(shown) else f"{shown}: {problem}")
        for note in notes:
            print(f"note: {terminal_safe(note)}")
        bad += bool(problems)
    print(f"{len(files)} recording{'s' * (len(files) != 1)}, "
          f"{'all valid' if not bad else f'{bad} with problems'}")
    return 1 if bad else 0


def _cell(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.2f}"
    return terminal_safe(value)


def _print_table(heading: str, rows: list[dict[str, Any]]) -> None:
    names = [column.name for column in SUMMARY_COLUMNS]
    names[0] = heading
    table = [names] + [[_cell(row[column.name]) for column in SUMMARY_COLUMNS] for row in rows]
    widths = [max(len(row[k]) for row in table) for k in range(len(names))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())


def _cmd_summary(args: argparse.Namespace) -> int:
    recordings = read_recordings(recording_files(args.paths))
    groups = GROUPS if args.by is None else (args.by,)
    summaries = {by: summarize(recordings, by) for by in groups}
    if args.json:
        json.dump(summaries, sys.stdout, indent=1)
        print()
        return 0
    for number, by in enumerate(groups):
        if number:
            print()
        _print_table(by, summaries[by])
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    out: Path = args.out
    table_format(out)  # a wrong suffix is refused before anything is read
    if out.exists() and not args.force:
        raise ConfigurationError(f"{out}: exists already; give --force to replace it")
    if out.exists() and not out.is_file():
        raise ConfigurationError(f"{out}: not a regular file")
    recordings = read_recordings(recording_files(args.paths))
    rows = table_rows(recordings, args.table)
    write_table(out, table_columns(args.table), rows)
    print(f"{len(recordings)} recording{'s' * (len(recordings) != 1)}: {len(rows)} "
          f"{args.table} rows -> {terminal_safe(out)}")
    return 0


def add_recordings_commands(commands: Any, problem_help: str) -> None:
    """Add ``recordings validate|summary|export`` to the ``hrc-asp`` parser (``commands``: what
    ``add_subparsers`` returned; ``problem_help`` is unused: it takes no problem)."""
    group = commands.add_parser(
        "recordings", help="validate, summarize and export recordings of people playing",
        description="The recordings that 'hrc-asp serve' writes (one JSON-lines file per "
                    "participant): check them, summarize them per participant and per "
                    "condition, export them as tables (CSV or Parquet).")
    actions = group.add_subparsers(dest="action", required=True, metavar="ACTION")
    validate = add_command(
        actions, "validate", _cmd_validate, help="check recordings",
        description="Check each recording: its format, every event, and that each finished "
                    "episode replays in the team environment to the schedule and makespan it "
                    "recorded. One line per problem; exit 1 if there is any.")
    validate.add_argument("paths", type=Path, nargs="+", metavar="PATH", help=_PATHS_HELP)
    summary = add_command(
        actions, "summary", _cmd_summary, help="per participant and per condition",
        description="Per participant and per condition: episodes started and finished, wanted "
                    "and unwanted, the finished episodes' mean makespan, decisions and their "
                    "mean time, rests (decisions to wait) and resumes (sessions rebuilt after "
                    "an interruption).")
    summary.add_argument("paths", type=Path, nargs="+", metavar="PATH", help=_PATHS_HELP)
    summary.add_argument("--by", choices=GROUPS, default=None,
                         help="one table only, by participant or by condition (default: both)")
    summary.add_argument("--json", action="store_true", help="the tables as JSON")
    export = add_command(
        actions, "export", _cmd_export, help="recordings as a CSV or Parquet table",
        description="One row per decision (the state the participant saw, the options, the "
                    "choice, wall-clock and simulated times, the robot's move), per episode "
                    "(verdict, makespan, fatigue, rests, resumes, schedule) or per team step. "
                    "Lists are JSON text in CSV and list columns in Parquet (pip install "
                    "'hrc-asp[parquet]').")
    export.add_argument("paths", type=Path, nargs="+", metavar="PATH", help=_PATHS_HELP)
    export.add_argument("-o", "--out", type=Path, required=True, metavar="OUT",
                        help="the table to write: OUT.csv or OUT.parquet")
    export.add_argument("--table", choices=TABLES, default="decisions",
                        help="one row per decision, episode or team step (default: decisions)")
    export.add_argument("--force", action="store_true", help="replace OUT if it exists")
