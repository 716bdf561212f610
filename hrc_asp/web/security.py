"""The web app's safety for a lab machine: secrets, CSRF tokens, refusals, and the middleware
that limits bodies, refuses cross-site posts and sets the security headers.

A participant is known only by the cookie ``PARTICIPANT.SECRET`` (HttpOnly, SameSite=Strict),
or the same text typed as a resume code; the recording keeps the secret's SHA-256, so nothing
on disk lets anyone act as the participant. Each state-changing form carries a CSRF token, the
HMAC of the participant's secret and the step it answers (``episode:step``): a form of another
participant, an old page or a forged request does not carry the token of the step now.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

#: The largest request body the app reads (a decision's form is far smaller).
MAX_BODY = 4096
COOKIE = "hrc_participant"
ADMIN_COOKIE = "hrc_admin"
_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")
_CODE = re.compile(r"([A-Za-z0-9_-]{1,64})\.([A-Za-z0-9_-]{16,128})")

#: Every response's security headers (the pages use no script, inline style or frame).
HEADERS = {
    "content-security-policy": "default-src 'none'; style-src 'self'; img-src 'self'; "
                               "form-action 'self'; frame-ancestors 'none'; base-uri 'none'",
    "x-content-type-options": "nosniff",
    "x-frame-options": "DENY",
    "referrer-policy": "same-origin",
    "cache-control": "no-store",
    "cross-origin-opener-policy": "same-origin",
}


class Refusal(Exception):
    """A request the app refuses, with its HTTP status and a one-line reason; nothing
    changed."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status, self.message = status, message


def new_participant_id() -> str:
    """A fresh anonymous participant id (``[A-Za-z0-9_-]``, 16 characters)."""
    return "p" + secrets.token_urlsafe(11)[:15]


def new_secret() -> str:
    """A fresh resume secret (32 url-safe characters)."""
    return secrets.token_urlsafe(24)


def secret_sha256(secret: str) -> str:
    """What the recording keeps of a secret."""
    return hashlib.sha256(secret.encode()).hexdigest()


def valid_id(text: str) -> bool:
    """Whether ``text`` is a participant id as recordings name them."""
    return bool(_ID.fullmatch(text))


def resume_code(participant: str, secret: str) -> str:
    """The code (and cookie value) that identifies a participant: ``ID.SECRET``."""
    return f"{participant}.{secret}"


def parse_code(text: str | None) -> tuple[str, str] | None:
    """The participant id and secret of a code or cookie, or None if it is not one."""
    match = _CODE.fullmatch((text or "").strip())
    return (match.group(1), match.group(2)) if match else None


def matches(secret: str, digest: str | None) -> bool:
    """Whether ``secret`` is the one whose SHA-256 is ``digest`` (in constant time)."""
    return digest is not None and hmac.compare_digest(secret_sha256(secret), digest)


def csrf_token(secret: str, episode: int, step: int | str) -> str:
    """The CSRF token of a participant's form answering ``step`` of ``episode``."""
    message = f"{episode}:{step}".encode()
    return hmac.new(secret.encode(), message, hashlib.sha256).hexdigest()[:40]


def check_csrf(secret: str, episode: int, step: int | str, token: str) -> None:
    """Refuse (403) a form whose token is not the one of this participant and step."""
    if not hmac.compare_digest(csrf_token(secret, episode, step).encode(),
                               token.encode("utf-8", "replace")):
        raise Refusal(403, "the form's security token is not valid for this page "
                           "(reload the page)")


def token_matches(given: str | None, token: str) -> bool:
    """Whether ``given`` is the experimenter token (compared in constant time)."""
    return given is not None and hmac.compare_digest(given.encode("utf-8", "replace"),
                                                     token.encode())


class GuardMiddleware:
    """ASGI middleware before any parsing: bodies over :data:`MAX_BODY` get 413 (by their
    ``Content-Length`` or as they stream in), a POST from another site (its ``Origin`` or
    ``Sec-Fetch-Site``) gets 403, and every response gets :data:`HEADERS`."""

    def __init__(self, app: ASGIApp, max_body: int = MAX_BODY) -> None:
        self.app, self.max_body = app, max_body

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1")
                   for k, v in scope["headers"]}

        async def send_secured(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {k.lower() for k, _ in message.get("headers", [])}
                extra = [(k.encode(), v.encode()) for k, v in HEADERS.items()
                         if k.encode() not in names]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        length = headers.get("content-length", "0")
        if not length.isdigit() or int(length) > self.max_body:
            await _plain(send_secured, 413, "request body too large")
            return
        if scope["method"] == "POST" and _cross_site(headers):
            await _plain(send_secured, 403, "cross-site request refused")
            return
        seen = 0

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_body:
                    raise BodyTooLarge(self.max_body)
            return message

        try:
            await self.app(scope, limited_receive, send_secured)
        except BodyTooLarge as exc:  # raised where no handler answers it
            await _plain(send_secured, 413, exc.message)


class BodyTooLarge(Refusal):
    """A request body over the limit, found while it streams in."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body too large (over {limit} bytes)")


def _cross_site(headers: dict[str, str]) -> bool:
    """Whether a request says it comes from another site: its ``Sec-Fetch-Site`` (sent by
    every current browser), else an ``Origin`` that is not this host."""
    site = headers.get("sec-fetch-site")
    if site is not None:
        return site not in ("same-origin", "none")
    origin = headers.get("origin")
    if origin is None or origin == "null":  # no origin to compare (the CSRF token still is)
        return False
    return origin.split("://", 1)[-1] != headers.get("host", "")


async def _plain(send: Any, status: int, text: str) -> None:
    body = f"{status}: {text}\n".encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"text/plain; charset=utf-8"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
