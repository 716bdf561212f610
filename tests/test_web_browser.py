"""A participant plays a whole airplane episode beside the greedy robot in a real browser
(Debian's headless chromium, driven by Playwright), by clicking; the recording it leaves is
valid and replays in the team environment to the schedule and makespan the page showed.

No chromium is a failure, not a skip: ``make browser`` installs it (see tests/browser.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from browser import BrowserMissing, chromium_executable, launch_chromium, served
from playwright.sync_api import Page, sync_playwright

from hrc_asp.experiments.recordings import read_recording, replay_episode, validate_recording

#: Clicks after which an episode that is still not over is a failure (the airplane takes ~10).
MAX_CLICKS = 100
TASKS = "[data-testid^='task-']"
#: A Gantt bar's tooltip: "human: task 8, 0.0 to 9.0".
BAR = re.compile(r"(human|robot): task (\d+), ([\d.]+) to ([\d.]+)")


def require_chromium() -> None:
    """Fail (not skip) with how to get chromium when it is not there."""
    try:
        chromium_executable()
    except BrowserMissing as exc:
        pytest.fail(str(exc), pytrace=False)


def play_until_over(page: Page) -> list[int]:
    """Click the first task button on each page until the episode's end page shows; return the
    tasks clicked."""
    clicked: list[int] = []
    for _ in range(MAX_CLICKS):
        page.wait_for_selector(f"{TASKS}, [data-testid='episode-end']")
        if page.get_by_test_id("episode-end").count():
            return clicked
        button = page.locator(TASKS).first
        clicked.append(int(str(button.get_attribute("data-testid")).removeprefix("task-")))
        with page.expect_navigation():
            button.click()
    raise AssertionError(f"the episode was not over after {MAX_CLICKS} clicks: {clicked}")


def shown_schedule(page: Page) -> dict[str, list[list[float]]]:
    """The schedule of the Gantt chart on the page (its bars' tooltips)."""
    schedule: dict[str, list[list[float]]] = {"human": [], "robot": []}
    for title in page.locator("[data-testid='gantt'] rect title").all_text_contents():
        match = BAR.fullmatch(title)
        assert match is not None, title
        agent, task, start, end = match.groups()
        schedule[agent].append([int(task), float(start), float(end)])
    return schedule


def test_a_participant_plays_an_airplane_episode_in_chromium(tmp_path: Path) -> None:
    require_chromium()
    recordings = tmp_path / "recordings"
    with served(recordings, log=tmp_path / "serve.log") as server, \
            sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            page = browser.new_page()
            page.goto(server.url + "/")
            with page.expect_navigation():
                page.get_by_test_id("agree").click()
            assert page.url == server.url + "/play"
            assert page.get_by_test_id("episode-count").inner_text() == "1"
            clicked = play_until_over(page)
            makespan = float(page.get_by_test_id("makespan").inner_text())
            verdict = page.get_by_test_id("verdict-label").inner_text()
            schedule = shown_schedule(page)
            with page.expect_navigation():
                page.get_by_test_id("next").click()
            assert page.get_by_test_id("thanks").is_visible()
        finally:
            browser.close()

    files = sorted(recordings.glob("*.jsonl"))
    assert len(files) == 1, files
    assert validate_recording(files[0]) == []
    recording = read_recording(files[0])
    assert [event["event"] for event in recording.events[:2]] == ["participant", "consent"]
    (episode,) = recording.episodes
    assert (episode.problem, episode.robot, episode.finished) == ("airplane", "greedy", True)
    assert [step["human"] for step in episode.decisions] == clicked

    end = episode.end
    assert end is not None
    replayed = replay_episode(episode)
    assert replayed["makespan"] == end["makespan"]
    assert {agent: [list(work) for work in works]
            for agent, works in replayed["schedule"].items()} == end["schedule"]
    assert makespan == round(end["makespan"], 1)  # the page shows one decimal
    assert verdict == end["verdict"]
    assert schedule == {agent: [[task, round(start, 1), round(stop, 1)]
                                for task, start, stop in works]
                        for agent, works in end["schedule"].items()}
