"""The shared Gantt chart as inline SVG for the play page, drawn on the server (no script).

Colours are presentation attributes, not ``style``, so the page's Content-Security-Policy
(no inline style) leaves them alone; every text is escaped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from html import escape

COLORS = {"robot": "#4c72b0", "human": "#dd8452"}
_LANE, _LEFT, _TOP = 34, 64, 22


def gantt_svg(schedule: Mapping[str, Sequence[tuple[int, float, float]]], clock: float, *,
              horizon: float | None = None, width: int = 720) -> str:
    """One lane per agent, each task a bar labelled by its id; tasks still running (ending
    after ``clock``) are drawn lighter, and a dashed line marks the clock.

    :param horizon: the time axis' end (default: the latest end, or the clock).
    """
    ends = [end for rows in schedule.values() for _, _, end in rows]
    horizon = max([horizon or 0.0, clock, *ends]) or 1.0
    plot = width - _LEFT - 12
    scale = plot / horizon
    height = _TOP + _LANE * len(schedule) + 26
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
             f'viewBox="0 0 {width} {height}" role="img" data-testid="gantt" '
             f'aria-label="Gantt chart at time {clock:.1f}">']
    for lane, (agent, rows) in enumerate(schedule.items()):
        y = _TOP + lane * _LANE
        parts.append(f'<text x="{_LEFT - 6}" y="{y + 20}" text-anchor="end" '
                     f'font-size="13">{escape(agent)}</text>')
        parts.append(f'<line x1="{_LEFT}" y1="{y + _LANE - 2}" x2="{_LEFT + plot}" '
                     f'y2="{y + _LANE - 2}" stroke="#ddd"/>')
        for tid, start, end in rows:
            x, w = _LEFT + start * scale, max(1.0, (end - start) * scale)
            running = end > clock + 1e-9
            parts.append(
                f'<rect x="{x:.1f}" y="{y + 4}" width="{w:.1f}" height="{_LANE - 10}" '
                f'fill="{COLORS.get(agent, "#55a868")}" fill-opacity="{0.45 if running else 1}"'
                f' stroke="#222" stroke-width="0.6"><title>{escape(agent)}: task {tid}, '
                f'{start:.1f} to {end:.1f}{" (running)" if running else ""}</title></rect>')
            parts.append(f'<text x="{x + w / 2:.1f}" y="{y + 21}" text-anchor="middle" '
                         f'font-size="12" fill="#fff" font-weight="bold">{tid}</text>')
    bottom = _TOP + _LANE * len(schedule)
    now = _LEFT + clock * scale
    parts.append(f'<line x1="{now:.1f}" y1="{_TOP}" x2="{now:.1f}" y2="{bottom}" '
                 f'stroke="#c44e52" stroke-dasharray="4 3"/>')
    parts.append(f'<text x="{_LEFT}" y="{bottom + 16}" font-size="11">0</text>')
    anchor = "end" if now > _LEFT + plot / 2 else "start"
    parts.append(f'<text x="{now:.1f}" y="{_TOP - 6}" text-anchor="{anchor}" font-size="11" '
                 f'fill="#c44e52">now {clock:.1f}</text>')
    parts.append(f'<text x="{_LEFT + plot}" y="{bottom + 16}" text-anchor="end" '
                 f'font-size="11">{horizon:.1f} t.u.</text>')
    parts.append("</svg>")
    return "".join(parts)
