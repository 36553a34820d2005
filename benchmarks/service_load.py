"""Load benchmark of the HTTP service (issue 10's load targets), one server process on loopback.

    python benchmarks/service_load.py [--duration 10] [--concurrency 64] [--health-hz 20] [--json FILE]

Starts ``uvicorn service.app:app --http service.protocol:ProbeFirstProtocol`` as the README's first
command does (default settings, access log on; ``--http httptools`` for uvicorn's own protocol),
with a temporary SQLite cache, warms the cache with a few qe problems, then drives for ``--duration``
seconds each, on ``--concurrency`` keep-alive connections (closed loop: each sends its
next request when its answer has come):

  (a) cached ``GET /v1/qe/{id}`` (the warmed ids in turn);
  (b) repeated ``POST /v1/qe`` of one body (a cached problem, answered ``"cached": true``);

while one more connection probes ``/healthz`` at ``--health-hz``. Every answer is checked: status 200,
and the body byte for byte the one the warm-up saw (any other answer is an error). It prints
requests/s, latency p50/p99, the /healthz latencies, errors, the server process's CPU time per
request and the load generator's own CPU time, and the machine (CPU model, logical CPUs, load
average). The generator is a single asyncio process on raw sockets (uvloop when installed), and it
shares the machine's CPUs with the server: on a 2-CPU machine its CPU time is CPU the server did not
get. ``--url`` drives a server already running instead (its CPU time is then not measured).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import resource
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import urlsplit

ROOT = Path(__file__).resolve().parents[1]

# Small problems (each a fraction of a second of CAD) whose answers the warm-up stores.
WARM_BODIES: list[dict[str, Any]] = [
    {"formula": "forall x: x^2 + b*x + c > 0", "variables": ["b", "c"]},
    {"formula": "exists x: x^2 + b*x + c = 0", "variables": ["b", "c"]},
    {"formula": "0 < a1 < 1 and 0 < a2 - a1 < 1", "variables": ["a1", "a2"]},
    {"formula": "exists y: x^2 + y^2 < 1", "variables": ["x"]},
]


# -- the machine and the processes' CPU time

def machine() -> dict[str, Any]:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu_model": model, "logical_cpus": os.cpu_count(), "load_average": [round(x, 2) for x in os.getloadavg()],
            "python": platform.python_version(), "platform": platform.platform()}


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of a process (Linux /proc), None where unknown."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    ticks = os.sysconf("SC_CLK_TCK")
    return (int(fields[11]) + int(fields[12])) / ticks  # utime, stime (fields 14 and 15 of stat)


def own_cpu_seconds() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def commit() -> str:
    """The checkout's commit (``+dirty`` with uncommitted changes), or "unknown"."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def server_impl() -> dict[str, str]:
    """What uvicorn's "auto" picks in this interpreter: uvloop/httptools when installed."""
    out = {}
    for name, fallback in (("uvloop", "asyncio"), ("httptools", "h11")):
        try:
            __import__(name)
            out[name] = "installed"
        except ImportError:
            out[name] = f"not installed ({fallback})"
    return out


# -- a minimal HTTP/1.1 keep-alive client on raw sockets

class ResponseError(Exception):
    pass


class Conn(asyncio.Protocol):
    """One keep-alive connection: one request at a time, the answer framed by its Content-Length."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.waiter: asyncio.Future[tuple[int, bytes]] | None = None
        self.transport: Any = None  # an asyncio.Transport (uvloop's does not subclass it)
        self.lost: BaseException | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport
        sock = transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def connection_lost(self, exc: BaseException | None) -> None:
        self.lost = exc or ConnectionResetError("connection closed")
        if self.waiter is not None and not self.waiter.done():
            self.waiter.set_exception(self.lost)

    def data_received(self, data: bytes) -> None:
        self.buf += data
        self._parse()

    def _parse(self) -> None:
        if self.waiter is None or self.waiter.done():
            return
        end = self.buf.find(b"\r\n\r\n")
        if end < 0:
            return
        head = bytes(self.buf[:end])
        lines = head.split(b"\r\n")
        try:
            status = int(lines[0].split(b" ", 2)[1])
        except (IndexError, ValueError):
            self.waiter.set_exception(ResponseError(f"bad status line {lines[0]!r}"))
            return
        length = None
        for line in lines[1:]:
            name, _, value = line.partition(b":")
            if name.strip().lower() == b"content-length":
                length = int(value)
        if length is None:
            self.waiter.set_exception(ResponseError("no content-length (chunked answers are not handled)"))
            return
        if len(self.buf) < end + 4 + length:
            return
        body = bytes(self.buf[end + 4:end + 4 + length])
        del self.buf[:end + 4 + length]
        self.waiter.set_result((status, body))

    async def request(self, data: bytes) -> tuple[int, bytes]:
        if self.lost is not None:
            raise self.lost
        assert self.transport is not None
        self.waiter = asyncio.get_running_loop().create_future()
        self.transport.write(data)
        self._parse()
        return await self.waiter


async def connect(host: str, port: int) -> Conn:
    _, proto = await asyncio.get_running_loop().create_connection(Conn, host, port)
    return proto


def get_bytes(host: str, path: str) -> bytes:
    return f"GET {path} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode()


def post_bytes(host: str, path: str, body: bytes) -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n").encode() + body


def percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


@dataclass
class Phase:
    name: str
    latencies: list[float] = field(default_factory=list)
    errors: dict[str, int] = field(default_factory=dict)
    health: list[float] = field(default_factory=list)
    health_errors: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    generator_cpu: float = 0.0
    server_cpu: float | None = None

    def error(self, what: str, health: bool = False) -> None:
        d = self.health_errors if health else self.errors
        d[what] = d.get(what, 0) + 1

    def report(self) -> dict[str, Any]:
        n = len(self.latencies)
        ms = 1000.0

        def r(x: float | None, k: int = 2) -> float | None:
            return None if x is None else round(x, k)

        return {
            "phase": self.name, "seconds": r(self.seconds), "requests": n, "requests_per_s": r(n / self.seconds, 0),
            "latency_ms": {"p50": r((percentile(self.latencies, 50) or 0) * ms),
                           "p99": r((percentile(self.latencies, 99) or 0) * ms),
                           "max": r(max(self.latencies, default=0) * ms)},
            "errors": dict(self.errors), "healthz_probes": len(self.health),
            "healthz_ms": {"p50": r((percentile(self.health, 50) or 0) * ms),
                           "p99": r((percentile(self.health, 99) or 0) * ms),
                           "max": r(max(self.health, default=0) * ms)},
            "healthz_errors": dict(self.health_errors),
            "generator_cpu_s": r(self.generator_cpu), "generator_cpu_share": r(self.generator_cpu / self.seconds),
            "server_cpu_s": r(self.server_cpu),
            "server_cpu_ms_per_request": None if self.server_cpu is None or not n else r(self.server_cpu / n * ms, 3),
        }


async def drive(host: str, port: int, phase: Phase, requests: list[tuple[bytes, bytes]], concurrency: int,
                duration: float, health_hz: float, server_pid: int | None) -> None:
    """``requests``: (request bytes, expected body) pairs, sent in turn by every connection."""
    conns = [await connect(host, port) for _ in range(concurrency)]
    probe = await connect(host, port)
    health_req = get_bytes(host, "/healthz")
    stop = False

    async def worker(i: int, conn: Conn) -> None:
        k = i
        while not stop:
            data, expected = requests[k % len(requests)]
            k += 1
            t0 = time.perf_counter()
            try:
                status, body = await conn.request(data)
            except (OSError, ResponseError) as exc:
                phase.error(type(exc).__name__)
                conn = await connect(host, port)
                continue
            phase.latencies.append(time.perf_counter() - t0)
            if status != 200:
                phase.error(f"status {status}")
            elif body != expected:
                phase.error("body differs")

    async def prober() -> None:
        period = 1.0 / health_hz
        nxt = time.perf_counter()
        while not stop:
            t0 = time.perf_counter()
            try:
                status, body = await probe.request(health_req)
            except (OSError, ResponseError) as exc:
                phase.error(type(exc).__name__, health=True)
                return
            phase.health.append(time.perf_counter() - t0)
            if status != 200:
                phase.error(f"status {status}", health=True)
            elif json.loads(body).get("status") != "ok":
                phase.error(f"healthz status {json.loads(body).get('status')}", health=True)
            nxt += period
            await asyncio.sleep(max(0.0, nxt - time.perf_counter()))

    cpu0 = own_cpu_seconds()
    scpu0 = process_cpu_seconds(server_pid) if server_pid else None
    t0 = time.perf_counter()
    tasks = [asyncio.ensure_future(worker(i, c)) for i, c in enumerate(conns)]
    health_task = asyncio.ensure_future(prober())
    await asyncio.sleep(duration)
    stop = True
    await asyncio.gather(*tasks, health_task)
    phase.seconds = time.perf_counter() - t0
    phase.generator_cpu = own_cpu_seconds() - cpu0
    scpu1 = process_cpu_seconds(server_pid) if server_pid else None
    if scpu0 is not None and scpu1 is not None:
        phase.server_cpu = scpu1 - scpu0
    for c in [*conns, probe]:
        if c.transport is not None:
            c.transport.close()


# -- the server

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def server(protocol: str, extra_args: list[str]) -> Iterator[tuple[str, int, int]]:
    with tempfile.TemporaryDirectory(prefix="flatcad-load-") as tmp:
        port = free_port()
        env = {**os.environ, "FLATCAD_CACHE_PATH": str(Path(tmp) / "cache.sqlite3")}
        log = open(Path(tmp) / "server.log", "wb")  # noqa: SIM115 - closed below
        cmd = [sys.executable, "-m", "uvicorn", "service.app:app", "--http", protocol, "--host", "127.0.0.1",
               "--port", str(port), *extra_args]
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 120
            while True:
                if proc.poll() is not None:
                    raise RuntimeError(f"server exited with {proc.returncode}:\n"
                                       + (Path(tmp) / "server.log").read_text()[-3000:])
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=5) as r:
                        if json.loads(r.read()).get("status") == "ok":
                            break
                except OSError:
                    pass
                if time.monotonic() > deadline:
                    raise RuntimeError("server did not become healthy in 120 s")
                time.sleep(0.2)
            yield "127.0.0.1", port, proc.pid
        finally:
            proc.terminate()
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            log.close()


def http(host: str, port: int, method: str, path: str, body: bytes | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(f"http://{host}:{port}{path}", data=body, method=method,
                                 headers={"content-type": "application/json"} if body is not None else {})
    try:
        with urllib.request.urlopen(req, timeout=300) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def warm(host: str, port: int) -> tuple[list[tuple[bytes, bytes]], list[tuple[bytes, bytes]]]:
    """Store the warm-up problems; (GET requests, POST requests), each with the answer expected."""
    gets, posts = [], []
    for doc in WARM_BODIES:
        raw = json.dumps(doc).encode()
        status, first = http(host, port, "POST", "/v1/qe", raw)
        if status != 200:
            raise RuntimeError(f"warm-up POST failed: {status} {first[:300]!r}")
        id = json.loads(first)["id"]
        status, again = http(host, port, "POST", "/v1/qe", raw)
        if status != 200 or json.loads(again)["cached"] is not True:
            raise RuntimeError(f"warm-up repeat was not cached: {status} {again[:300]!r}")
        status, stored = http(host, port, "GET", f"/v1/qe/{id}")
        if status != 200 or stored != again:
            raise RuntimeError("GET and the cached POST answer differ")
        gets.append((get_bytes(host, f"/v1/qe/{id}"), stored))
        posts.append((post_bytes(host, "/v1/qe", raw), again))
    # storing a new result is a commit, which empties the server's memory of cached answers: read each
    # answer once more after the last one, as a steady state of cached reads would have, and /healthz
    # once (its count is reused until the next commit)
    for (data, expected), doc in zip(gets, WARM_BODIES, strict=True):
        status, stored = http(host, port, "GET", data.split(b" ", 2)[1].decode())
        if status != 200 or stored != expected:
            raise RuntimeError(f"warm-up GET of {doc} changed")
    http(host, port, "GET", "/healthz")
    return gets, posts[:1]


def run(args: argparse.Namespace) -> dict[str, Any]:
    before = machine()
    phases: list[Phase] = []

    def go(host: str, port: int, pid: int | None) -> None:
        gets, posts = warm(host, port)
        for key, name, reqs in (("get", "GET /v1/qe/{id} (cached)", gets),
                                ("post", "POST /v1/qe (repeated body, cached)", posts)):
            if args.only and key != args.only:
                continue
            phase = Phase(name)
            asyncio.run(drive(host, port, phase, reqs, args.concurrency, args.duration, args.health_hz, pid))
            phases.append(phase)

    if args.url:
        u = urlsplit(args.url)
        go(u.hostname or "127.0.0.1", u.port or 80, None)
    else:
        with server(args.http, args.server_arg or []) as (host, port, pid):
            go(host, port, pid)
    return {"date": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()), "commit": commit(), "machine": before,
            "load_average_after": [round(x, 2) for x in os.getloadavg()], "server": server_impl(),
            "server_args": ["--http", args.http, *(args.server_arg or [])], "concurrency": args.concurrency,
            "duration_s": args.duration,
            "health_hz": args.health_hz, "phases": [p.report() for p in phases],
            "note": "the load generator (one asyncio process) and the server share the machine's "
                    f"{os.cpu_count()} logical CPUs: the generator's CPU time is CPU the server did not get"}


def print_report(rep: dict[str, Any]) -> None:
    m = rep["machine"]
    print(f"{rep['date']}  commit {rep['commit']}  {m['cpu_model']}, {m['logical_cpus']} logical CPUs, load average "
          f"{m['load_average']} before, {rep['load_average_after']} after; Python {m['python']}")
    print(f"server: uvicorn service.app:app {' '.join(rep['server_args'])} (uvloop {rep['server']['uvloop']}, "
          f"httptools {rep['server']['httptools']}); {rep['concurrency']} keep-alive connections, "
          f"{rep['duration_s']} s a phase, /healthz probed at {rep['health_hz']} Hz on its own connection")
    print(f"note: {rep['note']}")
    for p in rep["phases"]:
        lat, h = p["latency_ms"], p["healthz_ms"]
        print(f"\n{p['phase']}")
        print(f"  {p['requests']} requests in {p['seconds']} s: {p['requests_per_s']:.0f} requests/s; "
              f"latency p50 {lat['p50']} ms, p99 {lat['p99']} ms, max {lat['max']} ms; errors {p['errors'] or 0}")
        print(f"  /healthz: {p['healthz_probes']} probes, p50 {h['p50']} ms, p99 {h['p99']} ms, max {h['max']} ms; "
              f"errors {p['healthz_errors'] or 0}")
        print(f"  server CPU {p['server_cpu_s']} s ({p['server_cpu_ms_per_request']} ms a request); "
              f"generator CPU {p['generator_cpu_s']} s ({100 * p['generator_cpu_share']:.0f}% of one CPU)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="seconds of each phase (default 10)")
    ap.add_argument("--concurrency", type=int, default=64, help="keep-alive connections (default 64)")
    ap.add_argument("--health-hz", type=float, default=20.0, help="/healthz probes a second (default 20)")
    ap.add_argument("--url", help="drive this running server instead of starting one (e.g. http://127.0.0.1:8000)")
    ap.add_argument("--http", default="service.protocol:ProbeFirstProtocol",
                    help="uvicorn's --http (default: the README's service.protocol:ProbeFirstProtocol)")
    ap.add_argument("--server-arg", action="append",
                    help="extra uvicorn argument (repeat), e.g. --server-arg=--no-access-log")
    ap.add_argument("--only", choices=["get", "post"], help="run one phase only")
    ap.add_argument("--json", type=Path, help="also write the report here as JSON")
    args = ap.parse_args()
    try:
        import uvloop
    except ImportError:
        pass
    else:
        asyncio.set_event_loop_policy(uvloop.EventLoopPolicy())
    rep = run(args)
    rep["generator_loop"] = "uvloop" if "uvloop" in sys.modules else "asyncio"
    print_report(rep)
    if args.json:
        args.json.write_text(json.dumps(rep, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
