"""The viewer's front door: every HTTP and websocket request's Host and Origin checked before the
viser server sees it (stdlib only).

viser serves its page and its websocket on one port with no check of who connects: any web page the
user visits could open a websocket to ``localhost:8080`` and drive the viewer (cross-site websocket
hijacking), and a DNS-rebinding page could read it. :class:`RequestGuard` listens on the public
port, reads each connection's request head, and forwards the connection to viser (bound to
loopback on a free port) only if

- ``Host`` names an allowed host (loopback names, and the served address) on this port — a
  rebinding page's requests carry its own name;
- ``Origin``, where a browser sends one (always on a websocket), is ``http://`` an allowed host on
  this port — another site's page carries its own origin;
- on a non-loopback address, the request carries the session's token (``?token=…`` on the first
  page load, then the cookie this guard sets): the network reaches the port, not the viewer.

Anything else is answered ``403`` and counted (:attr:`RequestGuard.refused`).
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import secrets
import threading
from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]", "::1")
COOKIE = "throwlab_view_token"
HEAD_LIMIT_BYTES = 16 * 1024
HEAD_TIMEOUT_S = 10.0


def is_loopback(host: str) -> bool:
    """``host`` (a name or address to serve on) reaches this machine only."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass
class Head:
    """A request's first line and headers (names lower-cased)."""

    method: str
    target: str
    headers: dict[str, str] = field(default_factory=dict)


def parse_head(raw: bytes) -> Head | None:
    """The request head up to the blank line, or None if it is not an HTTP/1.x request."""
    try:
        text = raw.decode("latin-1")
        first, *lines = text.split("\r\n")
        method, target, version = first.split(" ")
    except ValueError:
        return None
    if not version.startswith("HTTP/1."):
        return None
    headers: dict[str, str] = {}
    for line in lines:
        if not line:
            break
        name, sep, value = line.partition(":")
        if not sep:
            return None
        headers[name.strip().lower()] = value.strip()
    return Head(method, target, headers)


def _split_host(value: str) -> tuple[str, int | None]:
    """``name[:port]`` (``[v6]:port`` too) as (name, port or None); port -1 if not a number."""
    if value.startswith("["):
        name, _, rest = value.partition("]")
        name += "]"
        port = rest[1:] if rest.startswith(":") else None
    else:
        name, _, port = value.rpartition(":") if value.count(":") == 1 else (value, "", None)
        port = port or None
    if port is None:
        return name.lower(), None
    return name.lower(), int(port) if port.isdigit() else -1


@dataclass
class Verdict:
    allowed: bool
    reason: str = ""
    set_cookie: bool = False


def check_request(head: Head, *, port: int, allowed_hosts: tuple[str, ...], token: str | None) -> Verdict:
    """Whether a request may reach the viewer (see the module docstring), and why not."""
    host = head.headers.get("host")
    if host is None:
        return Verdict(False, "no Host header")
    name, host_port = _split_host(host)
    if name not in allowed_hosts or host_port not in (None, port):
        return Verdict(False, f"Host {host[:80]!r} is not this viewer's")
    origin = head.headers.get("origin")
    if origin is not None:
        parts = urlsplit(origin)
        o_name, o_port = _split_host(parts.netloc)
        if parts.scheme != "http" or o_name not in allowed_hosts or o_port not in (None, port):
            return Verdict(False, f"Origin {origin[:80]!r} is another site")
    if token is None:
        return Verdict(True)
    query = parse_qs(urlsplit(head.target).query).get("token", [])
    cookies = dict(c.strip().split("=", 1) for c in head.headers.get("cookie", "").split(";") if "=" in c)
    if any(secrets.compare_digest(q, token) for q in query):
        return Verdict(True, set_cookie=True)
    if secrets.compare_digest(cookies.get(COOKIE, ""), token):
        return Verdict(True)
    return Verdict(False, "no token (open the URL printed by throwlab view, with its ?token=)")


class RequestGuard:
    """Listens on (``host``, ``port``: the next free one if busy; 0: any) and forwards allowed
    connections to 127.0.0.1:``inner_port`` (see the module docstring). ``token``: required on
    every request (a non-loopback ``host``); None: none."""

    def __init__(self, host: str, port: int, inner_port: int, *, token: str | None = None) -> None:
        self.host, self.inner_port, self.token = host, inner_port, token
        names = set(LOOPBACK_NAMES)
        if not is_loopback(host) and host not in ("0.0.0.0", "::"):
            names.add(host.lower() if ":" not in host else f"[{host.lower()}]")
        self.extra_hosts: set[str] = set()
        self._names = names
        self.refused = 0
        """Requests answered 403."""
        self.refusals: list[str] = []
        """Why, the last 100."""
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._server: asyncio.base_events.Server | None = None
        self._thread = threading.Thread(target=self._run, args=(port,), daemon=True, name="throwlab-view-guard")
        self._thread.start()
        self._ready.wait(timeout=30)
        if self._error is not None:
            raise self._error
        if self._server is None:
            raise OSError(f"the viewer could not listen on {host}:{port}")

    def allow_host(self, name: str) -> None:
        """Also accept requests that name this machine as ``name`` (e.g. its LAN address)."""
        self.extra_hosts.add(name.lower())

    @property
    def allowed_hosts(self) -> tuple[str, ...]:
        return tuple(self._names | self.extra_hosts)

    @property
    def port(self) -> int:
        return self._server.sockets[0].getsockname()[1]

    def _run(self, port: int) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._server = self._loop.run_until_complete(self._listen(port))
        except BaseException as err:  # reported to the constructor
            self._error = err
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()

    async def _listen(self, port: int) -> asyncio.base_events.Server:
        last: OSError | None = None
        for attempt in range(1 if port == 0 else 100):
            try:
                return await asyncio.start_server(self._handle, self.host, port + attempt)
            except OSError as err:  # busy: the next port, as viser does
                last = err
        raise OSError(f"the viewer could not listen on {self.host}:{port}-{port + 99}: {last}")

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            raw = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
        except (TimeoutError, asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError):
            writer.close()
            return
        if len(raw) > HEAD_LIMIT_BYTES:
            await self._refuse(writer, "request head too large")
            return
        head = parse_head(raw)
        verdict = (
            Verdict(False, "not an HTTP request")
            if head is None
            else check_request(head, port=self.port, allowed_hosts=self.allowed_hosts, token=self.token)
        )
        if not verdict.allowed:
            await self._refuse(writer, verdict.reason)
            return
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.inner_port)
        except OSError:
            writer.close()
            return
        up_writer.write(raw)
        cookie = (
            f"Set-Cookie: {COOKIE}={self.token}; HttpOnly; SameSite=Strict; Path=/\r\n" if verdict.set_cookie else ""
        )
        await asyncio.gather(
            self._pipe(reader, up_writer), self._pipe(up_reader, writer, insert_header=cookie), return_exceptions=True
        )

    async def _refuse(self, writer: asyncio.StreamWriter, reason: str) -> None:
        self.refused += 1
        self.refusals = [*self.refusals[-99:], reason]
        body = f"throwlab view: refused ({reason})\n".encode()
        writer.write(
            b"HTTP/1.1 403 Forbidden\r\nContent-Type: text/plain; charset=utf-8\r\n"
            + f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n".encode()
            + body
        )
        with contextlib.suppress(ConnectionError):
            await writer.drain()
        writer.close()

    @staticmethod
    async def _pipe(src: asyncio.StreamReader, dst: asyncio.StreamWriter, *, insert_header: str = "") -> None:
        """Copy ``src`` to ``dst`` until either closes; ``insert_header`` goes after the first line."""
        pending = insert_header.encode()
        try:
            while True:
                chunk = await src.read(65536)
                if not chunk:
                    break
                if pending:
                    line_end = chunk.find(b"\r\n")
                    if line_end >= 0:
                        chunk = chunk[: line_end + 2] + pending + chunk[line_end + 2 :]
                        pending = b""
                dst.write(chunk)
                await dst.drain()
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            with contextlib.suppress(Exception):
                dst.close()

    def close(self) -> None:
        def stop() -> None:
            if self._server is not None:
                self._server.close()
            self._loop.stop()

        if self._loop.is_running():
            self._loop.call_soon_threadsafe(stop)
            self._thread.join(timeout=10)
