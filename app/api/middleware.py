"""Request body checks (pure ASGI): size (413 beyond ``MAX_BODY_BYTES``) and media type.

The declared ``Content-Length`` is checked first; the bytes actually received
are counted too (chunked uploads, lying headers). A non-empty body must be
``application/json`` (or ``multipart/form-data`` for ``POST /maps``): 415 otherwise.
"""

from __future__ import annotations

import json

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
                await _send_error(send, 415, f"content-type {media or '(none)'!r} is not "
                                             f"accepted here; send {' or '.join(accepted)}",
                                  "unsupported_media_type", loc=["header", "content-type"])
                return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


class TrustedHosts:
    """Serve only requests whose Host header is allowed (400 problem otherwise).

    The matching of Starlette's ``TrustedHostMiddleware`` (port ignored, ``*`` for any,
    ``*.example.org`` for subdomains), with this API's error body: a DNS-rebinding page
    (``http://evil.example`` resolving to 127.0.0.1) cannot drive a local server.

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

    def allowed(self, host: str) -> bool:
        host = host.split(":")[0] if not host.startswith("[") else host.split("]")[0] + "]"
        return any(pattern == "*" or host == pattern
                   or (pattern.startswith("*.") and host.endswith(pattern[1:]))
                   for pattern in self.allowed_hosts)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket"):
            host = Headers(scope=scope).get("host", "")
            if not self.allowed(host):
                await _send_error(send, 400, f"Host {host!r} is not served here; allowed: "
                                             f"{', '.join(self.allowed_hosts)} (--allowed-hosts)",
                                  "invalid_host", loc=["header", "host"])
                return
        await self.app(scope, receive, send)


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
