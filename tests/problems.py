"""The problems the tests share, built once per test process.

The conftest fixtures ``airplane`` and ``tiny_problem`` hand out these objects (a problem is
frozen, so sharing it is safe); a module that needs one at import time (a parametrize list, a
module-level helper) imports it from here.
"""

from __future__ import annotations

import hrc_asp
from hrc_asp.problem.model import AssemblyProblem
from hrc_asp.problem.parts import PositionRule, Task

#: The paper's problem: 8 tasks, 2 tools, the exact optimum 67 t.u.
AIRPLANE = hrc_asp.load_problem("airplane")

#: Three open tasks of one tool (times 1, 2 and 1, no tool-change time); task 3 may not be
#: first (a position rule), so the quickest wanted first task is task 1.
TINY = AssemblyProblem("tiny", (Task(1, "a", 1.0, 1), Task(2, "b", 2.0, 1),
                                Task(3, "c", 1.0, 1)), 0.0,
                       preferences=(PositionRule(3, 1),))
