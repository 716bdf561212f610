"""Driving ``hrc-asp serve`` in a real browser: Debian's headless chromium through Playwright
(whose own browser download is not used), and the server in a subprocess on a free port.

``make browser`` installs chromium when it is missing; ``$HRC_ASP_CHROMIUM`` names another one.
Without a browser the tests fail (with this message), they do not skip.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The environment variable naming the chromium to drive.
CHROMIUM_ENV = "HRC_ASP_CHROMIUM"
#: Debian's chromium (``apt-get install chromium``).
DEBIAN_CHROMIUM = "/usr/bin/chromium"


class BrowserMissing(RuntimeError):
    """No chromium to drive; the message says how to get one."""


def chromium_executable() -> str:
    """The chromium to drive: ``$HRC_ASP_CHROMIUM``, or Debian's ``/usr/bin/chromium``."""
    path = os.environ.get(CHROMIUM_ENV) or DEBIAN_CHROMIUM
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        raise BrowserMissing(
            f"no chromium at {path}: run 'make browser' (it runs apt-get install chromium) or "
            f"set {CHROMIUM_ENV} to a chromium executable")
    return path


def launch_chromium(playwright: Any) -> Any:
    """A headless chromium (a Playwright ``Browser``) of :func:`chromium_executable`; as root,
    without chromium's sandbox (which refuses to run as root)."""
    args = ["--no-sandbox"] if os.geteuid() == 0 else []
    return playwright.chromium.launch(executable_path=chromium_executable(), headless=True,
                                      args=args)


def free_port() -> int:
    """A TCP port on localhost that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Server:
    """A running ``hrc-asp serve``: its base URL, process and the file its output goes to."""

    url: str
    process: subprocess.Popen[bytes]
    log: Path

    def output(self) -> str:
        """What the server printed so far (standard output and error)."""
        return self.log.read_text(encoding="utf-8", errors="replace")


@contextlib.contextmanager
def served(recordings: Path, *options: str, log: Path,
           timeout: float = 60.0) -> Iterator[Server]:
    """Run ``python -m hrc_asp.cli serve --port P --recordings DIR [options]`` until the block
    ends; yield once its page answers (the server's output goes to ``log``)."""
    port = free_port()
    command: Sequence[str] = [sys.executable, "-m", "hrc_asp.cli", "serve", "--port",
                              str(port), "--recordings", str(recordings), *options]
    url = f"http://127.0.0.1:{port}"
    with log.open("wb") as sink:
        process = subprocess.Popen(command, stdout=sink, stderr=subprocess.STDOUT)
    server = Server(url, process, log)
    try:
        _wait_until_up(server, timeout)
        yield server
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _wait_until_up(server: Server, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while True:
        if server.process.poll() is not None:
            raise RuntimeError(f"hrc-asp serve exited with status {server.process.returncode}:"
                               f"\n{server.output()}")
        try:
            with urllib.request.urlopen(server.url + "/", timeout=2):
                return
        except urllib.error.HTTPError:  # it answers (an error page is an answer)
            return
        except OSError:
            pass
        if time.monotonic() > deadline:
            raise RuntimeError(f"hrc-asp serve did not answer at {server.url} within "
                               f"{timeout:g} s:\n{server.output()}")
        time.sleep(0.1)
