"""Gantt charts of a team schedule: text for terminals, pictures for reports."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.output import write_atomically

Schedule = Mapping[str, Sequence[tuple[int, float, float]]]  # agent -> (task id, start, end)


def sequence_schedule(problem: Any, actions: Sequence[int],
                      lane: str = "sequence") -> dict[str, list[tuple[int, float, float]]]:
    """A single-agent sequence as a one-lane schedule, each task its eq. 18 deterministic time.

    :param problem: the :class:`~hrc_asp.AssemblyProblem`; ``actions`` are its task indices.
    """
    rows, clock = [], 0.0
    for a, duration in zip(actions, problem.sequence_task_times(actions), strict=True):
        rows.append((problem.task_ids[a], clock, clock + duration))
        clock += duration
    return {lane: rows}


def gantt_text(schedule: Schedule, clock: float, width: int = 72,
               running: Mapping[str, int] | None = None) -> str:
    """One row per agent; each task is a bar labelled with its id, to scale with the clock."""
    horizon = max([clock, *(end for rows in schedule.values() for _, _, end in rows)]) or 1.0
    scale = width / horizon
    label_width = max(len(a) for a in schedule)
    lines = []
    for agent, rows in schedule.items():
        cells = [" "] * width
        for tid, start, end in rows:
            lo = min(width - 1, round(start * scale))
            hi = max(lo + 1, min(width, round(end * scale)))
            label = str(tid)
            span = hi - lo
            text = f"[{label}{'=' * (span - 2 - len(label))}]" if span >= len(label) + 2 \
                else label[:span]
            for k, ch in enumerate(text):
                cells[lo + k] = ch
        state = ""
        if running is not None:
            state = f"  doing {running[agent]}" if agent in running else "  idle"
        lines.append(f"{agent:>{label_width}} |{''.join(cells)}|{state}")
    ticks = f"{'':>{label_width}}  0{'':>{width - 12}}{horizon:>10.1f} t.u."
    return "\n".join([*lines, ticks]) + "\n"


def gantt_figure(schedule: Schedule, title: str = "", makespan: float | None = None) -> Any:
    """A matplotlib figure (Agg) of the schedule: one lane per agent, tasks labelled by id."""
    from matplotlib.figure import Figure

    agents = list(schedule)
    figure = Figure(figsize=(8, 0.9 + 0.7 * len(agents)), dpi=100)
    axes = figure.subplots()
    colors = {"robot": "#4c72b0", "human": "#dd8452"}
    for lane, agent in enumerate(agents):
        for tid, start, end in schedule[agent]:
            axes.barh(lane, end - start, left=start, height=0.6,
                      color=colors.get(agent, "#55a868"), edgecolor="black", linewidth=0.6)
            axes.text((start + end) / 2, lane, str(tid), ha="center", va="center",
                      fontsize=9, color="white", fontweight="bold")
    axes.set_yticks(range(len(agents)), agents)
    axes.set_xlabel("time [t.u.]")
    if makespan is not None:
        axes.axvline(makespan, color="gray", linestyle="--", linewidth=0.8)
    if title:
        axes.set_title(title, fontsize=10)
    axes.set_xlim(left=0)
    figure.tight_layout()
    return figure


def gantt_rgb(schedule: Schedule, title: str = "", makespan: float | None = None) -> np.ndarray:
    """The figure as an ``(height, width, 3)`` uint8 array (PettingZoo's ``rgb_array``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = gantt_figure(schedule, title, makespan)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_gantt(path: Path, schedule: Schedule, title: str = "",
               makespan: float | None = None) -> Path:
    """Write the schedule's figure as PNG (atomically)."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    buffer = io.BytesIO()
    FigureCanvasAgg(gantt_figure(schedule, title, makespan)).print_png(buffer)
    write_atomically(path, buffer.getvalue())
    return path
