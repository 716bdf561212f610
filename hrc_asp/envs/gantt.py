"""Gantt charts of a team schedule: text for terminals, pictures for reports."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrc_asp.errors import ConfigurationError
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
               running: Mapping[str, int] | None = None, now: bool = False) -> str:
    """One row per agent; each task is a bar labelled with its id, to scale with the clock;
    with ``now``, a row under them marks the clock (``^ now``)."""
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
    if now:
        at = min(width - 1, round(clock * scale))
        mark = f"^ now {clock:.1f}"
        text = " " * at + mark if at + len(mark) <= width else \
            " " * max(0, at - len(mark) + 1) + f"now {clock:.1f} ^"
        lines.append(f"{'':>{label_width}}  {text}")
    ticks = f"{'':>{label_width}}  0{'':>{width - 12}}{horizon:>10.1f} t.u."
    return "\n".join([*lines, ticks]) + "\n"


FatigueTrace = Sequence[tuple[float, float]]  # (clock, fatigue) points, monotone in between

#: Colours of the fatigue panel (tests look for them in the pixels).
FATIGUE_COLOR = "#dd8452"
LIMIT_COLOR = "#c44e52"
OVER_LIMIT_COLOR = "#f4a6a6"
_PANEL_HEIGHT = 1.6  # inches added under the lanes for the fatigue panel


def _trace_array(fatigue: FatigueTrace) -> np.ndarray:
    """The trace as an ``(n, 2)`` float array of (clock, fatigue), or a ConfigurationError."""
    points = np.asarray(fatigue, dtype=float)
    if points.size == 0:
        return np.zeros((0, 2))
    if points.ndim != 2 or points.shape[1] != 2 or not np.isfinite(points).all():
        raise ConfigurationError("fatigue must be a sequence of finite (clock, fatigue) pairs, "
                                 f"got an array of shape {points.shape}")
    return points


def _fatigue_panel(axes: Any, points: np.ndarray, limit: float | None,
                   end: float | None) -> None:
    """The human's fatigue over time: the curve, the dashed limit and the time over it shaded.

    Straight lines between the trace's points keep the true extremes, since fatigue is monotone
    between two points of :attr:`~hrc_asp.mdp.team.TeamAssembly.fatigue_trace`; the crossings
    of the limit are interpolated on those lines.
    """
    clock, level = points[:, 0], points[:, 1]
    peak = float(level.max()) if len(level) else 0.0
    top = max(peak, limit if limit is not None else 0.0)
    axes.set_ylim(0.0, 1.25 * top if top > 0 else 1.0)
    if limit is not None:
        over = level > limit
        if over.any():
            axes.fill_between(clock, level, limit, where=over, interpolate=True,
                              color=OVER_LIMIT_COLOR, linewidth=0, zorder=1)
            axes.text(0.01, 0.95, f"over the limit (peak {peak:.2f})", transform=axes.transAxes,
                      ha="left", va="top", fontsize=8, color=LIMIT_COLOR)
        axes.axhline(limit, color=LIMIT_COLOR, linestyle="--", linewidth=1.5, snap=True, zorder=2)
        axes.annotate(f"limit {limit:.2f}", (1.0, limit), xycoords=("axes fraction", "data"),
                      xytext=(-2, 2), textcoords="offset points", ha="right", va="bottom",
                      fontsize=8, color=LIMIT_COLOR)
    axes.plot(clock, level, color=FATIGUE_COLOR, linewidth=1.6, zorder=3)
    if end is not None:
        axes.axvline(end, color="gray", linestyle="--", linewidth=0.8)
    axes.yaxis.set_major_formatter("{x:.2f}")  # one label width: the lanes do not shift
    axes.set_ylabel("human\nfatigue", fontsize=9)
    axes.set_xlabel("time [t.u.]")


def gantt_figure(schedule: Schedule, title: str = "", end: float | None = None, *,
                 fatigue: FatigueTrace | None = None,
                 fatigue_limit: float | None = None) -> Any:
    """A matplotlib figure (Agg) of the schedule: one lane per agent, tasks labelled by id.

    :param end: where to draw the dashed end line (the makespan), None for none.
    :param fatigue: a :attr:`~hrc_asp.mdp.team.TeamAssembly.fatigue_trace` (``(clock,
        fatigue)`` points); given, a second panel under the lanes, on the same time axis, shows
        the human's fatigue curve. Without it the figure is the lanes alone.
    :param fatigue_limit: the human's fatigue limit, drawn in that panel as a dashed line, the
        time above it shaded (an assembly that passes it is unwanted); None: no line.
    """
    from matplotlib.figure import Figure

    agents = list(schedule)
    lanes_height = 0.9 + 0.7 * len(agents)
    if fatigue is None:
        figure = Figure(figsize=(8, lanes_height), dpi=100)
        axes = figure.subplots()
    else:
        points = _trace_array(fatigue)
        figure = Figure(figsize=(8, lanes_height + _PANEL_HEIGHT), dpi=100)
        axes, panel = figure.subplots(2, 1, sharex=True, gridspec_kw={
            "height_ratios": [lanes_height - 0.4, _PANEL_HEIGHT - 0.2]})
    colors = {"robot": "#4c72b0", "human": "#dd8452"}
    for lane, agent in enumerate(agents):
        for tid, start, stop in schedule[agent]:
            axes.barh(lane, stop - start, left=start, height=0.6,
                      color=colors.get(agent, "#55a868"), edgecolor="black", linewidth=0.6)
            axes.text((start + stop) / 2, lane, str(tid), ha="center", va="center",
                      fontsize=9, color="white", fontweight="bold")
    axes.set_yticks(range(len(agents)), agents)
    if fatigue is None:
        axes.set_xlabel("time [t.u.]")
    else:
        axes.tick_params(labelbottom=False)
        _fatigue_panel(panel, points, fatigue_limit, end)
    if end is not None:
        axes.axvline(end, color="gray", linestyle="--", linewidth=0.8)
    if title:
        axes.set_title(title, fontsize=10)
    axes.set_xlim(left=0)
    figure.tight_layout()
    return figure


def gantt_rgb(schedule: Schedule, title: str = "", end: float | None = None, *,
              fatigue: FatigueTrace | None = None,
              fatigue_limit: float | None = None) -> np.ndarray:
    """The figure as an ``(height, width, 3)`` uint8 array (PettingZoo's ``rgb_array``).

    The size depends only on the number of lanes and on whether ``fatigue`` is given, so an
    environment that always passes (or never passes) a trace renders frames of one size.
    See :func:`gantt_figure` for the arguments.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = gantt_figure(schedule, title, end, fatigue=fatigue, fatigue_limit=fatigue_limit)
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_gantt(path: Path, schedule: Schedule, title: str = "", end: float | None = None, *,
               fatigue: FatigueTrace | None = None,
               fatigue_limit: float | None = None) -> Path:
    """Write the schedule's figure as PNG (atomically); see :func:`gantt_figure`."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    buffer = io.BytesIO()
    figure = gantt_figure(schedule, title, end, fatigue=fatigue, fatigue_limit=fatigue_limit)
    FigureCanvasAgg(figure).print_png(buffer)
    write_atomically(path, buffer.getvalue())
    return path
