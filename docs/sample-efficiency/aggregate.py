"""One budget table over several study runs, the mean over runs of each run's mean, and the
episode each algorithm settled within 1 % of the optimum.

    python docs/sample-efficiency/aggregate.py RUN [RUN ...]
"""
import csv
import pathlib
import sys

import numpy as np

folders = sys.argv[1:]
algs = ["model-based", "a2c", "ppo", "rainbow-masked", "qlearning"]
budgets = [50, 100, 200, 500, 1000]
per = {}
settled = {}
for folder in folders:
    text = pathlib.Path(folder, "budget.csv").read_text(encoding="utf-8")
    for r in csv.DictReader(text.splitlines()):
        per.setdefault((r["algorithm"], int(r["budget"])), []).append(
            (float(r["gap_percent_mean"]), float(r["unwanted_mean"])))
    text = pathlib.Path(folder, "summary.csv").read_text(encoding="utf-8")
    for r in csv.DictReader(text.splitlines()):
        settled.setdefault(r["algorithm"], []).append(
            (float(r["settled_episode_mean"]), int(r["settled_seeds"]), int(r["seeds"])))
print("| algorithm | " + " | ".join(f"{b} episodes" for b in budgets) + " |")
print("|---|" + "---|" * len(budgets))
for a in algs:
    cells = []
    for b in budgets:
        g = np.array([x for x, _ in per[(a, b)]])
        u = np.array([y for _, y in per[(a, b)]])
        finite = g[np.isfinite(g)]
        gap = "-" if not finite.size else f"{finite.mean():.2f} ± {finite.std():.2f}"
        missing = g.size - finite.size
        note = f" ({missing} of {g.size} without a wanted window)" if missing else ""
        cells.append(f"{gap}{note} / {u.mean():.1f} ± {u.std():.1f}")
    print(f"| {a} | " + " | ".join(cells) + " |")
print()
print("| algorithm | settled within 1 % [episode] | seeds that settled |")
print("|---|---|---|")
for a in algs:
    means = np.array([m for m, k, _ in settled[a] if k])
    episode = "never" if not means.size else f"{means.mean():.0f} ± {means.std():.0f}"
    if means.size and means.size < len(settled[a]):
        episode += f" (on {means.size} of {len(settled[a])} problems)"
    seeds = f"{sum(k for _, k, _ in settled[a])}/{sum(n for *_, n in settled[a])}"
    print(f"| {a} | {episode} | {seeds} |")
