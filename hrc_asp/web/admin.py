"""The experimenter's pages: a summary per participant and per condition, and the recordings
to download; each needs the experimenter token (401 without one, 403 for a wrong one).

The token comes as ``Authorization: Bearer TOKEN``, as the admin cookie (set by the login
form, or by opening ``/admin?token=TOKEN`` once, the link ``hrc-asp serve`` prints), and is
compared in constant time.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from statistics import fmean
from typing import Any

from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, RedirectResponse, Response
from starlette.routing import Route

from hrc_asp.experiments.recordings import read_recording
from hrc_asp.web.security import ADMIN_COOKIE, Refusal, token_matches

_FILE = re.compile(r"[A-Za-z0-9_-]{1,64}\.jsonl")


def summary(paths: list[Any]) -> dict[str, list[dict[str, Any]]]:
    """Per participant and per condition: episodes planned and finished, makespans, unwanted
    assemblies, decisions and their mean time (a recording that cannot be read is listed with
    its error)."""
    people, conditions = [], {}
    for path in paths:
        try:
            recording = read_recording(path)
        except (ValueError, OSError) as exc:
            people.append({"participant": path.stem, "file": path.name, "error": str(exc)})
            continue
        ended = [e for e in recording.episodes if e.end is not None]
        finished = [e for e in ended if e.end.get("finished")]
        times = [d["decision"]["decision_s"] for e in recording.episodes for d in e.decisions]
        people.append({
            "participant": recording.participant, "file": path.name,
            "planned": len(recording.header.get("plan", [])), "finished": len(finished),
            "unwanted": sum(e.end.get("verdict") == "unwanted" for e in finished),
            "makespan": _mean([e.end["makespan"] for e in finished]),
            "decisions": len(times), "decision_s": _mean(times),
            "torn_tail": recording.torn_tail})
        for episode in recording.episodes:
            row = conditions.setdefault(episode.condition, {
                "condition": episode.condition, "episodes": 0, "finished": 0,
                "unwanted": 0, "makespans": [], "times": []})
            row["episodes"] += 1
            row["times"] += [d["decision"]["decision_s"] for d in episode.decisions]
            if episode.end is not None and episode.end.get("finished"):
                row["finished"] += 1
                row["unwanted"] += episode.end.get("verdict") == "unwanted"
                row["makespans"].append(episode.end["makespan"])
    by_condition = [{"condition": r["condition"], "episodes": r["episodes"],
                     "finished": r["finished"], "unwanted": r["unwanted"],
                     "makespan": _mean(r.pop("makespans")), "decisions": len(r["times"]),
                     "decision_s": _mean(r.pop("times"))} for r in conditions.values()]
    return {"participants": people, "conditions": sorted(by_condition,
                                                         key=lambda r: r["condition"])}


def _mean(values: list[float]) -> float | None:
    return fmean(values) if values else None


def routes(participants: Any, token: str, page: Callable[..., Response]) -> list[Route]:
    """The ``/admin`` routes of an app whose participants are ``participants``."""

    def authorize(request: Request) -> None:
        given = request.cookies.get(ADMIN_COOKIE)
        header = request.headers.get("authorization", "")
        if header.lower().startswith("bearer "):
            given = header[7:].strip()
        if given is None:
            raise Refusal(401, "the experimenter's pages need the token (open the link "
                               "hrc-asp serve printed, or log in at /admin/login)")
        if not token_matches(given, token):
            raise Refusal(403, "wrong experimenter token")

    def signed_in(response: Response) -> Response:
        response.set_cookie(ADMIN_COOKIE, token, httponly=True, samesite="strict",
                            path="/admin")
        return response

    async def overview(request: Request) -> Response:
        given = request.query_params.get("token")
        if given is not None:  # the printed link: keep the token in a cookie, not the URL
            if not token_matches(given, token):
                raise Refusal(403, "wrong experimenter token")
            return signed_in(RedirectResponse("/admin", 303))
        authorize(request)
        data = await run_in_threadpool(summary, participants.recordings())
        return page(request, "admin.html", **data)

    async def login_form(request: Request) -> Response:
        return page(request, "admin_login.html")

    async def login(request: Request) -> Response:
        data = await request.form(max_files=0, max_fields=4)
        given = data.get("token")
        if not isinstance(given, str) or not given:
            raise Refusal(401, "enter the experimenter token")
        if not token_matches(given, token):
            raise Refusal(403, "wrong experimenter token")
        return signed_in(RedirectResponse("/admin", 303))

    async def download(request: Request) -> Response:
        authorize(request)
        name = request.path_params["name"]
        path = participants.folder / name
        if not _FILE.fullmatch(name) or not path.is_file():
            raise Refusal(404, f"no recording {name[:80]!r}")
        return FileResponse(path, media_type="application/x-ndjson", filename=name)

    return [Route("/admin", overview), Route("/admin/login", login_form),
            Route("/admin/login", login, methods=["POST"]),
            Route("/admin/recordings/{name}", download)]
