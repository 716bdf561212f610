"""The Gantt picture's fatigue panel: the human's fatigue curve, the limit, the time over it."""

import io

import numpy as np
import pytest
from matplotlib.image import imread

from hrc_asp.envs import hrc_assembly_v0
from hrc_asp.envs.gantt import (
    FATIGUE_COLOR,
    LIMIT_COLOR,
    OVER_LIMIT_COLOR,
    gantt_figure,
    gantt_rgb,
    save_gantt,
)
from hrc_asp.errors import ConfigurationError

SCHEDULE = {"robot": [(1, 0.0, 10.0), (2, 10.0, 25.0)], "human": [(3, 0.0, 12.0), (4, 12.0, 30.0)]}
BELOW = [(0.0, 0.0), (12.0, 0.3), (25.0, 0.35), (30.0, 0.2)]  # peak 0.35
ABOVE = [(0.0, 0.0), (12.0, 0.3), (25.0, 0.5), (30.0, 0.45)]  # peak 0.5


def pixels(frame: np.ndarray, color: str) -> np.ndarray:
    """Where the frame has exactly ``color`` (``"#rrggbb"``)."""
    rgb = [int(color[i:i + 2], 16) for i in (1, 3, 5)]
    return (frame == np.array(rgb, dtype=np.uint8)).all(axis=-1)


def panel_rows(schedule=SCHEDULE, **fatigue) -> tuple[int, int]:
    """The pixel rows (top, bottom) of the fatigue panel's axes in the frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = gantt_figure(schedule, "t", 30.0, **fatigue)
    FigureCanvasAgg(figure).draw()
    lanes, panel = figure.axes
    height = figure.bbox.height
    assert lanes.get_window_extent().y0 > panel.get_window_extent().y1  # the panel is below
    box = panel.get_window_extent()
    return round(height - box.y1), round(height - box.y0)


def test_no_fatigue_is_the_lanes_alone():
    plain = gantt_rgb(SCHEDULE, "t", 30.0)
    assert plain.shape == (230, 800, 3)  # 100 dpi, (0.9 + 0.7 per lane) inches high
    # a limit without a trace draws nothing
    assert np.array_equal(plain, gantt_rgb(SCHEDULE, "t", 30.0, fatigue_limit=0.4))
    assert not pixels(plain, LIMIT_COLOR).any()
    assert len(gantt_figure(SCHEDULE, "t", 30.0).axes) == 1


def test_the_panel_draws_the_curve_and_the_dashed_limit_below_the_lanes():
    frame = gantt_rgb(SCHEDULE, "t", 30.0, fatigue=BELOW, fatigue_limit=0.4)
    plain = gantt_rgb(SCHEDULE, "t", 30.0)
    assert frame.shape[1:] == plain.shape[1:] and frame.shape[0] > plain.shape[0]
    top, bottom = panel_rows(fatigue=BELOW, fatigue_limit=0.4)
    limit_rows = np.flatnonzero(pixels(frame, LIMIT_COLOR).sum(axis=1) > 200)
    assert len(limit_rows) and (top < limit_rows).all() and (limit_rows < bottom).all()
    # dashed: along the line's row the colour comes and goes
    row = pixels(frame, LIMIT_COLOR)[limit_rows[0]]
    assert np.count_nonzero(np.diff(row.astype(int)) == 1) >= 10
    # y range [0, max(limit, peak) with margin]: limit 0.4 sits at 0.4 / 0.5 of the height
    assert abs((bottom - limit_rows.mean()) / (bottom - top) - 0.4 / 0.5) < 0.03
    # the curve, in the human's colour, inside the panel
    assert pixels(frame[top:bottom], FATIGUE_COLOR).sum() > 100
    no_limit = gantt_rgb(SCHEDULE, "t", 30.0, fatigue=BELOW)
    assert not pixels(no_limit, LIMIT_COLOR).any()
    assert pixels(no_limit[top:bottom], FATIGUE_COLOR).sum() > 100


def test_the_time_over_the_limit_is_marked_only_when_the_peak_passes_it():
    below = gantt_rgb(SCHEDULE, "t", 30.0, fatigue=BELOW, fatigue_limit=0.4)
    above = gantt_rgb(SCHEDULE, "t", 30.0, fatigue=ABOVE, fatigue_limit=0.4)
    assert not pixels(below, OVER_LIMIT_COLOR).any()
    marked = pixels(above, OVER_LIMIT_COLOR)
    assert marked.sum() > 300
    top, bottom = panel_rows(fatigue=ABOVE, fatigue_limit=0.4)
    rows, columns = np.nonzero(marked)
    assert top < rows.min() and rows.max() < bottom
    # the shading lies above the limit line and within the time fatigue was over it
    limit_row = np.flatnonzero(pixels(above, LIMIT_COLOR).sum(axis=1) > 200).min()
    assert rows.max() <= limit_row
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = gantt_figure(SCHEDULE, "t", 30.0, fatigue=ABOVE, fatigue_limit=0.4)
    FigureCanvasAgg(figure).draw()
    to_pixels = figure.axes[1].transData.transform
    first_over = 12.0 + (0.4 - 0.3) / (0.5 - 0.3) * 13.0  # the crossing on the straight line
    x_cross, x_end = to_pixels([(first_over, 0.4), (30.0, 0.4)])[:, 0]
    assert x_cross - 2 <= columns.min() and columns.max() <= x_end + 2
    # without a limit there is nothing to pass
    assert not pixels(gantt_rgb(SCHEDULE, "t", 30.0, fatigue=ABOVE), OVER_LIMIT_COLOR).any()


def test_save_gantt_with_fatigue_writes_the_picture_as_png(tmp_path):
    path = save_gantt(tmp_path / "figures" / "gantt.png", SCHEDULE, "t", 30.0,
                      fatigue=ABOVE, fatigue_limit=0.4)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = imread(io.BytesIO(data), format="png")
    frame = gantt_rgb(SCHEDULE, "t", 30.0, fatigue=ABOVE, fatigue_limit=0.4)
    assert image.shape[:2] == frame.shape[:2]
    assert np.array_equal(np.round(image[..., :3] * 255).astype(np.uint8), frame)


@pytest.mark.parametrize("trace", [[(0.0, 0.1, 2.0)], [(0.0, float("nan"))], [[0.0], [1.0]]])
def test_a_malformed_trace_is_a_configuration_error(trace):
    with pytest.raises(ConfigurationError, match="fatigue must be a sequence"):
        gantt_rgb(SCHEDULE, fatigue=trace)


def masked_choice(rng: np.random.Generator, mask: np.ndarray) -> int:
    return int(rng.choice(np.flatnonzero(mask)))


def frames_of_episodes(env, seeds) -> tuple[set, list[np.ndarray]]:
    """Every rgb frame's shape over the episodes, and each episode's last frame."""
    rng = np.random.default_rng(0)
    shapes, last = set(), []
    for seed in seeds:
        _, infos = env.reset(seed=seed)
        shapes.add(env.render().shape)
        while env.agents:
            _, _, _, _, infos = env.step(
                {agent: masked_choice(rng, infos[agent]["action_mask"]) for agent in env.agents})
            frame = env.render()
            shapes.add(frame.shape)
        last.append(frame)
    return shapes, last


def test_team_frames_show_the_fatigue_panel_and_keep_one_size():
    # a quickly tiring human with a low limit: its fatigue passes the limit in these episodes
    options = {"fatigue_rate": 0.2, "fatigue_limit": 0.2, "rest_threshold": 0.1}
    env = hrc_assembly_v0.parallel_env(render_mode="rgb_array", human_model="fatigued",
                                       human_options=options)
    shapes, last = frames_of_episodes(env, seeds=[0, 1])
    assert len(shapes) == 1
    team = env.team
    assert team.peak_fatigue > 0.2 and pixels(last[-1], OVER_LIMIT_COLOR).any()
    assert np.array_equal(last[-1], gantt_rgb(
        team.schedule(), f"{env.problem.name}: clock {team.clock:.1f} t.u.", team.clock,
        fatigue=team.fatigue_trace, fatigue_limit=0.2))
    # a human who never tires: a flat curve and no limit, in frames of the same size
    calm = hrc_assembly_v0.parallel_env(render_mode="rgb_array", human_model="preference")
    calm_shapes, calm_last = frames_of_episodes(calm, seeds=[0])
    assert calm_shapes == shapes
    assert not pixels(calm_last[0], LIMIT_COLOR).any()
    assert not pixels(calm_last[0], OVER_LIMIT_COLOR).any()
