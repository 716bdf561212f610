"""Screenshots of ``hrc-asp serve`` for the docs: the play page mid-episode and the
experimenter's summary page (``/admin``).

Starts the server (the default study: the airplane beside the greedy robot) with a fresh
recordings folder, lets one participant play a whole episode and a second one a few moves (the
first task offered each time), and photographs the second one's page and the admin page in
Debian's headless chromium (``make browser``; ``$HRC_ASP_CHROMIUM`` names another)::

    python scripts/screenshots.py            # docs/people/play.png, docs/people/admin.png
    python scripts/screenshots.py --out DIR --moves 3
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the browser and server helpers of the browser test

from browser import launch_chromium, served  # noqa: E402
from playwright.sync_api import Browser, Page, sync_playwright  # noqa: E402

TASKS = "[data-testid^='task-']"
TOKEN = "screenshot-token"
VIEWPORT = {"width": 1280, "height": 800}


def _participant(browser: Browser, url: str) -> Page:
    """A new participant who has agreed to the consent (a browser context of its own)."""
    page = browser.new_context(viewport=VIEWPORT).new_page()
    page.goto(url + "/")
    with page.expect_navigation():
        page.get_by_test_id("agree").click()
    return page


def _play(page: Page, moves: int | None) -> None:
    """Click the first task offered ``moves`` times (None: to the episode's end, then on)."""
    made = 0
    while moves is None or made < moves:
        page.wait_for_selector(f"{TASKS}, [data-testid='episode-end']")
        if page.get_by_test_id("episode-end").count():
            with page.expect_navigation():
                page.get_by_test_id("next").click()
            return
        with page.expect_navigation():
            page.locator(TASKS).first.click()
        made += 1


def take(out: Path, moves: int) -> list[Path]:
    """Write ``play.png`` (a participant after ``moves`` moves) and ``admin.png`` to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, \
            served(Path(tmp) / "recordings", "--token", TOKEN,
                   log=Path(tmp) / "serve.log") as server, sync_playwright() as playwright:
        browser = launch_chromium(playwright)
        try:
            _play(_participant(browser, server.url), None)
            playing = _participant(browser, server.url)
            _play(playing, moves)
            playing.screenshot(path=out / "play.png")
            admin = browser.new_context(viewport=VIEWPORT).new_page()
            admin.goto(f"{server.url}/admin?token={TOKEN}")
            admin.get_by_test_id("participants").wait_for()
            admin.screenshot(path=out / "admin.png")
        finally:
            browser.close()
    return [out / "play.png", out / "admin.png"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "people",
                        help="the folder for play.png and admin.png (default: docs/people)")
    parser.add_argument("--moves", type=int, default=2,
                        help="moves the photographed participant has made (default: 2)")
    args = parser.parse_args()
    for path in take(args.out, args.moves):
        print(f"{path} ({path.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
