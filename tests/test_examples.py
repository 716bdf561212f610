"""The runnable examples in scripts/examples run, with tiny budgets, say what they found, and
print what docs/ecosystem.md says they print."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "scripts" / "examples"
_spec = importlib.util.spec_from_file_location("example_results",
                                               ROOT / "scripts" / "example_results.py")
assert _spec is not None and _spec.loader is not None
results = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(results)

VERDICT = r" \((wanted|unwanted|cut off)\)"  # the played episode's verdict (cut off: unfinished)
FULL = r"sequence \[(\d+, ){7}\d+\] \((wanted|unwanted)\)"  # all 8 tasks, as a masked agent
ANY = r"sequence \[[\d, ]*\]" + VERDICT  # an unmasked one may be cut off
TEAM = r"makespan [\d.]+ t\.u\., robot \[[\d, ]*\], human \[[\d, ]*\]"
#: What each example's tiny run (scripts/example_results.py's TINY) must print.
EXPECTED = {
    "learn_vs_optimum.py": r"exact: 67 t\.u\..*\nlearned after 200 episodes: [\d.]+ t\.u\. "
                           r"\([+-][\d.]+ %\), " + FULL,
    "maskable_ppo.py": r"after 256 steps: [\d.]+ t\.u\., " + FULL,
    "custom_human.py": r"episode 1: makespan [\d.]+ t\.u\., robot \[[\d, ]*\], human \[[\d, ]*\]"
                       + VERDICT,
    "sb3_ppo.py": r"PPO after 256 steps: \d/8 tasks, [\d.]+ t\.u\., " + ANY,
    "sb3_dqn.py": r"DQN after 400 steps: \d/8 tasks, [\d.]+ t\.u\., " + ANY,
    "maskable_ppo_vec.py": r"MaskablePPO on 4 envs after 256 steps: [\d.]+ t\.u\., " + FULL,
    "tianshou_dqn.py": r"Tianshou DQN after 256 steps: [\d.]+ t\.u\., " + FULL,
    "tianshou_rainbow.py": r"Tianshou Rainbow after 256 steps: [\d.]+ t\.u\., " + FULL,
    "tianshou_marl_dqn.py": r"Tianshou MARL DQN after 256 steps: " + TEAM + VERDICT,
    "supersuit_sb3_shared.py": r"shared PPO after 256 steps: " + TEAM
                               + r" \((wanted|unwanted|cut off), \d+ invalid actions\)",
}
# Examples that need another venv, and the test that runs them there.
RUN_ELSEWHERE = {
    # RLlib pins an older Gymnasium: `make rllib-check` runs it in .venv-rllib
    "rllib_masked_ppo.py": "tests/rllib/test_rllib_example.py",
}


def test_every_example_is_run_here():
    """Each example runs in CI: here, or (RLlib's) in .venv-rllib by `make rllib-check`."""
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted([*EXPECTED, *RUN_ELSEWHERE])
    assert sorted(results.TINY) == sorted(results.DEFAULT) == sorted(EXPECTED)
    for name, test in RUN_ELSEWHERE.items():
        assert name in (ROOT / test).read_text(), (name, test)


def test_the_docs_table_has_a_row_for_every_run():
    rows = results.table_rows(results.DOC.read_text(encoding="utf-8"))
    assert list(rows) == ([results.command(n, results.TINY[n]) for n in results.TINY]
                          + [results.command(n, results.DEFAULT[n]) for n in results.DEFAULT])


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_example_runs_and_prints_its_row_of_the_docs(name):
    """The tiny run prints what it should, and exactly the line(s) docs/ecosystem.md quotes
    for it (regenerate them with `python scripts/example_results.py --tiny`)."""
    arguments = results.TINY[name]
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *arguments],
                            capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    assert re.search(EXPECTED[name], result.stdout), result.stdout
    rows = results.table_rows(results.DOC.read_text(encoding="utf-8"))
    command = results.command(name, arguments)
    assert rows.get(command) == results.cell(result.stdout.splitlines()), (
        f"docs/ecosystem.md: the row of {command!r} is not what it prints; run "
        "python scripts/example_results.py --tiny")
