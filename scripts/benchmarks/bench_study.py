"""What ``hrc-asp reproduce`` spends outside its trials, against ``stats`` + ``solve``.

On one generated problem (default: 58 tasks, ``hrc-asp generate --tasks 58 --seed 3
--edge-probability 0.12``, whose exact statistics take seconds), in one run, each as its own
process as a user runs it:

* ``hrc-asp stats FILE`` and ``hrc-asp solve FILE``: the reference;
* ``hrc-asp reproduce --problem FILE`` with cheap trials (greedy and random, both settings,
  ``--seeds``, ``--episodes``, one job), so that what the study does besides training shows:
  the exact solution, the report, its figures.

``outside = total - trials``, where ``trials`` is the trials' wall time the study records in
``study.json``; **ratio** = outside / (stats + solve). The goal is at most 1.0. Nothing is
asserted; the script reports. The run folder and the problem go to a temporary folder.

Usage::

    python scripts/benchmarks/bench_study.py [--tasks N] [--seed S] [--edge-probability P]
        [--seeds K] [--episodes E]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import hrc_asp
from hrc_asp.problem.io import problem_to_toml


def timed(*arguments: str) -> float:
    """Wall time of ``python -m hrc_asp.cli ARGUMENTS`` (its output discarded)."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hrc_asp.cli", *arguments], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=58)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--edge-probability", type=float, default=0.12)
    parser.add_argument("--seeds", default="2", help="the study's --seeds (default: 2)")
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        problem = Path(tmp) / "problem.toml"
        problem.write_text(problem_to_toml(hrc_asp.generate(
            args.tasks, args.seed, edge_probability=args.edge_probability)))
        stats = timed("stats", str(problem))
        solve = timed("solve", str(problem))
        run = Path(tmp) / "run"
        total = timed("reproduce", "--problem", str(problem), "--algorithms", "greedy,random",
                      "--seeds", args.seeds, "--episodes", str(args.episodes), "--jobs", "1",
                      "--out", str(run))
        facts = json.loads((run / "study.json").read_text())
    trials = facts["wall_time_s"]
    outside = total - trials
    print(f"problem: generate({args.tasks}, seed={args.seed}, "
          f"edge_probability={args.edge_probability}); study: {facts['trials']} trials of "
          f"{args.episodes} episodes, one job")
    print(f"{'stats':>10} {'solve':>10} {'study':>10} {'trials':>10} {'outside':>10}  ratio")
    print(f"{stats:10.2f} {solve:10.2f} {total:10.2f} {trials:10.2f} {outside:10.2f}  "
          f"{outside / (stats + solve):.2f}  (seconds; ratio = outside / (stats + solve), "
          "goal <= 1.0)")


if __name__ == "__main__":
    main()
