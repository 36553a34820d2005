"""service.protocol: ``GET /healthz`` answered while its request is parsed, with the fast path's body and
uvicorn's own headers, keep-alive and ordering; every other request (and a probe whose body needs I/O)
goes to the application. Driven through the protocol's own callbacks with a transport that records."""

from __future__ import annotations

import asyncio
import json
from typing import Any

from uvicorn.config import Config
from uvicorn.server import ServerState

from service.fastpath import json_body
from service.protocol import ProbeFirstProtocol

REPORT = {"status": "ok", "reasons": [], "workers": {"alive": 2}, "store": {"results": 3}}


class Transport(asyncio.Transport):
    """Records what the protocol writes."""

    def __init__(self) -> None:
        super().__init__()
        self.out = bytearray()
        self.closed = False
        self.pending = 0  # bytes the transport has not sent yet

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return {"sockname": ("127.0.0.1", 8000), "peername": ("127.0.0.1", 40000)}.get(name, default)

    def write(self, data: bytes) -> None:  # type: ignore[override]
        self.out += data

    def close(self) -> None:
        self.closed = True

    def is_closing(self) -> bool:
        return self.closed

    def get_write_buffer_size(self) -> int:
        return self.pending

    def pause_reading(self) -> None:
        pass

    def resume_reading(self) -> None:
        pass


class Compute:
    """Computations.health_now's part: the report, or None when it would need I/O."""

    def __init__(self, report: dict | None):
        self.report = report

    def health_now(self) -> dict | None:
        return self.report


def _responses(raw: bytes) -> list[tuple[bytes, dict[bytes, bytes], bytes]]:
    """(status line, headers, body) of each response in ``raw`` (bodies by content-length)."""
    out = []
    while raw:
        head, _, rest = raw.partition(b"\r\n\r\n")
        status, *lines = head.split(b"\r\n")
        headers = dict(line.split(b": ", 1) for line in lines)
        n = int(headers[b"content-length"])
        out.append((status, headers, rest[:n]))
        raw = rest[n:]
    return out


def _serve(report: dict | None, data: bytes, pending: int = 0) -> tuple[Transport, list[str]]:
    """Feed ``data`` to a fresh connection (its transport holding ``pending`` unsent bytes); the paths the
    application was asked for, each with ``+timer`` when the keep-alive timer was armed meanwhile."""
    reached: list[str] = []
    connection: list[ProbeFirstProtocol] = []

    async def app(scope: Any, receive: Any, send: Any) -> None:
        timer = connection[0].timeout_keep_alive_task is not None
        reached.append(scope["path"] + ("+timer" if timer else ""))
        body = b'{"app":true}'
        await send({"type": "http.response.start", "status": 200,
                    "headers": [(b"content-length", str(len(body)).encode()), (b"content-type", b"application/json")]})
        await send({"type": "http.response.body", "body": body})

    async def main() -> Transport:
        config = Config(app=app, http=ProbeFirstProtocol, lifespan="off", log_config=None)
        config.load()
        state = ServerState()
        protocol = ProbeFirstProtocol(config, state, {"compute": Compute(report)})
        connection.append(protocol)
        transport = Transport()
        transport.pending = pending
        protocol.connection_made(transport)
        protocol.data_received(data)
        for _ in range(20):  # let the application's tasks run
            await asyncio.sleep(0)
        assert not state.tasks, "an application task did not finish"
        return transport

    return asyncio.run(main()), reached


def test_a_probe_is_answered_without_the_application() -> None:
    transport, reached = _serve(REPORT, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
    assert reached == []
    [(status, headers, body)] = _responses(bytes(transport.out))
    assert status == b"HTTP/1.1 200 OK"
    assert body == json_body(REPORT) and json.loads(body) == REPORT
    assert headers[b"content-type"] == b"application/json" and b"connection" not in headers
    assert not transport.closed  # keep-alive


def test_a_probe_whose_report_needs_io_goes_to_the_application() -> None:
    transport, reached = _serve(None, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
    assert reached == ["/healthz"]
    [(_, _, body)] = _responses(bytes(transport.out))
    assert body == b'{"app":true}'


def test_other_requests_go_to_the_application() -> None:
    transport, reached = _serve(REPORT, b"GET /v1/qe/abc HTTP/1.1\r\nHost: x\r\n\r\n"
                                        b"POST /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n")
    assert reached == ["/v1/qe/abc", "/healthz"]
    assert [body for _, _, body in _responses(bytes(transport.out))] == [b'{"app":true}'] * 2


def test_a_pipelined_probe_goes_to_the_application_in_its_turn() -> None:
    # the probe arrives while the first request is in the application: it is started when that one
    # completes, as a task like the third (answers started from a completing response never nest)
    transport, reached = _serve(REPORT, b"GET /first HTTP/1.1\r\nHost: x\r\n\r\n"
                                        b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
                                        b"GET /third HTTP/1.1\r\nHost: x\r\n\r\n")
    assert reached == ["/first", "/healthz", "/third"]
    assert [body for _, _, body in _responses(bytes(transport.out))] == [b'{"app":true}'] * 3


def test_a_request_after_an_answered_probe_runs_without_the_keep_alive_timer() -> None:
    # regression (review): the probe's answer arms the keep-alive timer; the request parsed after it in
    # the same data ran under it, and the connection would have been closed 5 s later under that request
    transport, reached = _serve(REPORT, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n"
                                        b"GET /second HTTP/1.1\r\nHost: x\r\n\r\n")
    assert reached == ["/second"]
    bodies = [body for _, _, body in _responses(bytes(transport.out))]
    assert bodies == [json_body(REPORT), b'{"app":true}']


def test_a_probe_on_a_connection_with_unsent_bytes_goes_to_the_application() -> None:
    transport, reached = _serve(REPORT, b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n", pending=10)
    assert reached == ["/healthz"]


def test_connection_close_and_http_1_0_close_after_the_answer() -> None:
    for request in (b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n", b"GET /healthz HTTP/1.0\r\n\r\n"):
        transport, reached = _serve(REPORT, request)
        assert reached == []
        [(_, headers, body)] = _responses(bytes(transport.out))
        assert body == json_body(REPORT) and headers[b"connection"] == b"close" and transport.closed
