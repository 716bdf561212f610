"""How well ``hrc-asp fit-human`` finds a known simulated human's parameters again.

For each problem and seed, ``simulate_recordings`` records ``--episodes`` episodes of a
simulated human (``boltzmann-fatigued`` with ``--beta`` and ``--fatigue-rate``; its other
parameters the defaults) beside the greedy robot, and ``fit_human`` fits the fitted human to
them (a fifth of the episodes held out). The table gives each identified parameter's relative
error ``fitted / true - 1`` (for the rest threshold the middle of the gap the rests leave,
when they are a step, and whether the gap holds the true value), beta's standard error, the
fitted model's held-out log-likelihood per decision and the best preset's, and the seconds
the fit took. Nothing is asserted, the script only reports.

Usage::

    HRC_ASP_DATA=DIR python scripts/benchmarks/bench_fit_recovery.py
        [--problems airplane,salbp/mitchell+hrc,salbp/gunther+hrc] [--episodes 50,400]
        [--seeds 5] [--beta 1.0] [--fatigue-rate 0.04]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from pathlib import Path

from hrc_asp.experiments.fitting import fit_human
from hrc_asp.experiments.fitting.compare import compare_models
from hrc_asp.experiments.recordings import simulate_recordings
from hrc_asp.humans.boltzmann import BoltzmannFatiguedHuman

FITTED = ("fatigue_rate", "recovery_rate", "slowdown", "speed", "beta", "rest_threshold")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", default="airplane,salbp/mitchell+hrc,salbp/gunther+hrc")
    parser.add_argument("--episodes", default="50,400")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--beta", type=float, default=1.0)
    parser.add_argument("--fatigue-rate", type=float, default=0.04)
    args = parser.parse_args()
    options = {"beta": args.beta, "fatigue_rate": args.fatigue_rate}
    truth = {**BoltzmannFatiguedHuman.defaults, **options, "speed": 1.0}
    print(f"boltzmann-fatigued {options} beside the greedy robot; errors in % of the truth")
    print("| problem | episodes | seed | " + " | ".join(FITTED)
          + " | threshold gap holds truth | beta s.e. % | held-out LL fitted / best preset"
          " | fit s |")
    print("|" + "---|" * (len(FITTED) + 7))
    with tempfile.TemporaryDirectory() as folder:
        for problem in args.problems.split(","):
            for episodes in map(int, args.episodes.split(",")):
                for seed in range(args.seeds):
                    path = simulate_recordings(problem, "boltzmann-fatigued", options,
                                               episodes=episodes, seed=seed, out=Path(folder),
                                               participant=f"p{seed}-{episodes}-"
                                               + re.sub(r"[^A-Za-z0-9]", "-", problem))
                    start = time.perf_counter()
                    result = fit_human([path], seed=0)
                    seconds = time.perf_counter() - start
                    errors = [f"{100 * (result.parameters[n] / truth[n] - 1):+.1f}"
                              for n in FITTED]
                    note = result.notes.get("rest_threshold", "")
                    gap = re.search(r"threshold in \(([0-9.e-]+), ([0-9.e-]+)\]", note)
                    holds = ("yes" if float(gap.group(1)) < truth["rest_threshold"]
                             <= float(gap.group(2)) else "no") if gap else (
                        note.split(":")[0] or "fitted")
                    se = result.standard_errors["beta"]
                    scores = compare_models(result)
                    best = max(s.log_likelihood for s in scores[1:])
                    print(f"| {problem} | {episodes} | {seed} | " + " | ".join(errors)
                          + f" | {holds} | {'-' if se is None else f'{100 * se:.1f}'} | "
                          f"{scores[0].log_likelihood:.3f} / {best:.3f} | {seconds:.1f} |",
                          flush=True)


if __name__ == "__main__":
    main()
