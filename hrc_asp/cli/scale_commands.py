"""The scaling command of ``hrc-asp``: ``scale``, the study over product-like problem sizes
and benchmark suite entries."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hrc_asp.cli.common import (
    _bounded_int,
    _memory_size,
    _names,
    _positive_int,
    _seconds,
    _seed,
    add_command,
    add_run_arguments,
    add_seeds_argument,
    check_backend_arguments,
    limit_threads,
    toml_value,
)
from hrc_asp.errors import ConfigurationError
from hrc_asp.experiments import scaling
from hrc_asp.output import terminal_safe
from hrc_asp.policies.registry import learner_names
from hrc_asp.solver.limits import DEFAULT_MEMORY_LIMIT

#: The learners a scaling study may run (those of the single-agent assembly).
SINGLE_AGENT = learner_names("single")

def _sizes(text: str) -> tuple[int, ...]:
    """A comma-separated list of problem sizes (tasks), each from the scaling study's MIN_SIZE
    to MAX_SIZE; repeats are dropped and the list is sorted."""
    parse = _bounded_int(scaling.MIN_SIZE, scaling.MAX_SIZE)
    parts = [part.strip() for part in text.split(",")]
    if not any(parts):
        raise argparse.ArgumentTypeError("expected a comma-separated list of task counts")
    return tuple(sorted({parse(part) for part in parts if part}))


#: What ``--max-episodes none`` stands for: no learner capped.
_NO_CAPS = "*"


def _max_episodes(text: str) -> dict[str, int | None]:
    """``LEARNER=N[,LEARNER=N...]``: at most N episodes for that learner's trials
    (``LEARNER=none``: that learner uncapped; ``none`` alone: every learner uncapped)."""
    if text.strip().lower() == "none":
        return {_NO_CAPS: None}
    caps: dict[str, int | None] = {}
    parse = _bounded_int(100, 10**9)
    for part in text.split(","):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or name not in SINGLE_AGENT:
            raise argparse.ArgumentTypeError(
                f"expected LEARNER=EPISODES or LEARNER=none with a learner from "
                f"{', '.join(SINGLE_AGENT)}, got {part.strip()!r}")
        if name in caps:
            raise argparse.ArgumentTypeError(f"{name} is given twice")
        caps[name] = None if value.strip().lower() == "none" else parse(value.strip())
    return caps


def _caps(given: list[dict[str, int | None]] | None) -> dict[str, int]:
    """The study's episode caps with the command line's ``--max-episodes`` over them."""
    caps = dict(scaling.MAX_EPISODES)
    for changes in given or ():
        for name, cap in changes.items():
            if name == _NO_CAPS:
                caps.clear()
            elif cap is None:
                caps.pop(name, None)
            else:
                caps[name] = cap
    return caps


def _setting(text: str) -> tuple[str, str, object]:
    """``LEARNER.KEY=VALUE`` with VALUE a TOML value (a bare word is taken as a string)."""
    target, sep, value = text.partition("=")
    learner, dot, key = target.strip().partition(".")
    if not sep or not dot or not key or learner not in SINGLE_AGENT or not value.strip():
        raise argparse.ArgumentTypeError(
            f"expected LEARNER.KEY=VALUE with a learner from {', '.join(SINGLE_AGENT)}, got "
            f"{text!r}")
    return learner, key.strip(), toml_value(value, text)


def _hyperparameters(settings: list[tuple[str, str, object]] | None) -> dict[str, dict]:
    """The study's per-learner hyperparameters with the command line's ``--set`` over them."""
    merged = {name: dict(given) for name, given in scaling.HYPERPARAMETERS.items()}
    seen: set[tuple[str, str]] = set()
    for learner, key, value in settings or ():
        if (learner, key) in seen:
            raise ConfigurationError(f"--set {learner}.{key} is given twice")
        seen.add((learner, key))
        merged.setdefault(learner, {})[key] = value
    return merged


def _cmd_scale(args: argparse.Namespace) -> int:
    from hrc_asp.experiments.scaling.report import write_scaling_report  # matplotlib, here only

    check_backend_arguments(args)
    limit_threads(1)  # the references' DP and the report in this process; trials set their own
    entries = tuple(dict.fromkeys((*scaling.SUITES.get(args.suite, ()), *(args.entries or ()))))
    sizes = args.sizes if args.sizes is not None else () if entries else scaling.SIZES
    suite = scaling.SUITE_DEFAULTS.get(args.suite, {})
    config = scaling.ScalingConfig(
        learners=args.learners or suite.get("learners", scaling.LEARNERS), sizes=sizes,
        entries=entries, seeds=args.seeds, episodes=args.episodes or suite.get("episodes",
                                                                              10_000),
        problem_seed=args.problem_seed, time_limit=args.time_limit,
        memory_limit=args.memory_limit, workers=args.workers,
        reference_table=str(args.references or ""),
        max_episodes=_caps(args.max_episodes), hyperparameters=_hyperparameters(args.set))
    out = args.out
    problems = config.problems()
    total = len(config.learners) * len(problems) * len(config.seeds)
    counted = f"{len(config.sizes)} sizes" if not config.entries else \
        f"{len(problems)} problems" if config.sizes else f"{len(config.entries)} suite entries"
    print(f"{total} trials ({len(config.learners)} learners x {counted} x "
          f"{len(config.seeds)} seeds x {config.episodes_text()}) -> {terminal_safe(out)}")

    def reference(size: int | str, found: dict[str, Any], now: bool) -> None:
        kind = "optimum" if found.get("optimal") else "bound"
        value = found.get("time") if found.get("optimal") else found.get("lower_bound")
        how = f"{found.get('method')}, {found.get('wall_time_s', 0.0):.1f} s" if now else \
            "recorded"
        print(f"{size if isinstance(size, str) else f'{size} tasks'}: {kind} {value:g} t.u. "
              f"({how})")

    with tqdm(total=total, unit="trial", dynamic_ncols=True) as bar:
        def done(trial: Any, record: dict[str, Any] | None) -> None:
            bar.set_postfix_str(f"{Path(trial.problem).parent.name}/{trial.name}"
                                + ("" if record else " (done before)"))
            bar.update(1)

        facts = scaling.run_scaling(config, out, jobs=args.jobs, on_done=done,
                                    on_reference=reference, backend=args.backend,
                                    address=args.address)
    report = write_scaling_report(out)
    print(f"ran {facts['ran']} trials in {facts['wall_time_s'] / 60:.1f} min; report: "
          f"{terminal_safe(report)}")
    return 0


def add_scale_commands(commands: Any, problem_help: str) -> None:
    """Add ``scale`` to the ``hrc-asp`` parser.

    :param commands: the parser's sub-parsers (what ``add_subparsers`` returned)
    :param problem_help: the help text of a problem argument (unused: the problems are
        generated)
    """
    scale = add_command(
        commands, "scale", _cmd_scale,
        help="run the scaling study over product-like problem sizes or suite entries",
        description="Learners x product-like problem sizes x seeds x episodes: each size's "
                    "problem is generated into the run folder, its reference (exact DP, or "
                    "CP-SAT's best sequence and proven bound) computed once, and its trials "
                    "run as 'reproduce' runs them; an interrupted run resumes. Default: "
                    f"{', '.join(scaling.LEARNERS)} x {', '.join(map(str, scaling.SIZES))} "
                    "tasks x 5 seeds x 10000 episodes. --suite real runs it on published "
                    f"products instead: {', '.join(scaling.REAL_SUITE)}; --suite products "
                    "on the SALBP products of 25 to 111 tasks, with "
                    f"{', '.join(scaling.SUITE_DEFAULTS['products']['learners'])} x "
                    f"{scaling.SUITE_DEFAULTS['products']['episodes']} episodes by default.")
    scale.add_argument("--learners", type=_names, default=None,
                       help=f"comma-separated, from: {', '.join(SINGLE_AGENT)} (default: "
                            f"{','.join(scaling.LEARNERS)}; --suite products: "
                            f"{','.join(scaling.SUITE_DEFAULTS['products']['learners'])})")
    scale.add_argument("--sizes", type=_sizes, default=None,
                       help=f"comma-separated task counts, {scaling.MIN_SIZE} to "
                            f"{scaling.MAX_SIZE} (default: {','.join(map(str, scaling.SIZES))}; "
                            "none with --suite or --entries)")
    scale.add_argument("--suite", choices=sorted(scaling.SUITES), default=None,
                       help="run on a named selection of the benchmark suite's entries (real: "
                            "six SALBP graphs of 7 to 30 tasks and Mishra & Deb's products; "
                            "products: the SALBP products of 25 to 111 tasks), read from the "
                            "data folder")
    scale.add_argument("--entries", type=_names, default=None, metavar="NAME[,NAME...]",
                       help="run on these suite entries ('hrc-asp problems' lists them), "
                            "besides --suite's")
    add_seeds_argument(scale, tuple(range(5)))
    scale.add_argument("--episodes", type=_positive_int, default=None,
                       help="episodes per trial, at least 100 (default: 10000; --suite "
                            "products: 1000)")
    default_caps = ",".join(f"{name}={cap}" for name, cap in scaling.MAX_EPISODES.items())
    scale.add_argument("--max-episodes", type=_max_episodes, action="append",
                       metavar="LEARNER=N[,...]",
                       help="at most N episodes for a learner's trials, over the study's "
                            "caps; LEARNER=none uncaps one, 'none' alone every learner; "
                            f"repeatable (the study caps: {default_caps})")
    default_set = " ".join(f"{name}.{key}={value}"
                           for name, given in scaling.HYPERPARAMETERS.items()
                           for key, value in given.items())
    scale.add_argument("--set", type=_setting, action="append", metavar="LEARNER.KEY=VALUE",
                       help="a hyperparameter over the learner's study ones, repeatable "
                            f"(the study already sets: {default_set})")
    scale.add_argument("--problem-seed", type=_seed, default=0,
                       help="the generator's seed for every size (default: 0)")
    scale.add_argument("--out", type=Path, default=Path("runs") / "scaling",
                       help="run folder (default: runs/scaling)")
    add_run_arguments(scale)
    scale.add_argument("--time-limit", type=_seconds, default=scaling.DEFAULT_TIME_LIMIT,
                       help="CP-SAT's time limit per reference, in seconds (default: "
                            f"{scaling.DEFAULT_TIME_LIMIT:g})")
    scale.add_argument("--memory-limit", type=_memory_size, default=DEFAULT_MEMORY_LIMIT,
                       help="the DP's memory budget for a reference (default: 2GiB); over it, "
                            "CP-SAT")
    scale.add_argument("--references", type=Path, default=None, metavar="DIR",
                       help="the suite's reference table (e.g. docs/benchmarks/results): a "
                            "suite entry's reference is read from DIR/<entry>.json when it was "
                            "made on the same problem file, instead of solved")
    scale.add_argument("--workers", type=_bounded_int(0, 1024), default=0,
                       help="CP-SAT threads (default: 0, every core)")
