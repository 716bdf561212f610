"""Run the examples of scripts/examples and write (or check) the table of what they print in
docs/ecosystem.md.

    python scripts/example_results.py            # tiny and default budgets; rewrites the table
    python scripts/example_results.py --tiny     # only the tiny (CI) runs; keeps the other rows
    python scripts/example_results.py --check    # exit 1 if a run prints other than the table

Each row is one command run from the repository root and the lines it printed on stdout,
verbatim. The tiny runs are the ones ``tests/test_examples.py`` makes, which also checks them
against the table; the RLlib example needs its own venv (``make rllib-check``) and is not run.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "scripts" / "examples"
DOC = ROOT / "docs" / "ecosystem.md"
BEGIN = "<!-- example results: begin -->"
END = "<!-- example results: end -->"

#: The tiny budget of each example (its run in the test suite).
TINY: dict[str, tuple[str, ...]] = {
    "learn_vs_optimum.py": ("--episodes", "200"),
    "maskable_ppo.py": ("--steps", "256"),
    "custom_human.py": ("--episodes", "2"),
    "sb3_ppo.py": ("--steps", "256"),
    "sb3_dqn.py": ("--steps", "400"),
    "maskable_ppo_vec.py": ("--steps", "256"),
    "tianshou_dqn.py": ("--steps", "256"),
    "tianshou_rainbow.py": ("--steps", "256"),
    "tianshou_marl_dqn.py": ("--steps", "256"),
    "supersuit_sb3_shared.py": ("--steps", "256"),
}
#: The default budget of each example, spelt out.
DEFAULT: dict[str, tuple[str, ...]] = {
    "learn_vs_optimum.py": ("--episodes", "3000"),
    "maskable_ppo.py": ("--steps", "20000"),
    "custom_human.py": ("--episodes", "5"),
    "sb3_ppo.py": ("--steps", "20000"),
    "sb3_dqn.py": ("--steps", "20000"),
    "maskable_ppo_vec.py": ("--steps", "20000"),
    "tianshou_dqn.py": ("--steps", "20000"),
    "tianshou_rainbow.py": ("--steps", "20000"),
    "tianshou_marl_dqn.py": ("--steps", "20000"),
    "supersuit_sb3_shared.py": ("--steps", "20000"),
}
_ROW = re.compile(r"^\| `([^`]+)` \| (.*) \|$")


def command(name: str, args: tuple[str, ...]) -> str:
    """A run's command as the table shows it (from ``scripts/examples/``)."""
    return " ".join((name, *args))


def run(name: str, args: tuple[str, ...], timeout: float = 3600) -> list[str]:
    """The lines one example prints on stdout (it must exit 0)."""
    result = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True,
                            text=True, timeout=timeout, check=False, cwd=ROOT)
    if result.returncode != 0:
        raise RuntimeError(f"{command(name, args)} exited {result.returncode}:\n{result.stderr}")
    return result.stdout.splitlines()


def cell(lines: list[str]) -> str:
    """Printed lines as one table cell: each a code span, joined by line breaks."""
    return "<br>".join(f"`{line}`" for line in lines)


def table_rows(text: str) -> dict[str, str]:
    """The table's rows in ``text`` (a document): command -> its cell."""
    if BEGIN not in text or END not in text:
        raise ValueError(f"{DOC}: no table between {BEGIN!r} and {END!r}")
    inside = text.split(BEGIN, 1)[1].split(END, 1)[0]
    return {m[1]: m[2] for line in inside.splitlines() if (m := _ROW.match(line))}


def with_table(text: str, rows: dict[str, str]) -> str:
    """``text`` with the table between the markers replaced by ``rows``."""
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    body = ["| Command (`python scripts/examples/...`) | Prints |", "| --- | --- |",
            *(f"| `{cmd}` | {value} |" for cmd, value in rows.items())]
    return head + BEGIN + "\n" + "\n".join(body) + "\n" + END + tail


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiny", action="store_true", help="only the tiny (CI) budgets")
    parser.add_argument("--check", action="store_true",
                        help="compare with the table instead of writing it")
    args = parser.parse_args()
    text = DOC.read_text(encoding="utf-8")
    rows = table_rows(text)
    runs = [(name, TINY[name]) for name in TINY]
    if not args.tiny:
        runs += [(name, DEFAULT[name]) for name in DEFAULT]
    wrong = 0
    for name, budget in runs:
        cmd = command(name, budget)
        got = cell(run(name, budget))
        print(f"{cmd}: {got}", flush=True)
        if args.check and rows.get(cmd) != got:
            print(f"  the table says: {rows.get(cmd, '(no row)')}", flush=True)
            wrong += 1
        rows[cmd] = got
    if args.check:
        return 1 if wrong else 0
    order = [command(n, TINY[n]) for n in TINY] + [command(n, DEFAULT[n]) for n in DEFAULT]
    known = {cmd: rows[cmd] for cmd in order if cmd in rows}
    DOC.write_text(with_table(text, known), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
