"""``hrc-asp serve`` as a real server: two participants play at once, the server is killed
(SIGKILL) while both are mid-episode, restarted, and both resume with their cookies and
finish; nothing recorded before the kill is lost."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import httpx2 as httpx
from test_web_app import page_form

from hrc_asp.experiments.recordings import read_recording, validate_recording

TOKEN = "experimenter-token"


def serve(folder: Path) -> tuple[subprocess.Popen, str]:
    """Start ``hrc-asp serve`` on a free port; the process and its URL."""
    process = subprocess.Popen(
        [sys.executable, "-m", "hrc_asp.cli", "serve", "--port", "0", "--recordings",
         str(folder), "--token", TOKEN], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    line = process.stdout.readline()
    match = re.search(r"at (http://127\.0\.0\.1:\d+)/", line)
    if match is None:
        process.kill()
        raise AssertionError(f"no URL in {line!r}: {process.communicate()[1]}")
    return process, match.group(1)


def decide(client: httpx.Client, html: str) -> str:
    """Post the first move of the page; the next page."""
    form = page_form(html)
    response = client.post("/play", data={"episode": form["episode"], "step": form["step"],
                                          "csrf": form["csrf"], "move": form["moves"][0]},
                           follow_redirects=True)
    assert response.status_code == 200, response.text
    return response.text


def test_two_participants_at_once_survive_a_killed_server(tmp_path):
    folder = tmp_path / "recordings"
    process, url = serve(folder)
    moves: dict[int, list[str]] = {0: [], 1: []}
    cookies: dict[int, Any] = {}
    failures: list[BaseException] = []

    def participant(n: int) -> None:
        try:
            with httpx.Client(base_url=url, timeout=30) as client:
                page = client.post("/start", data={"agree": "yes"},
                                   follow_redirects=True).text
                cookies[n] = dict(client.cookies)
                for _ in range(2):  # two decisions each, then both wait mid-episode
                    moves[n].append(page_form(page)["moves"][0])
                    page = decide(client, page)
                assert 'data-testid="next"' not in page
        except BaseException as exc:  # reported by the main thread
            failures.append(exc)

    try:
        threads = [threading.Thread(target=participant, args=(n,)) for n in (0, 1)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(60)
        assert not failures, failures
        before = {path.name: path.read_bytes() for path in folder.glob("*.jsonl")}
        assert len(before) == 2
    finally:
        process.send_signal(signal.SIGKILL)
        process.communicate()
    for path in folder.glob("*.jsonl"):  # mid-episode, as the kill left them: valid
        assert validate_recording(path) == []
        (episode,) = read_recording(path).episodes
        assert not episode.ended and len(episode.decisions) == 2

    process, url = serve(folder)
    try:
        for n in (0, 1):
            with httpx.Client(base_url=url, cookies=cookies[n], timeout=30) as client:
                page = client.get("/play").text
                assert page_form(page)["step"] == "2"  # where the kill left it
                while 'data-testid="next"' not in page:
                    page = decide(client, page)
                assert 'data-testid="verdict"' in page
        summary = httpx.get(f"{url}/admin", headers={"authorization": f"Bearer {TOKEN}"})
        assert summary.status_code == 200
    finally:
        process.send_signal(signal.SIGTERM)
        process.communicate(timeout=30)
    recorded = {}
    for path in folder.glob("*.jsonl"):
        data = path.read_bytes()
        assert data.startswith(before[path.name])  # every event before the kill is kept
        assert validate_recording(path) == []
        recording = read_recording(path)
        (episode,) = recording.episodes
        assert episode.finished
        assert "resume" in [event["event"] for event in episode.events]
        recorded[recording.participant] = [str(s["human"]) for s in episode.decisions[:2]]
    assert sorted(recorded.values()) == sorted(moves.values())


def test_serve_refuses_a_bad_study_file_naming_it(tmp_path, capsys):
    from hrc_asp.cli import main

    study = tmp_path / "study.toml"
    study.write_text('name = "s"\nproblems = ["airplane"]\norder = "shuffled"\n')
    assert main(["serve", "--study", str(study), "--recordings", str(tmp_path / "r")]) == 2
    assert f"{study}: order: must be one of" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_serve_prints_the_url_and_token_and_warns_off_localhost(tmp_path):
    process = subprocess.Popen(
        [sys.executable, "-m", "hrc_asp.cli", "serve", "--host", "0.0.0.0", "--port", "0",
         "--recordings", str(tmp_path / "r")], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env={**os.environ, "HRC_ASP_SERVE_TOKEN": TOKEN})
    try:
        lines = [process.stdout.readline() for _ in range(3)]
    finally:
        process.send_signal(signal.SIGKILL)
        _, err = process.communicate()
    assert re.match(r"serving study default at http://0\.0\.0\.0:\d+/$", lines[0])
    assert lines[1] == f"recordings: {tmp_path / 'r'}\n"
    assert lines[2].endswith(f"/admin?token={TOKEN}\n")
    assert "warning: --host 0.0.0.0: the app is reachable from other machines" in err


def test_serve_refuses_a_port_in_use_before_writing_anything(tmp_path, capsys):
    import socket

    from hrc_asp.cli import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        folder = tmp_path / "r"
        assert main(["serve", "--port", str(port), "--recordings", str(folder)]) == 2
    assert f"--port {port}: cannot listen there" in capsys.readouterr().err
    assert not folder.exists()
