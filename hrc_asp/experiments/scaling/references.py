"""What each problem of a scaling study stands on: its file (generated, or a suite entry's)
and its reference.

The trials of a size are the paper study's (:class:`~hrc_asp.experiments.paper.trial.Trial`)
on the generated problem; their gaps are measured against the reference computed here once
per problem.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Any

from hrc_asp.checks import is_number
from hrc_asp.errors import StudyError
from hrc_asp.experiments.runner import write_json
from hrc_asp.experiments.scaling.config import ScalingConfig, problem_path, size_folder
from hrc_asp.output import terminal_safe, write_atomically
from hrc_asp.problem.io import load_problem, problem_to_toml
from hrc_asp.problem.product import generate_product
from hrc_asp.problem.suite import load_entry
from hrc_asp.solver import ReferenceSolution, solve, solve_reference
from hrc_asp.solver.limits import MAX_DP_TASKS, estimate_dp
from hrc_asp.solver.sampling import sample_stats

#: The unwanted share of a problem's sequences is counted exactly where the DP fits this...
SHARE_EXACT_MEMORY = 256 * 2**20
#: ...and else estimated from this many random sequences (with seed 0, so always the same).
SHARE_SAMPLES = 2_000
#: The reference record in each problem's folder.
REFERENCE = "reference.json"




def sha256_of(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def write_problem(config: ScalingConfig, out: Path, size: int | str) -> Path:
    """Write the problem of one size (generated) or suite entry (read from the data folder)
    into its folder (kept when the file already holds the same text, so its date tells when it
    was first made); return its path."""
    problem = load_entry(size) if isinstance(size, str) else \
        generate_product(**config.generator_arguments(size))
    text = problem_to_toml(problem)
    path = problem_path(out, size)
    try:
        same = path.read_text(encoding="utf-8") == text
    except (OSError, UnicodeDecodeError):
        same = False
    if not same:
        write_atomically(path, text)
    return path


def _reference_dict(solution: ReferenceSolution, wall: float) -> dict[str, Any]:
    return {**solution.solve_dict(), "problem": solution.problem, "tasks": solution.tasks,
            "wall_time_s": wall}


def read_reference(out: Path, size: int | str) -> dict[str, Any] | None:
    """The recorded reference of one size (its record's ``reference``), or None without one."""
    try:
        record = json.loads((size_folder(out, size) / REFERENCE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("reference"), dict):
        return None
    return record


def reference_matches(record: dict[str, Any] | None, problem_sha256: str,
                      settings: dict[str, Any]) -> bool:
    """Whether a reference record may be reused: made on the same problem file, and optimal
    (no setting makes it better) or made with the same solver settings."""
    if record is None or record.get("problem_sha256") != problem_sha256:
        return False
    reference = record["reference"]
    return reference.get("optimal") is True or record.get("solver") == settings


def table_reference(config: ScalingConfig, out: Path, size: int | str,
                    digest: str) -> dict[str, Any] | None:
    """The reference record of a suite entry from ``config.reference_table``, if the table
    holds one made on this very problem file (its ``problem_sha256``); else None."""
    if not config.reference_table or not isinstance(size, str):
        return None
    path = Path(config.reference_table) / f"{size}.json"
    try:
        table = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(table, dict) or table.get("problem_sha256") != digest or \
            not isinstance(table.get("result"), dict):
        return None
    result = table["result"]
    return {"problem_sha256": digest, "solver": table.get("settings"), "table": str(path),
            "reference": {**result, "problem": load_problem(problem_path(out, size)).name,
                          "tasks": table.get("tasks"),
                          "wall_time_s": result.get("wall_time", table.get("wall_time_s"))}}


def compute_reference(config: ScalingConfig, out: Path,
                      size: int | str) -> tuple[dict[str, Any], bool]:
    """The reference of one size's problem: the reference table's if it holds this problem,
    else the recorded one if it matches, else solved; written atomically; return it and
    whether it was solved now.

    Raises :class:`~hrc_asp.errors.StudyError` for a reference that measures nothing: every
    sequence unwanted, or CP-SAT found neither a sequence nor a positive bound in time.
    """
    path = problem_path(out, size)
    digest = sha256_of(path.read_bytes())
    settings = config.solver_settings()
    record = read_reference(out, size)
    table = table_reference(config, out, size, digest)
    if table is not None and table != record:
        record = table
        write_json(size_folder(out, size) / REFERENCE, record)
    solved = table is None and not reference_matches(record, digest, settings)
    if solved:
        start = time.perf_counter()
        solution = solve_reference(str(path), time_limit=config.time_limit,
                                   memory_limit=config.memory_limit,
                                   num_workers=config.workers)
        record = {"problem_sha256": digest, "solver": settings,
                  "reference": _reference_dict(solution, time.perf_counter() - start)}
        write_json(size_folder(out, size) / REFERENCE, record)
    assert record is not None
    reference = record["reference"]
    if reference_value(reference) is None:
        raise StudyError(f"{terminal_safe(path)}: no reference to measure against (status "
                         f"{reference.get('status')!r}: "
                         + ("every sequence is unwanted)" if reference.get("status") ==
                            "infeasible" else "CP-SAT found no sequence and no positive bound "
                            "within the time limit; raise the time limit)"))
    return reference, solved


def reference_value(reference: dict[str, Any]) -> float | None:
    """What gaps are measured against: the best wanted time when the reference is optimal,
    else the proven lower bound on it (None when there is no positive one)."""
    value = reference.get("time") if reference.get("optimal") else reference.get("lower_bound")
    if not is_number(value) or not value > 0:
        return None
    return float(value)


def unwanted_share(path: Path) -> dict[str, Any]:
    """What share of a problem's feasible sequences are unwanted: exact (the DP's counts) where
    the DP takes the problem (at most :data:`MAX_DP_TASKS` tasks) within
    :data:`SHARE_EXACT_MEMORY`, else Knuth's estimate from :data:`SHARE_SAMPLES`
    random sequences. A learner that explores at random meets wanted sequences this rarely."""
    problem = load_problem(path)
    if problem.n_tasks <= MAX_DP_TASKS and estimate_dp(problem, SHARE_EXACT_MEMORY).fits:
        counts = solve(problem, max_sequences=1)
        return {"fraction": 1.0 - counts.wanted_sequences / counts.sequences, "exact": True}
    return {"fraction": sample_stats(problem, SHARE_SAMPLES, seed=0).unwanted_fraction,
            "exact": False, "samples": SHARE_SAMPLES}


