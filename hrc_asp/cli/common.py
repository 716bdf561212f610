"""What every command group of ``hrc-asp`` shares: argument types, exit codes, messages.

The argument types turn a command-line word into a value or raise
``argparse.ArgumentTypeError``, so a bad argument is a usage error (exit 2) before any work
starts. :func:`error` and :func:`show_warning` print a library message as one terminal-safe line.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TextIO

from threadpoolctl import threadpool_limits

from hrc_asp.checks import MAX_SECONDS, seconds_text, shorten
from hrc_asp.errors import ConfigurationError, ProblemError
from hrc_asp.experiments.runner import BACKENDS, check_backend
from hrc_asp.humans.registry import check_model_spec, option_value
from hrc_asp.mdp.rules import CONFLICT_RULES, TeamRules
from hrc_asp.output import terminal_safe
from hrc_asp.problem.io import builtin_problems
from hrc_asp.problem.suite import DATA_ENV
from hrc_asp.seeding import MAX_SEED, seeds_text

EXIT_USAGE = 2  # bad input: a malformed problem file or wrong arguments (argparse uses 2 too)
MAX_SEEDS = 10_000  # seeds in one --seeds list
SEED_HELP = f"random seed, 0 to {MAX_SEED} (default: 0)"

#: Beside a policy that `train` or `train-hrc` saved: the run's episode log.
EPISODES_FILE = "episodes.csv"


def limit_threads(threads: int) -> None:
    """Train on ``threads`` threads, torch's and NumPy's BLAS alike: the networks and matrices
    here are small, so more threads mostly wait on each other (and NumPy's default is every
    core)."""
    import torch  # for the training commands only: the others start without it

    torch.set_num_threads(threads)
    threadpool_limits(limits=threads)


def add_command(commands: Any, name: str, run: Callable[[argparse.Namespace], int],
                **kwargs: Any) -> argparse.ArgumentParser:
    """Add the sub-command ``name`` (``kwargs``: ``help``, ``description``, as for
    ``add_parser``) that ``run(args)`` carries out; return its parser."""
    parser = commands.add_parser(name, **kwargs)
    parser.set_defaults(run=run)
    parser.add_argument("--data-dir", type=Path, default=None, metavar="DIR",
                        help=f"the folder of the published data the benchmark suite reads "
                             f"(default: ${DATA_ENV})")
    return parser


@contextlib.contextmanager
def data_dir_given(args: argparse.Namespace) -> Iterator[None]:
    """Name ``--data-dir`` in :data:`~hrc_asp.problem.suite.DATA_ENV` while a command runs, so
    the suite (and every worker process the command starts) reads from it; a folder that is not
    there is refused first."""
    folder = getattr(args, "data_dir", None)
    if folder is None:
        yield
        return
    if not folder.is_dir():
        raise ProblemError(f"--data-dir {folder}: no such folder")
    before = os.environ.get(DATA_ENV)
    os.environ[DATA_ENV] = str(folder.resolve())
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(DATA_ENV, None)
        else:
            os.environ[DATA_ENV] = before


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Add where a study command's trials run: ``--jobs N``, ``--backend local|ray`` and
    ``--address ADDR`` (check the last two with :func:`check_backend_arguments`)."""
    parser.add_argument("--jobs", type=_positive_int, default=None,
                        help="parallel workers (default: one per core)")
    parser.add_argument("--backend", choices=BACKENDS, default="local",
                        help="where the trials run: a local process pool (default) or Ray "
                             "(pip install 'hrc-asp[ray]'); --jobs bounds the trials in "
                             "flight on either")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="with --backend ray: the cluster to use (HOST:PORT as 'ray start "
                             "--head' prints it, ray://HOST:PORT or auto; default: start a "
                             "local Ray with --jobs CPUs)")


def check_backend_arguments(args: argparse.Namespace) -> None:
    """Refuse ``--address`` without ``--backend ray``, a malformed address, or the Ray backend
    without Ray installed, as a :class:`~hrc_asp.errors.ConfigurationError` (one line, exit
    2), before any work starts."""
    check_backend(args.backend, args.address)


def add_team_rule_arguments(parser: argparse.ArgumentParser, *, stochastic: bool = True,
                            scope: str = "") -> None:
    """Add the team rules' options to a team command's parser: ``--conflict-rule``,
    ``--fatigue-constraint`` and, with ``stochastic``, ``--stochastic`` and ``--std-fraction``
    (:func:`team_rules` reads them). ``scope`` begins each help text (``"with --team: "``)."""
    parser.add_argument("--conflict-rule", choices=CONFLICT_RULES, default=None,
                        help=f"{scope}after both picked the same task (the human gets it), the "
                             "robot decides again at once (redecide) or waits for the next "
                             "completion (wait) (default: redecide)")
    parser.add_argument("--fatigue-constraint", action="store_true",
                        help=f"{scope}the human's fatigue limit as a hard constraint (it may not "
                             "start a task that would end above it, and rests) instead of a "
                             "verdict")
    if stochastic:
        parser.add_argument("--stochastic", action="store_true", help="stochastic task times")
        parser.add_argument("--std-fraction", type=_nonnegative, default=None, metavar="F",
                            help="with --stochastic: the standard deviation of a task's time, "
                                 "relative to it (default: 0.1)")


def team_rules(args: argparse.Namespace) -> TeamRules:
    """The :class:`~hrc_asp.mdp.rules.TeamRules` that a team command's options give
    (:func:`add_team_rule_arguments`); ``--std-fraction`` without ``--stochastic`` is refused."""
    stochastic = getattr(args, "stochastic", False)
    spread = getattr(args, "std_fraction", None)
    if spread is not None and not stochastic:
        raise ConfigurationError("--std-fraction applies with --stochastic only")
    given = {} if spread is None else {"std_fraction": spread}
    return TeamRules(conflict_rule=args.conflict_rule or CONFLICT_RULES[0],
                     fatigue_constraint=args.fatigue_constraint, stochastic=stochastic, **given)


def team_rule_options_given(args: argparse.Namespace) -> list[str]:
    """The team rules' options given on the command line (where a command refuses them)."""
    return [option for option, given in (("--conflict-rule", args.conflict_rule is not None),
                                         ("--fatigue-constraint", args.fatigue_constraint))
            if given]


def add_human_arguments(parser: argparse.ArgumentParser, scope: str = "") -> None:
    """Add ``--human-model MODEL`` and ``--human-option KEY=VALUE`` (repeatable) to a team
    command's parser; ``scope`` begins each help text (``"with --team: "``)."""
    parser.add_argument("--human-model", type=_human_model, default=None, metavar="MODEL",
                        help=f"{scope}a registered human model (preference, fatigued, "
                             "fatigued-fast, fatigued-slow, fatigued-slow-recovery, "
                             "fatigued-fast-recovery, boltzmann, boltzmann-fatigued, adaptive, "
                             "randomized, fitted, or an installed plug-in), fitted:PATH (a file "
                             "that fit-human wrote) or module:Class (its module found in the "
                             "working folder or on the Python path; default: the problem's "
                             "[human] model)")
    parser.add_argument("--human-option", type=_option, action="append", metavar="KEY=VALUE",
                        help=f"{scope}a parameter of the human model (repeatable)")


def add_seeds_argument(parser: argparse.ArgumentParser, default: tuple[int, ...] | None,
                       what: str = "", shown: str | None = None) -> None:
    """Add ``--seeds`` (see :func:`_seeds`): ``what`` begins the help (what the seeds are for),
    ``shown`` is the default as the help gives it (default: the count of seeds ``0..n-1``, or
    the seeds as ``--seeds`` takes them)."""
    if shown is None and default is not None:
        shown = str(len(default)) if default == tuple(range(len(default))) else \
            seeds_text(default)
    parser.add_argument("--seeds", type=_seeds, default=default,
                        help=(f"{what}: " if what else "") + "a count (5), a list (1,3,7) or a "
                             f"range (2-6) of seeds; at most {MAX_SEEDS} seeds, each 0 to "
                             f"{MAX_SEED}" + ("" if shown is None else f" (default: {shown})"))


def add_training_arguments(parser: argparse.ArgumentParser, layout: str) -> None:
    """Add what every command that trains and saves one policy takes: ``--seed``,
    ``--threads``, ``--out`` (required), the hyperparameters
    (:func:`add_hyperparameter_arguments`) and ``--tensorboard`` (events under
    ``DIR/layout``)."""
    parser.add_argument("--seed", type=_seed, default=0, help=SEED_HELP)
    parser.add_argument("--threads", type=_positive_int, default=1,
                        help="torch and BLAS threads (default: 1)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the saved policy")
    add_hyperparameter_arguments(parser)
    add_tensorboard_argument(parser, layout)


def problem_help() -> str:
    """The help text of a problem argument (it names the built-in problems)."""
    builtins = builtin_problems()
    return (f"a built-in problem ({', '.join(builtins)}), a benchmark suite entry (e.g. "
            f"salbp/tonge70: 'hrc-asp problems' lists them) or a TOML file; a built-in or entry "
            f"name always means that problem (write ./{builtins[0]} for a file of that name); "
            f"NAME+hrc adds derived HRC data (robot capability and times, ergonomic loads) "
            f"to a problem that has none")


# ----------------------------------------------------------------------------- argument types


_UNITS = {"": 1, "b": 1, "k": 2**10, "kib": 2**10, "m": 2**20, "mib": 2**20, "g": 2**30,
          "gib": 2**30, "kb": 10**3, "mb": 10**6, "gb": 10**9}


def _memory_size(text: str) -> int:
    """A memory size: bytes, or a number with a unit (``512MiB``, ``2GiB``, ``1.5GB``)."""
    number = text.strip().rstrip("BbIiKkMmGg")
    unit = text.strip()[len(number):].lower()
    try:
        value = float(number)
    except ValueError:
        value = -1.0
    if unit not in _UNITS or not 1 <= value * _UNITS.get(unit, 0) <= 2**50:
        raise argparse.ArgumentTypeError(f"expected a memory size such as 2GiB or 512MiB, got "
                                         f"{text!r}")
    return int(value * _UNITS[unit])


def _seconds(text: str) -> float:
    """A positive number of seconds, below :data:`~hrc_asp.checks.MAX_SECONDS`."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0 < value < MAX_SECONDS:
        raise argparse.ArgumentTypeError(
            f"expected {seconds_text()}, got {shorten(repr(text))}")
    return value


def _is_float(text: str) -> bool:
    """Whether ``text`` reads as a finite number (``1e6``, ``2.5``) though not as an integer."""
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _int_in(text: str, low: int, high: int, what: str) -> int:
    """``text`` as an integer from ``low`` to ``high``; the refusal says it expected ``what``."""
    try:
        value = int(text)
    except ValueError:
        digits = ", written in digits," if _is_float(text) else ","  # 1e6 is not read
        raise argparse.ArgumentTypeError(f"expected {what}{digits} got {shorten(repr(text))}"
                                         ) from None
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"expected {what}, got {shorten(text.strip())}")
    return value


def _bounded_int(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer from ``low`` to ``high`` (no upper bound if ``None``)."""
    if high is None:  # the largest integer the libraries take as a count or size
        what = f"{'a positive integer' if low == 1 else f'an integer >= {low}'} (at most " \
               f"{sys.maxsize})"
    else:
        what = f"an integer between {low} and {high}"

    def parse(text: str) -> int:
        return _int_in(text, low, sys.maxsize if high is None else high, what)

    parse.__name__ = "integer"  # argparse names the type in some messages
    return parse


_positive_int = _bounded_int(1)


def _seed(text: str) -> int:
    """A random seed: an integer from 0 to :data:`MAX_SEED`."""
    return _int_in(text, 0, MAX_SEED, f"a seed between 0 and {MAX_SEED}")


def _seeds(text: str) -> tuple[int, ...]:
    """``5`` means seeds 0..4; ``1,3,7``, ``2-6`` and ``1,4-6`` name seeds.

    At most :data:`MAX_SEEDS` seeds, each from 0 to :data:`MAX_SEED`; sizes are checked before
    any list is built.
    """
    usage = "a count (5), a list (1,3,7) or a range (2-6) of seeds"
    too_many = f"at most {MAX_SEEDS} seeds, got"
    if "," not in text and "-" not in text:
        try:
            count = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {usage}, got "
                                             f"{shorten(repr(text))}") from None
        if count < 1:
            raise argparse.ArgumentTypeError(f"expected {usage}: at least one seed, got {count}")
        if count > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"{too_many} {shorten(text.strip())}")
        return tuple(range(count))
    ranges: list[range] = []
    for part in text.split(","):
        low, dash, high = part.partition("-")
        if not low.strip() or (dash and not high.strip()):
            raise argparse.ArgumentTypeError(f"expected {usage}, got {shorten(repr(part))}")
        first = _int_in(low, 0, MAX_SEED, f"{usage}, seeds between 0 and {MAX_SEED}, in "
                        f"{shorten(repr(part))}")
        last = _int_in(high, 0, MAX_SEED, f"{usage}, seeds between 0 and {MAX_SEED}, in "
                       f"{shorten(repr(part))}") if dash else first
        if last < first:
            raise argparse.ArgumentTypeError(f"the range {first}-{last} is empty (write "
                                             f"{last}-{first})")
        ranges.append(range(first, last + 1))
        if sum(map(len, ranges)) > MAX_SEEDS:
            raise argparse.ArgumentTypeError(f"{too_many} more in {shorten(repr(text))}")
    return tuple(dict.fromkeys(seed for r in ranges for seed in r))


def _nonnegative(text: str) -> float:
    """A finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {shorten(repr(text))}"
                                         ) from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got "
                                         f"{shorten(repr(text))}")
    return value


def _probability(text: str) -> float:
    """A number from 0 to 1."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {value}")
    return value


def _names(text: str) -> tuple[str, ...]:
    """A comma-separated list of names (at least one)."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of names")
    return names


def _human_model(text: str) -> str:
    """A ``--human-model`` argument: a name, or a well-formed ``module:Class`` (imported when the
    command runs)."""
    try:
        return check_model_spec(text)
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _option(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as a number or true/false when it looks like one."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key, option_value(value)


def toml_value(value: str, text: str) -> object:
    """VALUE of a ``--set`` argument ``text``: a TOML value, or a bare word as a string."""
    try:
        return tomllib.loads(f"value = {value.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        # A bare word is a string (e.g. noise_resample=episode); anything else that TOML
        # cannot read (2,000, [64, 64, True) is refused here.
        if not value.strip().replace("_", "").replace("-", "").isalpha():
            raise argparse.ArgumentTypeError(
                f"{text!r}: the value must be a TOML value (a number, true/false, a "
                f"\"string\" or a [list]), or a bare word") from None
        return value.strip()


_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _hyperparameter(text: str) -> tuple[str, object]:
    """``KEY=VALUE``: a hyperparameter's bare name and a TOML value (:func:`toml_value`)."""
    key, sep, value = text.partition("=")
    if not sep or not _KEY.fullmatch(key.strip()) or not value.strip():
        raise argparse.ArgumentTypeError(
            f"expected KEY=VALUE with KEY a hyperparameter's name (e.g. learning_rate=3e-4), "
            f"got {shorten(repr(text))}")
    return key.strip(), toml_value(value, text)


def add_hyperparameter_arguments(parser: argparse.ArgumentParser, scope: str = "") -> None:
    """Add ``--hyperparameters FILE`` and ``--set KEY=VALUE`` to a training command (read
    them with :func:`hyperparameter_overrides`); ``scope`` ends their help (e.g. which
    learners they apply to)."""
    parser.add_argument("--hyperparameters", type=Path, default=None, metavar="FILE",
                        help="a TOML file whose [params] table sets hyperparameters over the "
                             "learner's defaults (the format of the best.toml that "
                             "'hrc-asp tune' writes)")
    parser.add_argument("--set", type=_hyperparameter, action="append", metavar="KEY=VALUE",
                        help="a hyperparameter over the learner's own and the file's, VALUE in "
                             "TOML syntax (learning_rate=3e-4, net_arch=[128,128]); repeatable"
                             + scope)


def _parameters_file(path: Path) -> dict[str, Any]:
    """The ``[params]`` table of a hyperparameter file (bad files raise, naming it)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigurationError(f"{path}: cannot read the hyperparameter file "
                                 f"({exc.strerror or exc})") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigurationError(f"{path}: not a TOML file ({exc})") from None
    params = data.get("params")
    if not isinstance(params, dict):
        raise ConfigurationError(f"{path}: no [params] table of hyperparameters")
    return dict(params)


def hyperparameter_overrides(args: argparse.Namespace,
                             check: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    """The hyperparameters a command sets: ``--hyperparameters FILE``'s, then ``--set`` over
    them, each checked by ``check`` (which raises
    :class:`~hrc_asp.errors.ConfigurationError` naming a bad key or value), before any
    training; the file's own problems name the file."""
    overrides: dict[str, Any] = {}
    if args.hyperparameters is not None:
        overrides = _parameters_file(args.hyperparameters)
        try:
            check(overrides)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{args.hyperparameters}: {exc}") from None
    given: set[str] = set()
    for key, value in args.set or ():
        if key in given:
            raise ConfigurationError(f"--set {key} is given twice")
        given.add(key)
        overrides[key] = value
    check(overrides)
    return overrides


def add_tensorboard_argument(parser: argparse.ArgumentParser, layout: str) -> None:
    """Add ``--tensorboard DIR`` (check it with :func:`check_tensorboard`)."""
    parser.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                        help=f"write TensorBoard scalars (losses, entropy, exploration rate, "
                             f"episode metrics) under DIR/{layout} (pip install "
                             f"'hrc-asp[tensorboard]')")


def check_tensorboard(args: argparse.Namespace) -> None:
    """Refuse ``--tensorboard`` without TensorBoard installed (one line, exit 2), before
    any work starts."""
    if args.tensorboard is not None:
        from hrc_asp.policies.telemetry import require_tensorboard  # SB3, here only

        require_tensorboard()


# ----------------------------------------------------------------------------- messages


def shown_line(exc: BaseException | str) -> str:
    """A message as one terminal-safe line (whitespace folded, control characters escaped)."""
    return terminal_safe(" ".join(str(exc).split()))


def error(exc: BaseException | str, where: Path | str | None = None, what: str = "") -> int:
    """Print ``hrc-asp: error: ...`` (one line, naming ``where`` if the message does not).

    :param exc: the error or its message
    :param where: the file or folder the error is about
    :param what: what ``where`` is not (the message then follows in parentheses)
    :return: :data:`EXIT_USAGE`, for a command to return
    """
    message = shown_line(exc)
    if where is not None and terminal_safe(where) not in message:
        message = f"{terminal_safe(where)}: {what + ' (' + message + ')' if what else message}"
    print(f"hrc-asp: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def warn(message: str) -> None:
    """Print ``warning: message`` on one line."""
    print(f"warning: {shown_line(message)}", file=sys.stderr)


def show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 file: TextIO | None = None, line: str | None = None) -> None:
    """Print a warning as ``warning: message`` on one line, without Python's source line.

    A replacement for :func:`warnings.showwarning`.
    """
    stream = sys.stderr if file is None else file
    with contextlib.suppress(OSError):  # a closed stream, as warnings itself tolerates
        stream.write(f"warning: {shown_line(str(message))}\n")
