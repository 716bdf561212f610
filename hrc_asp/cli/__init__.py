"""The ``hrc-asp`` command line: one sub-command per job, in ten groups.

:mod:`~hrc_asp.cli.problem_commands` (``validate``, ``stats``, ``solve``, ``generate``),
:mod:`~hrc_asp.cli.suite_commands` (``problems``),
:mod:`~hrc_asp.cli.study_commands` (``reproduce``, ``train``, ``sequence``, ``plot``),
:mod:`~hrc_asp.cli.scale_commands` (``scale``), :mod:`~hrc_asp.cli.evaluate_commands`
(``evaluate``),
:mod:`~hrc_asp.cli.hrc_commands` (``train-hrc``, ``hrc-study``, ``cross-play``, ``hrc-compare``,
``play``), :mod:`~hrc_asp.cli.tune_commands` (``tune``),
:mod:`~hrc_asp.cli.import_commands` (``import``, ``export``), :mod:`~hrc_asp.cli.fit_commands`
(``fit-human``), :mod:`~hrc_asp.cli.recordings_commands` (``recordings``) and
:mod:`~hrc_asp.cli.serve_commands` (``serve``); what they share is in
:mod:`~hrc_asp.cli.common`. Exit status: 0 done, 1 no result (or a file that cannot be
written, or standard output closed: by its reader, or from the start), 2 bad input, 130
interrupted.
"""

from __future__ import annotations

import argparse
import errno
import io
import os
import sys
import warnings
from collections.abc import Sequence

from hrc_asp import __version__
from hrc_asp.cli.common import data_dir_given, error, problem_help, show_warning, shown_line
from hrc_asp.cli.evaluate_commands import add_evaluate_command
from hrc_asp.cli.fit_commands import add_fit_commands
from hrc_asp.cli.hrc_commands import add_hrc_commands
from hrc_asp.cli.import_commands import add_import_command
from hrc_asp.cli.problem_commands import add_problem_commands
from hrc_asp.cli.recordings_commands import add_recordings_commands
from hrc_asp.cli.scale_commands import add_scale_commands
from hrc_asp.cli.serve_commands import add_serve_command
from hrc_asp.cli.study_commands import add_study_commands
from hrc_asp.cli.suite_commands import add_suite_commands
from hrc_asp.cli.tune_commands import add_tune_commands
from hrc_asp.errors import HrcAspError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hrc-asp`` (one sub-command per job)."""
    parser = argparse.ArgumentParser(
        prog="hrc-asp",
        description="Assembly sequence planning with reinforcement learning and human-robot "
                    "collaboration.")
    parser.add_argument("--version", action="version", version=f"hrc-asp {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    shared_help = problem_help()
    add_problem_commands(commands, shared_help)
    add_suite_commands(commands, shared_help)
    add_study_commands(commands, shared_help)
    add_scale_commands(commands, shared_help)
    add_hrc_commands(commands, shared_help)
    add_tune_commands(commands, shared_help)
    add_evaluate_command(commands, shared_help)
    add_import_command(commands, shared_help)
    add_fit_commands(commands, shared_help)
    add_recordings_commands(commands, shared_help)
    add_serve_command(commands, shared_help)
    return parser


class _OutputClosed(OSError):
    """A write to a standard output that was closed when the command started."""

    def __str__(self) -> str:
        return "cannot write the output: standard output is closed"


class _ClosedOutput(io.TextIOBase):
    """Standard output of a command started with it closed (``hrc-asp ... >&-``): Python has
    none then, and a write would fail as an AttributeError; this one fails as an OSError that
    says why (one line, exit 1, as a write error of any Unix tool)."""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        raise _OutputClosed(errno.EBADF, "standard output is closed")


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hrc-asp``; return the exit status (0 ok, 1 no result, 2 bad input)."""
    if sys.stdout is None:  # a command that writes nothing there (generate --out) still runs
        sys.stdout = _ClosedOutput()
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        try:
            with data_dir_given(args):
                status = args.run(args)
            sys.stdout.flush()  # a reader that went away is found here, not at exit
            return status
        except BrokenPipeError:
            return _reader_gone()
        except HrcAspError as exc:  # bad input, named by the library
            return error(exc)
        except OSError as exc:
            print(f"hrc-asp: error: {shown_line(exc)}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            print("hrc-asp: interrupted", file=sys.stderr)
            return 130


def _reader_gone() -> int:
    """Stop quietly when the reader of standard output has closed it (``hrc-asp ... | head
    -1``): what is still buffered goes to the null device, so the interpreter's flush at exit
    does not fail again; the exit status is 1, as Python's own for a broken pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is not a file descriptor (captured in a test)
        pass
    return 1


if __name__ == "__main__":
    sys.exit(main())
