"""The web app through its HTTP forms: a whole airplane episode beside the greedy robot that
replays as recorded, the refusals that change nothing, resuming after a restart, the
experimenter's pages behind the token."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from starlette.testclient import TestClient

from hrc_asp.experiments.recordings import read_recording, replay_episode, validate_recording
from hrc_asp.web.app import create_app
from hrc_asp.web.security import csrf_token, parse_code
from hrc_asp.web.study import default_study, load_study

TOKEN = "experimenter-token"


def page_form(html: str) -> dict[str, Any]:
    """The hidden fields of the page's form, and its moves (task ids, ``wait``)."""
    fields = dict(re.findall(r'<input type="hidden" name="(\w+)" value="([^"]*)"', html))
    fields["moves"] = re.findall(r'name="move" value="(\w+)"', html)
    return fields


def decide(client: Any, html: str, pick: int = 0) -> Any:
    """Post the ``pick``-th move of the page (the last, wait, if there are fewer)."""
    form = page_form(html)
    move = form["moves"][min(pick, len(form["moves"]) - 1)]
    return client.post("/play", data={"episode": form["episode"], "step": form["step"],
                                      "csrf": form["csrf"], "move": move})


def play_episode(client: Any) -> Any:
    """Choose the first task offered until the episode ends; the verdict page."""
    page = client.get("/play")
    while 'data-testid="next"' not in page.text:
        page = decide(client, page.text)
        assert page.status_code == 200, page.text
    return page


@pytest.fixture
def app_dir(tmp_path: Path) -> tuple[TestClient, Path]:
    folder = tmp_path / "recordings"
    return TestClient(create_app(default_study(), folder, token=TOKEN)), folder


def start(client: Any) -> Any:
    response = client.post("/start", data={"agree": "yes"}, follow_redirects=False)
    assert response.status_code == 303
    return response


def stop(client: TestClient) -> None:
    """The server of ``client`` stops: its recordings are closed, as a process that ends
    closes them."""
    client.app.state.participants.close()


def only_recording(folder: Path) -> Path:
    (path,) = folder.glob("*.jsonl")
    return path


def test_welcome_page_shows_instructions_consent_and_the_agree_button(app_dir):
    client, _ = app_dir
    page = client.get("/")
    assert page.status_code == 200
    for testid in ("instructions", "consent", "agree", "resume"):
        assert f'data-testid="{testid}"' in page.text


def test_a_whole_airplane_episode_through_the_forms_replays_as_recorded(app_dir):
    client, folder = app_dir
    cookie = start(client).headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie
    first = client.get("/play")
    assert 'data-testid="gantt"' in first.text and 'data-testid="robot-plan"' in first.text
    assert 'data-testid="fatigue"' in first.text and 'data-testid="resume-code"' in first.text
    end = play_episode(client)
    assert 'data-testid="verdict"' in end.text
    path = only_recording(folder)
    assert validate_recording(path) == []
    recording = read_recording(path)
    (episode,) = recording.episodes
    assert episode.finished and episode.robot == "greedy" and episode.problem == "airplane"
    assert recording.header["secret_sha256"] is not None
    assert [e["event"] for e in recording.events[:3]] == ["participant", "consent",
                                                          "episode_start"]
    replayed = replay_episode(episode)
    assert replayed["makespan"] == pytest.approx(episode.end["makespan"])
    assert {agent: [list(row) for row in rows] for agent, rows in
            replayed["schedule"].items()} == episode.end["schedule"]
    assert f'{episode.end["makespan"]:.1f}' in end.text
    thanks = client.post("/next", data={"episode": "0", "csrf": page_form(end.text)["csrf"]})
    assert 'data-testid="thanks"' in thanks.text


def refusal(client: Any, path: Path, status: int, url: str, **kwargs: Any) -> Any:
    """Post a request that must be refused with ``status``, the recording unchanged."""
    before = path.read_bytes()
    response = client.post(url, **kwargs)
    assert response.status_code == status, response.text
    assert path.read_bytes() == before
    return response


def test_every_refused_request_changes_nothing(app_dir, tmp_path):
    client, folder = app_dir
    start(client)
    path = only_recording(folder)
    page = client.get("/play")
    form = page_form(page.text)
    ok = {"episode": form["episode"], "step": form["step"], "csrf": form["csrf"]}
    offered = set(form["moves"])
    assert "wait" not in offered  # nothing is in progress at the start
    not_now = next(str(t) for t in range(1, 9) if str(t) not in offered)
    cases = [
        ({**ok, "move": not_now}, 409),  # a task not possible now
        ({**ok, "move": "wait"}, 409),  # nothing in progress: no waiting
        ({**ok, "move": "99"}, 400),  # no such task
        ({**ok, "move": "<script>"}, 400),  # garbage
        ({**ok, "step": "1", "move": form["moves"][0]}, 403),  # a token of another step
        ({**ok, "csrf": "0" * 40, "move": form["moves"][0]}, 403),  # forged token
        ({"episode": ok["episode"], "step": ok["step"], "move": form["moves"][0]}, 400),
        ({**ok, "step": "-1", "move": form["moves"][0]}, 400),
    ]
    for data, status in cases:
        refusal(client, path, status, "/play", data=data)
    answer = refusal(client, path, 409, "/play", data={**ok, "move": not_now},
                     headers={"accept": "application/json"}).json()
    assert answer["status"] == 409 and "not possible now" in answer["error"]
    page = decide(client, page.text)  # a legal move is taken
    newer = page_form(page.text)
    replayed = {**ok, "move": form["moves"][0]}  # the old page again: an old step number
    assert "out of date" in refusal(client, path, 409, "/play", data=replayed).text
    future = {"episode": newer["episode"], "step": str(int(newer["step"]) + 1),
              "move": newer["moves"][0]}
    _, secret = parse_code(client.cookies["hrc_participant"])
    future["csrf"] = csrf_token(secret, int(future["episode"]), int(future["step"]))
    refusal(client, path, 409, "/play", data=future)  # out of order: a step not yet asked
    refusal(client, path, 409, "/next", data={"episode": "0",
                                               "csrf": csrf_token(secret, 0, "next")})
    refusal(client, path, 413, "/play", data={**ok, "move": "1", "pad": "x" * 5000})
    refusal(client, path, 413, "/play", content=iter([b"move=1&" * 400] * 3),  # streamed
            headers={"content-type": "application/x-www-form-urlencoded"})
    refusal(client, path, 403, "/play", data={**ok, "move": newer["moves"][0]},
            headers={"origin": "http://evil.example"})
    refusal(client, path, 403, "/play", data={**ok, "move": newer["moves"][0]},
            headers={"sec-fetch-site": "cross-site"})
    refusal(client, path, 400, "/play", content=b"\xff\xfe", headers={"content-type":
                                                                      "text/plain"})
    stranger = TestClient(client.app)
    refusal(stranger, path, 401, "/play", data={**ok, "move": newer["moves"][0]})
    stranger.cookies.set("hrc_participant", "pNoSuchPerson123." + "a" * 32)
    refusal(stranger, path, 404, "/play", data={**ok, "move": newer["moves"][0]})
    participant = path.stem
    stranger.cookies.set("hrc_participant", f"{participant}." + "a" * 32)
    refusal(stranger, path, 403, "/play", data={**ok, "move": newer["moves"][0]})
    assert stranger.get("/play").status_code == 403
    refusal(stranger, path, 403, "/resume", data={"code": f"{participant}." + "b" * 32})
    assert validate_recording(path) == []


def test_one_participant_cannot_act_for_another(app_dir):
    client, folder = app_dir
    start(client)
    other = TestClient(client.app)
    start(other)
    paths = sorted(folder.glob("*.jsonl"), key=lambda p: p.stat().st_mtime_ns)
    mine = page_form(client.get("/play").text)
    before = [p.read_bytes() for p in paths]
    response = other.post("/play", data={"episode": mine["episode"], "step": mine["step"],
                                         "csrf": mine["csrf"], "move": mine["moves"][0]})
    assert response.status_code == 403  # my token does not work with another's cookie
    assert [p.read_bytes() for p in paths] == before
    assert other.get("/admin/recordings/" + paths[0].name).status_code == 401


def test_a_browsers_same_origin_form_is_taken(app_dir):
    client, folder = app_dir
    start(client)
    form = page_form(client.get("/play").text)
    browser = {"origin": "http://testserver", "sec-fetch-site": "same-origin"}
    response = client.post("/play", headers=browser, data={
        "episode": form["episode"], "step": form["step"], "csrf": form["csrf"],
        "move": form["moves"][0]})
    assert response.status_code == 200
    assert page_form(response.text)["step"] == "1"
    assert len(read_recording(only_recording(folder)).episodes[0].decisions) == 1


def test_security_headers_and_no_caching_of_play_pages(app_dir):
    client, _ = app_dir
    start(client)
    for url in ("/", "/play", "/static/style.css", "/no-such-page"):
        headers = client.get(url).headers
        assert headers["x-content-type-options"] == "nosniff"
        assert "default-src 'none'" in headers["content-security-policy"]
        assert headers["cache-control"] == "no-store"
    assert client.get("/no-such-page").status_code == 404


def test_a_participant_resumes_after_a_restart_with_the_cookie_or_the_code(tmp_path):
    folder = tmp_path / "rec"
    study = default_study()
    client = TestClient(create_app(study, folder, token=TOKEN))
    start(client)
    page = client.get("/play")
    for _ in range(2):
        page = decide(client, page.text)
    code = re.search(r'data-testid="resume-code">([^<]+)<', page.text).group(1)
    path = only_recording(folder)
    before = path.read_bytes()
    stop(client)
    with_cookie = TestClient(create_app(study, folder, token=TOKEN), cookies=client.cookies)
    assert page_form(with_cookie.get("/play").text) == page_form(page.text)
    stop(with_cookie)
    restarted = TestClient(create_app(study, folder, token=TOKEN))
    assert restarted.get("/play", follow_redirects=False).status_code == 303  # no cookie yet
    restarted.post("/resume", data={"code": code})  # the code sets the cookie
    assert page_form(restarted.get("/play").text) == page_form(page.text)
    after = path.read_bytes()  # each rebuilt session says so; nothing else is written
    assert after.startswith(before)
    assert [json.loads(line)["event"] for line in after[len(before):].splitlines()] == [
        "resume", "resume"]
    end = play_episode(restarted)
    assert 'data-testid="verdict"' in end.text
    assert validate_recording(path) == []
    events = [e["event"] for e in read_recording(path).events]
    assert "resume" in events
    assert read_recording(path).episodes[0].finished


def test_the_experimenter_pages_need_the_token(app_dir):
    client, folder = app_dir
    start(client)
    play_episode(client)
    name = only_recording(folder).name
    admin = TestClient(client.app)
    assert admin.get("/admin").status_code == 401
    assert admin.get(f"/admin/recordings/{name}").status_code == 401
    assert admin.get("/admin", headers={"authorization": "Bearer wrong-token"}).status_code \
        == 403
    assert admin.get("/admin?token=wrong-token").status_code == 403
    assert admin.post("/admin/login", data={"token": "wrong"}).status_code == 403
    bearer = {"authorization": f"Bearer {TOKEN}"}
    summary = admin.get("/admin", headers=bearer)
    assert summary.status_code == 200 and "airplane-greedy" in summary.text
    assert admin.get("/admin/recordings/nobody.jsonl", headers=bearer).status_code == 404
    assert admin.get("/admin/recordings/..%2Fx.jsonl", headers=bearer).status_code == 404
    download = admin.get(f"/admin/recordings/{name}", headers=bearer)
    assert download.content == (folder / name).read_bytes()
    logged = TestClient(client.app)
    assert logged.get(f"/admin?token={TOKEN}").status_code == 200  # the printed link
    assert logged.get(f"/admin/recordings/{name}").status_code == 200


def test_counterbalanced_participants_get_the_rows_in_turn(tmp_path):
    study_file = tmp_path / "study.toml"
    study_file.write_text('name = "two"\nproblems = ["airplane"]\n'
                          'robots = ["greedy", "random"]\n[show]\noptimum = false\n')
    study = load_study(study_file)
    folder = tmp_path / "rec"
    app = create_app(study, folder, token=TOKEN)
    robots = []
    for _ in range(3):
        client = TestClient(app)
        start(client)
        newest = max(folder.glob("*.jsonl"), key=lambda p: p.stat().st_mtime_ns)
        header = read_recording(newest).header
        assert header["study_sha256"] == study.sha256
        robots.append([entry["robot"] for entry in header["plan"]])
    assert robots == [["greedy", "random"], ["random", "greedy"], ["greedy", "random"]]
    end = play_episode(client)  # the third participant's first episode: beside greedy
    assert 'data-testid="optimum"' not in end.text  # the study does not show it
    second = client.post("/next", data={"episode": "0", "csrf": page_form(end.text)["csrf"]})
    assert 'data-testid="episode-number">2<' in second.text
    assert 'data-testid="condition">airplane-random<' in second.text


def test_an_ended_episode_survives_a_restart(app_dir):
    client, folder = app_dir
    start(client)
    end = play_episode(client)
    stop(client)
    restarted = TestClient(create_app(default_study(), folder, token=TOKEN),
                           cookies=client.cookies)
    page = restarted.get("/play").text
    assert 'data-testid="next"' in page and 'data-testid="gantt"' in page
    assert re.search(r'data-testid="makespan">([^<]+)<', page).group(1) == re.search(
        r'data-testid="makespan">([^<]+)<', end.text).group(1)
    thanks = restarted.post("/next", data={"episode": "0", "csrf": page_form(page)["csrf"]})
    assert 'data-testid="thanks"' in thanks.text
    assert validate_recording(only_recording(folder)) == []


def test_a_learning_robot_survives_a_restart(tmp_path):
    """After a restart in the second episode the model-based robot, rebuilt by replaying the
    first episode, believes what the robot that played on believes, and the episode goes on."""
    study_file = tmp_path / "study.toml"
    study_file.write_text('name = "learning"\nproblems = ["airplane"]\n'
                          'robots = ["model-based"]\nepisodes = 2\n[show]\noptimum = false\n')
    study, folder = load_study(study_file), tmp_path / "rec"
    client = TestClient(create_app(study, folder, token=TOKEN))
    start(client)
    end = play_episode(client)
    page = client.post("/next", data={"episode": "0", "csrf": page_form(end.text)["csrf"]})
    assert 'data-testid="episode-number">2<' in page.text
    page = decide(client, page.text).text
    code = parse_code(client.cookies["hrc_participant"])
    played_on = client.app.state.participants.get(*code).robots["airplane-model-based"]
    stop(client)
    restarted = create_app(study, folder, token=TOKEN)
    again = TestClient(restarted, cookies=client.cookies)
    assert page_form(again.get("/play").text) == page_form(page)
    rebuilt = restarted.state.participants.get(*code).robots["airplane-model-based"]
    assert np.array_equal(played_on.policy.posterior.weights,
                          rebuilt.policy.posterior.weights)
    play_episode(again)
    path = only_recording(folder)
    assert validate_recording(path) == []
    assert [e.finished for e in read_recording(path).episodes] == [True, True]


def test_a_recording_that_does_not_replay_is_refused_and_left_alone(tmp_path):
    folder = tmp_path / "rec"
    client = TestClient(create_app(default_study(), folder, token=TOKEN))
    start(client)
    page = client.get("/play")
    decide(client, page.text)
    path = only_recording(folder)
    stop(client)
    other_file = tmp_path / "other.toml"
    other_file.write_text('name = "default"\nproblems = ["airplane"]\nepisodes = 2\n')
    before = path.read_bytes()
    other = TestClient(create_app(load_study(other_file), folder, token=TOKEN),
                       cookies=client.cookies)  # the folder of another study
    assert other.get("/play").status_code == 409
    assert path.read_bytes() == before
    lines = path.read_bytes().splitlines(keepends=True)
    steps = [n for n, line in enumerate(lines) if json.loads(line)["event"] == "step"]
    step = json.loads(lines[steps[0]])
    step["robot"] = "wait"  # not what the robot did
    lines[steps[0]] = (json.dumps(step) + "\n").encode()
    path.write_bytes(b"".join(lines))
    before = path.read_bytes()
    restarted = TestClient(create_app(default_study(), folder, token=TOKEN),
                           cookies=client.cookies)
    response = restarted.get("/play")
    assert response.status_code == 409 and "cannot be resumed" in response.text
    assert path.read_bytes() == before
