"""``rhino-hil serve``: the teach pendant in a web browser, served with textual-serve.

`textual-serve <https://github.com/Textual/textual-serve>`_ serves a Textual app to a browser:
each browser session's WebSocket starts the app as a subprocess (here ``rhino-hil tui --port
URL``, the very same pendant as in a terminal) and relays its screen and input.  Closing the page
closes the socket; textual-serve then tells the app to quit, and the pendant's own shutdown closes
the loop process and any virtual Rhino it spawned.  Navigating the tab away closes it too: the page
closes its socket on ``pagehide`` (:data:`CLOSE_SOCKETS_ON_PAGEHIDE`), because Chromium otherwise
kept it open ~55 s after the page was gone, with the pendant, the loop and the robot running on.

Who may drive the robot
-----------------------
A browser pendant moves a robot, so the server is careful about who reaches it:

* It binds ``127.0.0.1`` only.  ``--host`` exposes it to the network; then the server says so and
  a token is required (``--token``, or one generated and printed): the page is served only to
  ``/?token=...`` and the session's WebSocket only at ``/ws/<token>``; anything else gets 403.
* WebSockets are not bound by the browser's same-origin policy: any web page the user visits
  could open ``ws://127.0.0.1:8000/ws`` and type into the pendant.  The socket is therefore
  refused unless its ``Origin`` is this server's own address, and on the loopback binding the
  ``Host`` header must be a loopback name (no DNS rebinding).
* One session at a time drives the robot (:data:`MAX_SESSIONS`): a second tab is refused with
  409 while the first is open, because two pendants on one serial port would fight over it.
"""

from __future__ import annotations

import argparse
import hmac
import ipaddress
import re
import secrets
import shlex
import sys
from typing import Any
from urllib.parse import urlsplit

__all__ = [
    "CLOSE_SOCKETS_ON_PAGEHIDE",
    "DEFAULT_HTTP_PORT",
    "LOCAL_HOST",
    "MAX_SESSIONS",
    "ServeSettings",
    "pendant_command",
    "register",
    "run_serve",
    "settings_from_args",
]

DEFAULT_HTTP_PORT = 8000
"""Default HTTP port (textual-serve's own default)."""

LOCAL_HOST = "127.0.0.1"
"""The only address bound unless ``--host`` is given."""

MAX_SESSIONS = 1
"""Browser sessions that may drive the robot at once."""

TOKEN_BYTES = 16
"""Random bytes of a generated token (128 bits, URL-safe base64)."""

_LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]", "::1")

CLOSE_SOCKETS_ON_PAGEHIDE = """<script>
(() => {  // rhino-hil: a page that goes away closes its pendant session at once
  const Native = window.WebSocket;
  const open = new Set();
  class Tracked extends Native {
    constructor(...args) {
      super(...args);
      open.add(this);
      this.addEventListener("close", () => open.delete(this));
    }
  }
  window.WebSocket = Tracked;
  addEventListener("pagehide", () => { for (const ws of open) ws.close(1000, "page closed"); });
})();
</script>"""
"""Put first in the page's ``<head>``: every WebSocket the page opens is closed on ``pagehide``.

Navigating the tab to another page (``about:blank`` in the browser test) left the session's socket
open for 55.8 s in headless Chromium (closing the tab: 3.5 s to the pendant's exit); with this,
3.1 s.  Until the socket closes, textual-serve cannot tell the pendant to quit."""


def pendant_command(port_url: str | None, python: str = sys.executable) -> str:
    """The shell command textual-serve runs for each browser session: the terminal pendant."""
    argv = [python, "-m", "rhino_hil", "tui"]
    if port_url:
        argv += ["--port", port_url]
    return shlex.join(argv)


class ServeSettings:
    """What ``rhino-hil serve`` was asked to do, checked.

    Parameters
    ----------
    host
        Address to bind; None binds :data:`LOCAL_HOST`.
    http_port
        TCP port.
    token
        Required in the URL; None generates one when ``host`` is given, else no token.
    port_url
        Device URL of the pendant (None: a spawned virtual Rhino, as ``rhino-hil tui``).
    """

    def __init__(self, host: str | None, http_port: int, token: str | None, port_url: str | None) -> None:
        from rhino_hil.errors import RhinoHilError

        if not 0 < http_port < 65536:
            raise RhinoHilError(f"--http-port {http_port}: not a TCP port (1-65535)")
        if token is not None and (len(token) < 8 or not re.fullmatch(r"[A-Za-z0-9_-]+", token)):
            raise RhinoHilError("--token must be at least 8 characters of A-Z a-z 0-9 _ -")
        self.exposed = host is not None
        self.host = host if host is not None else LOCAL_HOST
        self.http_port = http_port
        self.token = token if token is not None else (secrets.token_urlsafe(TOKEN_BYTES) if self.exposed else None)
        self.port_url = port_url

    @property
    def url(self) -> str:
        """The address to open in a browser (with the token)."""
        host = self.host
        if host in ("0.0.0.0", "::", ""):
            host = LOCAL_HOST  # reachable from this machine; others use its network address
        elif ":" in host:
            host = f"[{host}]"
        query = f"/?token={self.token}" if self.token else "/"
        return f"http://{host}:{self.http_port}{query}"


def _is_loopback(host: str) -> bool:
    name = host.rsplit(":", 1)[0] if host.count(":") == 1 or host.startswith("[") else host
    if name in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(name.strip("[]")).is_loopback
    except ValueError:
        return False


def make_server(settings: ServeSettings, command: str | None = None) -> Any:
    """The textual-serve server for ``settings`` (imported here: textual-serve is an optional extra).

    Raises
    ------
    LinkError
        textual-serve is not installed.
    """
    from rhino_hil.errors import LinkError

    try:
        import aiohttp_jinja2
        import jinja2
        from aiohttp import web
        from textual_serve.server import Server
    except ImportError as exc:
        raise LinkError("rhino-hil serve needs textual-serve: pip install 'rhino-hil[serve]'") from exc

    token = settings.token
    ws_path = f"/ws/{token}" if token else "/ws"

    class PendantServer(Server):
        """textual-serve with a token, an Origin and Host check, and one session at a time."""

        sessions = 0

        async def _make_app(self) -> web.Application:
            app = web.Application(middlewares=[self._guard])
            aiohttp_jinja2.setup(app, loader=jinja2.FileSystemLoader(self.templates_path))
            app.add_routes([
                web.get("/", self.handle_index, name="index"),
                web.get(ws_path, self.handle_websocket, name="websocket"),
                web.static("/static", self.statics_path, name="static"),
            ])  # fmt: skip
            app.on_startup.append(self.on_startup)
            return app

        @web.middleware
        async def _guard(self, request: web.Request, handler: Any) -> web.StreamResponse:
            if not settings.exposed and not _is_loopback(request.host):
                return web.Response(status=403, text="rhino-hil serve: loopback addresses only\n")
            given = request.query.get("token", "")
            if request.path == "/" and token is not None and not hmac.compare_digest(given, token):
                return web.Response(status=403, text="rhino-hil serve: a valid ?token= is required\n")
            if request.path.startswith("/ws"):
                origin = request.headers.get("Origin", "")
                if not origin or urlsplit(origin).netloc != request.host:
                    return web.Response(status=403, text="rhino-hil serve: cross-origin WebSocket refused\n")
                if PendantServer.sessions >= MAX_SESSIONS:
                    return web.Response(status=409, text="rhino-hil serve: another browser session holds the pendant\n")
            response: web.StreamResponse = await handler(request)
            return response

        async def handle_websocket(self, request: web.Request) -> web.WebSocketResponse:
            PendantServer.sessions += 1
            try:
                response: web.WebSocketResponse = await super().handle_websocket(request)
                return response
            finally:
                PendantServer.sessions -= 1

        async def handle_index(self, request: web.Request) -> web.Response:
            base = f"{request.scheme}://{request.host}"  # the address the browser used, also behind --host
            context = {
                "font_size": 16,
                "app_websocket_url": "ws" + base[4:] + ws_path,
                "config": {"static": {"url": f"{base}/static/"}},
                "application": {"name": self.title},
            }
            response: web.Response = aiohttp_jinja2.render_template("app_index.html", request, context)
            if response.text is not None:
                response.text = response.text.replace("<head>", "<head>\n" + CLOSE_SOCKETS_ON_PAGEHIDE, 1)
            return response

        async def on_startup(self, app: web.Application) -> None:
            print(f"rhino-hil pendant on {settings.url}", flush=True)

    return PendantServer(command or pendant_command(settings.port_url), host=settings.host,
                         port=settings.http_port, title="rhino-hil teach pendant")


def settings_from_args(args: argparse.Namespace) -> ServeSettings:
    """Check the command line (see :func:`register`)."""
    return ServeSettings(args.host, int(args.http_port), args.token, args.port_url)


def run_serve(args: argparse.Namespace) -> int:
    """Serve the pendant until interrupted; returns the exit code."""
    settings = settings_from_args(args)
    if settings.exposed:
        print(f"rhino-hil serve: WARNING: exposing a robot pendant to the network on {settings.host}:"
              f"{settings.http_port}; anyone with the token can move the robot. Token required: {settings.url}",
              file=sys.stderr, flush=True)
    server = make_server(settings)
    server.serve()
    return 0


def register(subparsers: Any) -> None:
    """Add ``rhino-hil serve``."""
    p = subparsers.add_parser(
        "serve", help="the teach pendant in a web browser (textual-serve), on 127.0.0.1 by default",
        description="Serve the teach pendant to a web browser. Each browser session runs `rhino-hil tui` "
        "on the device; closing the page closes the pendant and its loop. Binds 127.0.0.1 only unless "
        "--host is given, which requires a token in the URL.",
    )
    p.add_argument("--port-url", metavar="URL", default=None,
                   help="device URL or serial port path (default: spawn a virtual Rhino, as `rhino-hil tui`)")
    p.add_argument("--http-port", type=int, default=DEFAULT_HTTP_PORT, metavar="N",
                   help="HTTP port (default: %(default)s)")
    p.add_argument("--host", default=None,
                   help="address to bind instead of 127.0.0.1 (exposes the pendant: a token is then required)")
    p.add_argument("--token", default=None,
                   help="the token the URL must carry (default with --host: a random one, printed)")
    p.set_defaults(func=run_serve)
