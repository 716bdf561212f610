"""The runnable examples in scripts/examples run, with tiny budgets, and say what they found."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "scripts" / "examples"
FULL = r"sequence \[(\d+, ){7}\d+\]"  # all 8 tasks of the airplane, as a masked agent does them
ANY = r"sequence \[[\d, ]*\] \((wanted|unwanted|cut off)\)"  # an unmasked one may be cut off
TEAM = r"makespan [\d.]+ t\.u\., robot \[[\d, ]*\], human \[[\d, ]*\]"
RUNS = {
    "learn_vs_optimum.py": (["--episodes", "200"],
                            r"exact: 67 t\.u\..*\nlearned after 200 episodes: [\d.]+ t\.u\."),
    "maskable_ppo.py": (["--steps", "256"], r"after 256 steps: [\d.]+ t\.u\., " + FULL),
    "custom_human.py": (["--episodes", "2"], r"episode 1: makespan [\d.]+ t\.u\., robot \["),
    "sb3_ppo.py": (["--steps", "256"], r"PPO after 256 steps: \d/8 tasks, [\d.]+ t\.u\., " + ANY),
    "sb3_dqn.py": (["--steps", "400"], r"DQN after 400 steps: \d/8 tasks, [\d.]+ t\.u\., " + ANY),
    "maskable_ppo_vec.py": (["--steps", "256"],
                            r"MaskablePPO on 4 envs after 256 steps: [\d.]+ t\.u\., " + FULL),
    "tianshou_dqn.py": (["--steps", "256"],
                        r"Tianshou DQN after 256 steps: [\d.]+ t\.u\., " + FULL),
    "tianshou_rainbow.py": (["--steps", "256"],
                            r"Tianshou Rainbow after 256 steps: [\d.]+ t\.u\., " + FULL),
    "tianshou_marl_dqn.py": (["--steps", "256"], r"Tianshou MARL DQN after 256 steps: " + TEAM),
    "supersuit_sb3_shared.py": (["--steps", "256"], r"shared PPO after 256 steps: " + TEAM),
}
# Examples that need another venv, and the test that runs them there.
RUN_ELSEWHERE = {
    # RLlib pins an older Gymnasium: `make rllib-check` runs it in .venv-rllib
    "rllib_masked_ppo.py": "tests/rllib/test_rllib_example.py",
}


def test_every_example_is_run_here():
    """Each example runs in CI: here, or (RLlib's) in .venv-rllib by `make rllib-check`."""
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted([*RUNS, *RUN_ELSEWHERE])
    root = EXAMPLES.parent.parent
    for name, test in RUN_ELSEWHERE.items():
        assert name in (root / test).read_text(), (name, test)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_example_runs(name):
    arguments, expected = RUNS[name]
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *arguments],
                            capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert re.search(expected, result.stdout), result.stdout
