"""``hrc-asp serve``: the web app where participants play the human beside a robot, every
decision recorded (:mod:`hrc_asp.web`)."""

from __future__ import annotations

import argparse
import ipaddress
import os
import secrets
import socket
from pathlib import Path
from typing import Any

from hrc_asp.cli.common import _bounded_int, add_command, warn
from hrc_asp.errors import ConfigurationError
from hrc_asp.output import terminal_safe

#: The environment variable that may hold the experimenter token.
TOKEN_ENV = "HRC_ASP_SERVE_TOKEN"
#: Where the recordings go unless ``--recordings`` says otherwise: ``runs/serve/<study>``.
RECORDINGS = Path("runs") / "serve"


def _bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host``:``port`` (port 0: a free one)."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port,
                                                             type=socket.SOCK_STREAM)[0]
    except socket.gaierror as exc:
        raise ConfigurationError(f"--host {host}: cannot resolve it ({exc.strerror})") from None
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def _is_local(sock: socket.socket) -> bool:
    return ipaddress.ip_address(sock.getsockname()[0].split("%")[0]).is_loopback


def _cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from hrc_asp.web.app import create_app
    from hrc_asp.web.study import default_study, load_study

    study = default_study() if args.study is None else load_study(args.study)
    token = args.token or os.environ.get(TOKEN_ENV) or secrets.token_urlsafe(18)
    if len(token) < 8:
        raise ConfigurationError("--token: the experimenter token needs at least 8 characters")
    folder = args.recordings if args.recordings is not None else RECORDINGS / study.name
    app = create_app(study, folder, token=token)
    engine = app.state.participants.engine
    for problem in dict.fromkeys(c.problem for c in study.conditions):
        engine.optimum(problem)  # searched now, not while the first participant waits
    sock = _bind(args.host, args.port)
    if not _is_local(sock):
        warn(f"--host {args.host}: the app is reachable from other machines; anyone who can "
             "reach it can take part (the experimenter pages still need the token)")
    host, port = sock.getsockname()[:2]
    url = f"http://{f'[{host}]' if ':' in host else host}:{port}"
    print(f"serving study {terminal_safe(study.name)} at {url}/", flush=True)
    print(f"recordings: {terminal_safe(folder)}", flush=True)
    print(f"experimenter pages: {url}/admin?token={token}", flush=True)
    config = uvicorn.Config(app, log_level="warning", access_log=False)
    uvicorn.Server(config).run(sockets=[sock])
    return 0


def add_serve_command(commands: Any, problem_help: str) -> None:
    """Add ``serve`` to the ``hrc-asp`` parser (``commands``: its sub-parsers)."""
    serve = add_command(
        commands, "serve", _cmd_serve,
        help="serve the web app where participants play the human beside a robot",
        description="A local web app: each participant agrees to the consent text, plays the "
                    "study's episodes beside its robots in the browser and may resume later; "
                    "every decision is appended to the participant's recording "
                    "(RECORDINGS/<id>.jsonl). The experimenter's summary and downloads are "
                    "under /admin, behind the token printed at startup.")
    serve.add_argument("--host", default="127.0.0.1",
                       help="the address to listen on (default: 127.0.0.1, this machine only)")
    serve.add_argument("--port", type=_bounded_int(0, 65535), default=8000,
                       help="the port (default: 8000; 0: a free one)")
    serve.add_argument("--study", type=Path, default=None, metavar="STUDY.toml",
                       help="the study file (default: one airplane episode beside the greedy "
                            "robot)")
    serve.add_argument("--recordings", type=Path, default=None, metavar="DIR",
                       help=f"where the recordings go (default: {RECORDINGS}/<study name>)")
    serve.add_argument("--token", default=None,
                       help=f"the experimenter token (default: ${TOKEN_ENV}, else a random "
                            "one)")
