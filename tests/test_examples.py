"""The runnable examples in scripts/examples run, with tiny budgets, and say what they found."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "scripts" / "examples"
RUNS = {
    "learn_vs_optimum.py": (["--episodes", "200"],
                            r"exact: 67 t\.u\..*\nlearned after 200 episodes: [\d.]+ t\.u\."),
    "maskable_ppo.py": (["--steps", "256"], r"after 256 steps: [\d.]+ t\.u\., sequence \["),
    "custom_human.py": (["--episodes", "2"], r"episode 1: makespan [\d.]+ t\.u\., robot \["),
}


def test_every_example_is_run_here():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(RUNS)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_example_runs(name):
    arguments, expected = RUNS[name]
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *arguments],
                            capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert re.search(expected, result.stdout), result.stdout
