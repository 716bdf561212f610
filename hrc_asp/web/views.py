"""What the play page shows of a participant's state: the open tasks, the robot, the fatigue,
the Gantt chart, the progress, a verdict; plain data for the template."""

from __future__ import annotations

from typing import Any

from markupsafe import Markup

from hrc_asp.experiments.play import preference_lines
from hrc_asp.mdp.team import ROBOT
from hrc_asp.web.gantt_svg import gantt_svg
from hrc_asp.web.study import Study


def play_view(participant: Any, study: Study) -> dict[str, Any]:
    """The template context of ``/play`` for ``participant`` (a
    :class:`~hrc_asp.web.participants.Participant`)."""
    plan, index = participant.plan, participant.index
    shown = min(index, len(plan) - 1)
    view: dict[str, Any] = {
        "show": study.show, "finished": participant.finished, "between": participant.between,
        "episode": index, "number": shown + 1, "episodes": len(plan),
        "condition": plan[shown]["condition"], "verdict": participant.last_end,
        "last": index + 1 >= len(plan)}
    session = participant.session
    if participant.finished or participant.between or session is None:
        end = participant.last_end
        if session is not None and study.show["gantt"]:
            view["gantt"] = Markup(gantt_svg(session.team.schedule(), session.team.clock))
        elif end is not None and "schedule" in end and study.show["gantt"]:  # restarted
            view["gantt"] = Markup(gantt_svg(end["schedule"], end["makespan"]))
        return view
    team, problem = session.team, session.problem
    ids = problem.task_ids
    view.update(
        step=participant.step, clock=team.clock, problem=problem.name,
        done=team.done_mask.bit_count(), tasks=problem.n_tasks,
        moves=[{"task": m.task, "name": m.name, "time": m.time} for m in session.moves()],
        can_wait=session.can_wait, rules=preference_lines(problem),
        fatigue=team.human.fatigue, fatigue_limit=team.human.fatigue_limit)
    work = team.running.get(ROBOT)
    view["robot_doing"] = None if work is None else {
        "task": ids[work.action], "name": problem.tasks[work.action].name, "end": work.end}
    plan_move = getattr(session, "robot_plan", None)
    view["robot_plan"] = None if plan_move is None or plan_move == team.wait else {
        "task": ids[plan_move], "name": problem.tasks[plan_move].name}
    if study.show["gantt"]:
        view["gantt"] = Markup(gantt_svg(team.schedule(), team.clock))
    return view
