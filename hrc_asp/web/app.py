"""The web app: a participant plays the human beside a robot in the browser, every decision
recorded; the experimenter's pages under ``/admin``.

Pages are rendered on the server and use plain HTML forms (no script). A participant's
requests name no participant: the cookie (or the resume code) says who it is, so no request
can read or change another's recording. Each form's CSRF token answers one step; a refused
request gets a 4xx page (JSON when the client asks for it) and changes nothing.

Routes: ``GET /`` (welcome, instructions, consent, resume), ``POST /start`` (agree),
``POST /resume`` (a resume code), ``GET /play``, ``POST /play`` (a move), ``POST /next`` (the
next episode), and the experimenter's ``GET /admin``, ``POST /admin/login``,
``GET /admin/recordings/ID.jsonl``.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from jinja2 import Environment, PackageLoader, select_autoescape
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import JSONResponse, RedirectResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles
from starlette.templating import Jinja2Templates

from hrc_asp.web import admin
from hrc_asp.web.participants import Participant, Participants
from hrc_asp.web.security import (
    COOKIE,
    GuardMiddleware,
    Refusal,
    check_csrf,
    csrf_token,
    parse_code,
    resume_code,
)
from hrc_asp.web.study import Study
from hrc_asp.web.views import play_view

_FORM_FIELDS = 8  # a form of the app has at most this many fields


def templates() -> Jinja2Templates:
    """The package's page templates (HTML escaped)."""
    env = Environment(loader=PackageLoader("hrc_asp.web", "templates"),
                      autoescape=select_autoescape(default=True), auto_reload=False)
    return Jinja2Templates(env=env)


def create_app(study: Study, recordings_dir: Path, *, token: str) -> Starlette:
    """The app serving ``study``, recording into ``recordings_dir``, its admin pages behind
    ``token``."""
    if len(token) < 8:
        raise ValueError("the experimenter token must have at least 8 characters")
    pages = templates()
    participants = Participants(study, Path(recordings_dir))

    def page(request: Request, name: str, status: int = 200, **context: Any) -> Response:
        return pages.TemplateResponse(request, name, {"study": study, **context},
                                      status_code=status)

    async def form(request: Request) -> dict[str, str]:
        try:
            data = await request.form(max_files=0, max_fields=_FORM_FIELDS)
        except (HTTPException, Refusal):
            raise
        except Exception:  # a body that is no form
            raise Refusal(400, "the request is not a form") from None
        return {k: v for k, v in data.items() if isinstance(v, str)}

    async def current(request: Request) -> tuple[Participant, str]:
        code = parse_code(request.cookies.get(COOKIE))
        if code is None:
            raise Refusal(401, "you have not started yet: agree on the welcome page, or "
                               "enter your resume code there")
        return await run_in_threadpool(participants.get, *code), code[1]

    def locked(participant: Participant, method: Any, *args: Any) -> Any:
        """Call a participant's ``method`` under its lock (in a worker thread)."""
        def call() -> Any:
            with participant.lock:
                return method(*args)
        return run_in_threadpool(call)

    def signed_in(response: Response, participant: Participant, secret: str) -> Response:
        response.set_cookie(COOKIE, resume_code(participant.id, secret), httponly=True,
                            samesite="strict", path="/")
        return response

    async def welcome(request: Request) -> Response:
        code = parse_code(request.cookies.get(COOKIE))
        return page(request, "welcome.html", started=code is not None)

    async def start(request: Request) -> Response:
        data = await form(request)
        if data.get("agree") != "yes":
            raise Refusal(400, "to take part, agree to the consent text")
        participant, secret = await run_in_threadpool(participants.create)
        return signed_in(RedirectResponse("/play", 303), participant, secret)

    async def resume(request: Request) -> Response:
        data = await form(request)
        code = parse_code(data.get("code"))
        if code is None:
            raise Refusal(400, "that is not a resume code (it looks like ID.SECRET)")
        participant = await run_in_threadpool(participants.get, *code)
        return signed_in(RedirectResponse("/play", 303), participant, code[1])

    async def play(request: Request) -> Response:
        if parse_code(request.cookies.get(COOKIE)) is None:
            return RedirectResponse("/", 303)
        participant, secret = await current(request)

        def view() -> dict[str, Any]:
            step = "next" if participant.between else participant.step
            return {**play_view(participant, study),
                    "csrf": csrf_token(secret, participant.index, step),
                    "code": resume_code(participant.id, secret)}
        return page(request, "play.html", **await locked(participant, view))

    def fields(data: dict[str, str], *names: str) -> list[str]:
        missing = [name for name in names if not data.get(name)]
        if missing:
            raise Refusal(400, f"the form has no {missing[0]}")
        return [data[name] for name in names]

    def number(text: str, what: str) -> int:
        if not text.isdigit() or len(text) > 9:
            raise Refusal(400, f"not a {what}: {text[:20]!r}")
        return int(text)

    async def move(request: Request) -> Response:
        participant, secret = await current(request)
        episode, step, token, chosen = fields(await form(request), "episode", "step", "csrf",
                                              "move")
        episode, step = number(episode, "episode"), number(step, "step")
        check_csrf(secret, episode, step, token)
        await locked(participant, participant.choose, episode, step, chosen)
        return RedirectResponse("/play", 303)

    async def next_episode(request: Request) -> Response:
        participant, secret = await current(request)
        episode, token = fields(await form(request), "episode", "csrf")
        episode = number(episode, "episode")
        check_csrf(secret, episode, "next", token)
        await locked(participant, participant.next_episode, episode)
        return RedirectResponse("/play", 303)

    async def refused(request: Request, exc: Exception) -> Response:
        if isinstance(exc, Refusal):
            status, message = exc.status, exc.message
        else:
            assert isinstance(exc, HTTPException)
            status, message = exc.status_code, str(exc.detail)
        if "application/json" in request.headers.get("accept", ""):
            return JSONResponse({"error": message, "status": status}, status_code=status)
        return page(request, "error.html", status=status, status_code=status, message=message)

    routes = [
        Route("/", welcome),
        Route("/start", start, methods=["POST"]),
        Route("/resume", resume, methods=["POST"]),
        Route("/play", play),
        Route("/play", move, methods=["POST"]),
        Route("/next", next_episode, methods=["POST"]),
        Route("/favicon.ico", lambda request: Response(status_code=204)),
        *admin.routes(participants, token, page),
        Mount("/static", StaticFiles(packages=[("hrc_asp.web", "static")]), name="static"),
    ]
    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        yield
        participants.close()

    app = Starlette(routes=routes, lifespan=lifespan,
                    exception_handlers={Refusal: refused, HTTPException: refused})
    app.add_middleware(GuardMiddleware)
    app.state.participants = participants
    return app


__all__ = ["create_app", "templates"]
