"""Request body checks (pure ASGI): size (413 beyond ``MAX_BODY_BYTES``) and media type.

The declared ``Content-Length`` is checked first; the bytes actually received
are counted too (chunked uploads, lying headers). A non-empty body must be
``application/json`` (or ``multipart/form-data`` for ``POST /maps``): 415 otherwise.
"""

from __future__ import annotations

import json
import os
import re
from urllib.parse import urlsplit

import anyio
from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import PROBLEM_JSON, error_body
from .limits import BODY_READ_TIMEOUT_S, MAX_BODY_BYTES


async def _send_error(send: Send, status: int, msg: str, kind: str, *,
                      loc: list[str] | None = None) -> None:
    body = json.dumps(error_body(status, ["body"] if loc is None else loc, msg, kind)).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", PROBLEM_JSON.encode()),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


def _charset(content_type: str) -> str | None:
    """The ``charset`` parameter of a Content-Type value, lower case and unquoted; None if
    there is none."""
    for parameter in content_type.split(";")[1:]:
        name, _, value = parameter.partition("=")
        if name.strip().lower() == "charset":
            return value.strip().strip('"').lower()
    return None


class BodySizeLimit:
    """Read the whole request body (at most ``max_bytes``) before the app sees it.

    Parameters
    ----------
    app : ASGI app
    max_bytes : int
        Largest accepted body, bytes.
    timeout_s : float
        Seconds allowed to receive the whole body (a slow upload gets 408).
    """

    def __init__(self, app: ASGIApp, max_bytes: int = MAX_BODY_BYTES,
                 timeout_s: float = BODY_READ_TIMEOUT_S) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)
        self.timeout_s = float(timeout_s)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        too_large = (f"request body exceeds the limit of {self.max_bytes} bytes "
                     f"({self.max_bytes / 2 ** 20:g} MiB)")
        headers = Headers(scope=scope)
        declared = headers.get("content-length")
        if declared is not None:
            if not declared.strip().isdigit():
                await _send_error(send, 400, f"Content-Length {declared!r} is not a byte count",
                                  "invalid_header")
                return
            if int(declared) > self.max_bytes:
                await _send_error(send, 413, too_large, "body_too_large")
                return
        chunks: list[bytes] = []
        received = 0
        with anyio.move_on_after(self.timeout_s) as deadline:
            while True:
                message = await receive()
                if message["type"] == "http.disconnect":
                    return
                chunk = message.get("body", b"")
                received += len(chunk)
                if received > self.max_bytes:
                    await _send_error(send, 413, too_large, "body_too_large")
                    return
                chunks.append(chunk)
                if not message.get("more_body", False):
                    break
        if deadline.cancelled_caught:
            await _send_error(send, 408, f"the request body did not arrive within "
                                         f"{self.timeout_s:g} s (body_read_timeout_s); "
                                         f"{received} bytes received", "body_timeout")
            return
        body = b"".join(chunks)
        if body:
            media = headers.get("content-type", "").split(";")[0].strip().lower()
            accepted = ["application/json"]
            if scope["path"] == "/maps":
                accepted.append("multipart/form-data")
            if media not in accepted:
                await _send_error(send, 415, f"content-type {media[:100] or '(none)'!r} is not "
                                             f"accepted here; send {' or '.join(accepted)}",
                                  "unsupported_media_type", loc=["header", "content-type"])
                return
            charset = _charset(headers.get("content-type", ""))
            if media == "application/json" and charset not in (None, "utf-8", "utf8"):
                await _send_error(send, 415, f"charset {charset[:40]!r} is not accepted: a JSON "
                                             "body is UTF-8 (RFC 8259); send charset=utf-8 "
                                             "or none", "unsupported_media_type",
                                  loc=["header", "content-type"])
                return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


# A Host header (RFC 9110 section 7.2 / RFC 3986 authority without userinfo): a bracketed
# IPv6 address or a DNS name / IPv4 address, then an optional port; nothing else.
_HOST = re.compile(r"(\[[0-9a-f:.]+\]|[a-z0-9](?:[a-z0-9.-]*[a-z0-9])?\.?)(?::[0-9]{1,5})?")


def host_name(value: str) -> str | None:
    """The name of a Host header value, lower case, without port or trailing dot; None if
    the value is not a plain ``host[:port]`` (``127.0.0.1:80@evil.com``, ``[::1].evil.com``,
    a path, spaces)."""
    match = _HOST.fullmatch(value.strip().lower())
    return None if match is None else match[1].removesuffix(".")


class TrustedHosts:
    """Serve only requests whose Host header is allowed (400 problem otherwise).

    The matching of Starlette's ``TrustedHostMiddleware`` (port ignored, ``*`` for any,
    ``*.example.org`` for subdomains), case-insensitive, with this API's error body: a
    DNS-rebinding page (``http://evil.example`` resolving to 127.0.0.1) cannot drive a local
    server. A value that is not a plain ``host[:port]``, a request with two Host headers,
    and an absolute-form request line (``GET http://evil.example/health``, whose authority
    replaces the Host header) naming a host not allowed are refused too.

    Parameters
    ----------
    app : ASGI app
    allowed_hosts : sequence of str
    """

    def __init__(self, app: ASGIApp, allowed_hosts: list[str]) -> None:
        for pattern in allowed_hosts:
            if pattern != "*" and "*" in pattern.removeprefix("*."):
                raise ValueError(f"allowed host {pattern!r}: a wildcard is only '*' or "
                                 "a leading '*.'")
        self.app = app
        self.allowed_hosts = list(allowed_hosts)
        self._patterns = [pattern.lower().removesuffix(".") for pattern in allowed_hosts]

    def allowed(self, host: str) -> bool:
        name = host_name(host)
        if name is None:
            return False
        return any(pattern == "*" or name == pattern
                   or (pattern.startswith("*.") and name.endswith(pattern[1:]))
                   for pattern in self._patterns)

    def _refusal(self, scope: Scope) -> tuple[str, list[str]] | None:
        """(message, loc) of why the request's host is refused, None if it is allowed."""
        values = [v.decode("latin-1") for k, v in scope.get("headers", ()) if k == b"host"]
        if len(values) > 1:
            return f"{len(values)} Host headers were sent; send one", ["header", "host"]
        target = scope.get("mcdwa.request_target")  # absolute form, from StrictHttpTools
        if target is None and scope["type"] == "http" and not scope["path"].startswith("/"):
            target = scope["path"].encode("latin-1")  # h11 keeps the whole target as the path
        if target is not None:
            authority = urlsplit(target.decode("latin-1")).netloc
            if not self.allowed(authority):
                return (f"the request line's target names the host {authority[:100]!r}, which "
                        f"is not served here; allowed: {', '.join(self.allowed_hosts)} "
                        "(--allowed-hosts)", ["request_target"])
            return None
        host = values[0] if values else ""
        if not self.allowed(host):
            return (f"Host {host[:100]!r} is not served here; allowed: "
                    f"{', '.join(self.allowed_hosts)} (--allowed-hosts)", ["header", "host"])
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket"):
            refusal = self._refusal(scope)
            if refusal is not None:
                await _send_error(send, 400, refusal[0], "invalid_host", loc=refusal[1])
                return
        await self.app(scope, receive, send)


try:
    from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol
except ImportError:  # no httptools: uvicorn's h11 keeps an absolute target in the path
    HttpToolsProtocol = None


class StrictHttpTools(HttpToolsProtocol or object):
    """uvicorn's httptools protocol with what it lacks against slow and many clients.

    * A request's headers must arrive within :attr:`header_timeout_s` of the connection
      being opened or of the request's first byte (uvicorn itself has no such timer: a
      connection that sends nothing, or a header line every few seconds, stays open
      forever); past it the connection is closed. Idle keep-alive connections are closed
      by uvicorn's ``timeout_keep_alive``.
    * At most :attr:`max_connections` connections are open per worker; one more is
      answered ``503`` and closed at once (file descriptors are never exhausted).
    * An absolute-form request target (``GET http://host/path HTTP/1.1``) is kept in
      ``scope["mcdwa.request_target"]``: uvicorn keeps only its path, so
      :class:`TrustedHosts` could not see the host it names.

    ``serve`` passes it to uvicorn (``http=``); the two limits are read from
    ``MCDWA_HEADER_TIMEOUT_S`` and ``MCDWA_MAX_CONNECTIONS`` (defaults 10 s, 1000), so
    that every worker process gets them.
    """

    header_timeout_s = float(os.environ.get("MCDWA_HEADER_TIMEOUT_S", "10"))
    max_connections = int(os.environ.get("MCDWA_MAX_CONNECTIONS", "1000"))

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._header_timer = None
        if len(self.connections) > self.max_connections:
            transport.write(b"HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain\r\n"
                            b"retry-after: 5\r\nconnection: close\r\ncontent-length: 33\r\n"
                            b"\r\ntoo many connections; retry later")
            transport.close()
            return
        self._start_header_timer()

    def _start_header_timer(self) -> None:
        self._stop_header_timer()
        self._header_timer = self.loop.call_later(self.header_timeout_s, self._headers_too_slow)

    def _stop_header_timer(self) -> None:
        timer, self._header_timer = getattr(self, "_header_timer", None), None
        if timer is not None:
            timer.cancel()

    def _headers_too_slow(self) -> None:
        self._header_timer = None
        if not self.transport.is_closing():
            self.transport.close()

    def on_message_begin(self) -> None:
        super().on_message_begin()
        if getattr(self, "_header_timer", None) is None:
            self._start_header_timer()

    def connection_lost(self, exc) -> None:
        self._stop_header_timer()
        super().connection_lost(exc)

    def on_headers_complete(self) -> None:
        self._stop_header_timer()
        target = bytes(self.url)
        super().on_headers_complete()
        # The request's task starts on the loop's next turn, with this same scope dict.
        if not target.startswith(b"/"):
            self.scope["mcdwa.request_target"] = target


LOOPBACK_HOSTS = ["localhost", "127.0.0.1", "[::1]"]


def default_allowed_hosts(bind: str) -> list[str]:
    """Host headers served by default for a bind address: the loopback names for a loopback
    bind, the address itself added for another one, anything (``*``) for ``0.0.0.0`` /
    ``::``, whose public names only the operator knows (``--allowed-hosts``)."""
    if bind in ("0.0.0.0", "::", ""):
        return ["*"]
    return LOOPBACK_HOSTS + ([] if bind in ("127.0.0.1", "localhost", "::1") else [bind])


def parse_allowed_hosts(text: str | None, bind: str) -> list[str]:
    """``--allowed-hosts a,b`` as a list (None: :func:`default_allowed_hosts`)."""
    if text is None:
        return default_allowed_hosts(bind)
    hosts = [part.strip() for part in text.split(",") if part.strip()]
    if not hosts:
        raise ValueError("--allowed-hosts is empty: give host names, or * for any")
    return hosts
