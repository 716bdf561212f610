"""The scaling study: the paper's study run over product-like problems of growing size.

For each size the study generates one product-like problem
(:func:`~hrc_asp.problem.product.generate_product` with the study's problem seed), computes its
reference once (:func:`~hrc_asp.solver.solve_reference`: the exact DP where its memory estimate
fits, else CP-SAT within a time limit, which may only bound the best wanted time), and runs
the learners x seeds trials of the paper's study (:mod:`hrc_asp.experiments.paper`) on it, in
the deterministic setting (the reference is the deterministic problem's). It runs the same
way on benchmark suite entries (``entries``, e.g. :data:`REAL_SUITE` or
:data:`PRODUCTS_SUITE`: published products read from the data folder of
:mod:`hrc_asp.problem.suite`), each in ``suite/<entry>/``; a suite entry's reference may come
from the suite's precomputed table (``reference_table``) where it was made on the same problem
file. A run folder holds::

    scaling.json                 the configuration, the generator's arguments, the problems
    tasks-08/problem.toml        the generated problem (one folder per size)
    tasks-08/reference.json      its reference and the solver settings that gave it
    tasks-08/study.json          the paper study's configuration of that size, with the
                                 per-learner episode caps and hyperparameters over it
    tasks-08/trials/*.csv|json   the trial logs and records of the study runner

Everything resumes: a problem file is rewritten only when the generator gives another text, a
reference is reused when its problem file is the same (and it is optimal, or was computed with
the same solver settings), and the runner skips every trial whose record matches. Since a
trial's numbers depend only on its problem and its seed, the same command gives byte-identical
trial logs; the references may not be (CP-SAT stopped by its time limit on several threads
depends on timing), which changes the report's reference, never a trial.

:mod:`~.config` says what to run (:class:`ScalingConfig`), :mod:`~.references` makes each
size's problem and reference, :mod:`~.run` runs the study (:func:`run_scaling`), and
:mod:`~.report` writes its report (matplotlib: import it from its module).
"""

from hrc_asp.experiments.scaling.config import (
    DEFAULT_TIME_LIMIT,
    HYPERPARAMETERS,
    LEARNERS,
    MAX_EPISODES,
    MAX_SIZE,
    MIN_SIZE,
    MODEL_BASED,
    PRODUCTS_SUITE,
    REAL_SUITE,
    RECORD,
    SIZES,
    SUITE_DEFAULTS,
    SUITES,
    ScalingConfig,
    config_from_record,
    problem_path,
    read_scaling_record,
    size_folder,
)
from hrc_asp.experiments.scaling.references import (
    compute_reference,
    read_reference,
    reference_value,
    unwanted_share,
    write_problem,
)
from hrc_asp.experiments.scaling.run import run_scaling

__all__ = [
    "DEFAULT_TIME_LIMIT",
    "HYPERPARAMETERS",
    "LEARNERS",
    "MAX_EPISODES",
    "MAX_SIZE",
    "MIN_SIZE",
    "MODEL_BASED",
    "PRODUCTS_SUITE",
    "REAL_SUITE",
    "RECORD",
    "SIZES",
    "SUITES",
    "SUITE_DEFAULTS",
    "ScalingConfig",
    "compute_reference",
    "config_from_record",
    "problem_path",
    "read_reference",
    "read_scaling_record",
    "reference_value",
    "run_scaling",
    "size_folder",
    "unwanted_share",
    "write_problem",
]
