"""Request body checks (pure ASGI): size (413 beyond ``MAX_BODY_BYTES``) and media type.

The declared ``Content-Length`` is checked first; the bytes actually received
are counted too (chunked uploads, lying headers). A non-empty body must be
``application/json`` (or ``multipart/form-data`` for ``POST /maps``): 415 otherwise.
"""

from __future__ import annotations

import json

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import PROBLEM_JSON, error_body
from .limits import MAX_BODY_BYTES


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
    """

    def __init__(self, app: ASGIApp, max_bytes: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.max_bytes = int(max_bytes)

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
