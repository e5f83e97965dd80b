"""A class of browsers on one ``mcdwa serve`` port, as websocket clients.

Each client speaks viser's wire protocol (the page's own: subprotocol ``viser-v<version>``,
msgpack messages, zstd-compressed windows followed by raw binary buffers), reports a
camera as the page does, receives and decodes every message, and clicks the panel's
buttons by their labels. Each one opens its own sandbox and plays it at speed 1; the
benchmark then reports per-sandbox cycles/s, the bytes/s each client receives, and the
server process's RSS and CPU. Headless Chromium with software WebGL is far too heavy to
run 30 of on 2 cores; these clients cost the server what a browser costs it (every
message is sent and must be read).

Run: ``python benchmarks/classroom_load.py [--clients 30] [--seconds 20]
[--playing N]`` (starts ``mcdwa serve`` on free ports; ``--url ws://host:port`` to load
a running one instead, without RSS/CPU).
Targets (issue 23, 2 cores): 30 sandboxes playing, each >= 5 cycles/s; 10 playing,
each >= 9; server RSS <= 2.5 GB.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import msgspec
import viser
import websockets
import zstandard
from viser import _messages

REPO = Path(__file__).resolve().parents[1]


def _encode(message: Any) -> bytes:
    return msgspec.msgpack.encode(message.as_serializable_dict())


def decode_window(data: bytes) -> list[dict[str, Any]]:
    """The messages of one websocket frame (binary buffers left out)."""
    inner_size = int.from_bytes(data[:8], "little")
    compressed_size = int.from_bytes(data[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(data[16:16 + compressed_size],
                                                     max_output_size=inner_size)
    return list(msgspec.msgpack.decode(inner)["messages"])


class ViserClient:
    """One browser tab, without the browser: connects, keeps the GUI elements it is sent
    (uuid -> message dict), answers localStorage reads from its own storage, counts bytes.

    Use from a thread: :meth:`start` runs the connection on its own event loop.
    """

    def __init__(self, url: str, storage: dict[str, str] | None = None) -> None:
        self.url = url
        self.storage = storage if storage is not None else {}
        self.gui: dict[str, dict[str, Any]] = {}
        self.bytes = 0
        self.messages = 0
        self.connected = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._socket: Any = None
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)

    def start(self) -> ViserClient:
        self._thread.start()
        asyncio.run_coroutine_threadsafe(self._run(), self._loop)
        if not self.connected.wait(15):
            raise TimeoutError(f"no websocket connection to {self.url}")
        return self

    async def _run(self) -> None:
        async with websockets.connect(self.url, subprotocols=[f"viser-v{viser.__version__}"],
                                      max_size=None, compression=None) as socket_:
            self._socket = socket_
            await socket_.send(_encode(_messages.ViewerCameraMessage(
                wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, -9.0, 9.0), fov=1.0, near=0.01,
                far=1000.0, image_height=800, image_width=1280, look_at=(0.0, 0.0, 0.0),
                up_direction=(0.0, 0.0, 1.0))))
            self.connected.set()
            try:
                async for data in socket_:
                    self.bytes += len(data)
                    for message in decode_window(data):
                        self.messages += 1
                        await self._handle(message)
            except websockets.exceptions.ConnectionClosed:
                pass
            finally:
                self._closed.set()

    async def _handle(self, message: dict[str, Any]) -> None:
        kind = message.get("type", "")
        if kind.startswith("Gui") and "uuid" in message and "props" in message:
            self.gui[message["uuid"]] = message
        elif kind == "GuiUpdateMessage" and message["uuid"] in self.gui:
            element = self.gui[message["uuid"]]
            for key, value in message["updates"].items():
                (element["props"] if key in element["props"] else element)[key] = value
        elif kind == "GuiRemoveMessage":
            self._remove(message["uuid"])
        elif kind == "LocalStorageGetItemRequestMessage":
            await self._socket.send(_encode(_messages.LocalStorageGetItemResponseMessage(
                value=self.storage.get(message["key"]), error=None,
                request_uuid=message["request_uuid"])))
        elif kind == "LocalStorageSetItemMessage":
            self.storage[message["key"]] = message["value"]
        elif kind == "LocalStorageRemoveItemMessage":
            self.storage.pop(message["key"], None)

    def _remove(self, uuid: str) -> None:
        """Forget an element and everything inside it (folders, tabs)."""
        removed, grew = {uuid}, True
        while grew:
            grew = False
            for key, element in list(self.gui.items()):
                inside = key in removed or element.get("container_uuid") in removed
                if inside:
                    tabs = set(element["props"].get("_tab_container_ids", ()))
                    if key not in removed or not tabs <= removed:
                        removed |= {key, *tabs}
                        grew = True
        for key in removed:
            self.gui.pop(key, None)

    def find(self, label: str) -> str | None:
        """uuid of the visible GUI element labelled ``label`` (None if not there)."""
        for uuid, element in list(self.gui.items()):
            props = element["props"]
            if props.get("label") == label and props.get("visible", True):
                return uuid
        return None

    def text(self) -> str:
        """All markdown / html content of the panel, one element a line."""
        return "\n".join(content(e) for e in list(self.gui.values()))

    def wait_for(self, predicate: Any, timeout: float = 15.0) -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"{self.url}: condition not met in {timeout} s")

    def send(self, message: Any) -> None:
        asyncio.run_coroutine_threadsafe(self._socket.send(_encode(message)),
                                         self._loop).result(5)

    def click(self, label: str, timeout: float = 15.0) -> None:
        uuid = self.wait_for(lambda: self.find(label), timeout)
        self.send(_messages.GuiUpdateMessage(uuid=uuid, updates={"value": True}))

    def set_value(self, label: str, value: Any, timeout: float = 15.0) -> None:
        uuid = self.wait_for(lambda: self.find(label), timeout)
        self.send(_messages.GuiUpdateMessage(uuid=uuid, updates={"value": value}))

    def close(self) -> None:
        """Close the tab (again: nothing)."""
        if not self._thread.is_alive():
            return
        if self._socket is not None and not self._closed.is_set():
            asyncio.run_coroutine_threadsafe(self._socket.close(), self._loop).result(5)
            self._closed.wait(5)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)


def content(element: dict[str, Any]) -> str:
    """The text of a markdown or html element ("" for others)."""
    props = element["props"]
    return str(props.get("_markdown", props.get("content", "")))


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def thread_cpu(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of each thread of a process, by native thread id."""
    ticks, out = os.sysconf("SC_CLK_TCK"), {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended
            continue
        out[int(tid)] = (int(fields[11]) + int(fields[12])) / ticks
    return out


def thread_names(pid: int, py_spy: str) -> dict[int, str]:
    """Native thread id -> Python thread name (``py-spy dump``), numbered suffixes cut
    (``mcdwa-draw``, ``ThreadPoolExecutor-0``; viser's event loop is ``Thread-1 (<lambda>)``)."""
    dump = subprocess.run([py_spy, "dump", "-p", str(pid)], capture_output=True, text=True,
                          timeout=60).stdout
    return {int(m.group(1)): re.sub(r"_\d+$", "", m.group(2))
            for m in re.finditer(r'Thread (\d+) \([^)]*\): "([^"]*)"', dump)}


def process_stats(pid: int) -> tuple[float, float]:
    """(RSS in MB, CPU seconds user + system) of a process, from /proc."""
    with open(f"/proc/{pid}/status") as status:
        rss = next(int(line.split()[1]) for line in status if line.startswith("VmRSS"))
    return rss / 1024.0, sum(cpu_split(pid)[:2])


def cpu_split(pid: int) -> tuple[float, float, int]:
    """(user, system) CPU seconds and minor page faults of a process, from /proc."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return int(fields[11]) / ticks, int(fields[12]) / ticks, int(fields[7])


STEP = re.compile(r"step (\d+)")


def sandbox_step(client: ViserClient) -> int | None:
    """The step number of the client's status line."""
    for element in list(client.gui.values()):
        text = content(element)
        if text.startswith("t = ") and (match := STEP.search(text)):
            return int(match.group(1))
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=30)
    parser.add_argument("--playing", type=int, default=None,
                        help="how many of them play (default all)")
    parser.add_argument("--seconds", type=float, default=20.0, help="measured play time")
    parser.add_argument("--url", default=None, help="ws://host:port of a running serve")
    parser.add_argument("--profile", default=None, metavar="FILE",
                        help="py-spy the server over the measured seconds into FILE (raw "
                             "folded stacks of the thread holding the GIL, per thread; "
                             "$PY_SPY names the binary)")
    args = parser.parse_args()
    playing = args.clients if args.playing is None else args.playing
    process = None
    if args.url is None:
        viewer_port, api_port = free_port(), free_port()
        process = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--viewer-port", str(viewer_port),
             "--api-port", str(api_port), "--max-sandboxes", str(max(40, args.clients))],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            # SIGINT stops it (Ctrl-C), even when this script runs as a background job
            # (whose shell ignores SIGINT, and a child inherits that)
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        url = f"ws://127.0.0.1:{viewer_port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", viewer_port), timeout=1).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        rss0, _ = process_stats(process.pid)
    else:
        url = args.url
    clients: list[ViserClient] = []
    try:
        for _ in range(args.clients):
            clients.append(ViserClient(url).start())
        # setup, not measured: the sandboxes open one after another (under load, a few
        # seconds each), so the wait grows with the class
        setup = 60.0 + 5.0 * args.clients
        for client in clients:
            client.click("open my own sandbox", timeout=setup)
        for client in clients:
            client.wait_for(lambda c=client: c.find("close my sandbox"), setup)
        for client in clients[:playing]:
            client.click("Play", timeout=setup)
        time.sleep(3.0)  # every sandbox under way
        steps0 = [sandbox_step(c) or 0 for c in clients]
        bytes0 = [c.bytes for c in clients]
        cpu0 = process_stats(process.pid)[1] if process else 0.0
        split0 = cpu_split(process.pid) if process else (0.0, 0.0, 0)
        own0 = time.process_time()
        began = time.monotonic()
        spy, names, threads0 = None, {}, {}
        if args.profile and process is not None:
            py_spy = os.environ.get("PY_SPY", "py-spy")
            names = thread_names(process.pid, py_spy)
            threads0 = thread_cpu(process.pid)
            spy = subprocess.Popen(
                [py_spy, "record", "-p", str(process.pid), "-f", "raw", "-r", "100",
                 "--threads", "--gil", "-d", str(max(1, int(args.seconds) - 1)),
                 "-o", args.profile], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(args.seconds)
        elapsed = time.monotonic() - began
        own = time.process_time() - own0
        by_thread: dict[str, float] = {}
        if threads0:
            for tid, seconds in thread_cpu(process.pid).items():
                name = names.get(tid, "(no Python name)")
                by_thread[name] = by_thread.get(name, 0.0) + seconds - threads0.get(tid, 0.0)
        steps = [(sandbox_step(c) or 0) - s for c, s in zip(clients, steps0, strict=True)]
        received = [c.bytes - b for c, b in zip(clients, bytes0, strict=True)]
        rss, cpu1 = process_stats(process.pid) if process else (float("nan"), 0.0)
        split1 = cpu_split(process.pid) if process else (0.0, 0.0, 0)
        if spy is not None:
            spy.wait(timeout=60)
    finally:
        for client in clients:
            client.close()
        if process is not None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=20)
    rates = sorted(s / elapsed for s in steps[:playing])
    # the status line is redrawn, not stepped: it lags the simulation by at most one frame
    print(f"{args.clients} clients, {playing} playing at speed 1, {elapsed:.1f} s measured")
    if rates:
        print(f"cycles/s per playing sandbox (from its status line): min {rates[0]:.2f}, "
              f"median {rates[len(rates) // 2]:.2f}, max {rates[-1]:.2f}")
    rates_kb = sorted(r / elapsed / 1024 for r in received)
    print(f"received per client: min {rates_kb[0]:.0f} KB/s, median "
          f"{rates_kb[len(rates_kb) // 2]:.0f} KB/s, max {rates_kb[-1]:.0f} KB/s; total "
          f"{sum(received) / elapsed / 2**20:.1f} MB/s")
    if process is not None:
        print(f"server RSS {rss0:.0f} MB at start, {rss:.0f} MB with {args.clients} "
              f"sandboxes; server CPU {100 * (cpu1 - cpu0) / elapsed:.0f} % of one core "
              f"(user {100 * (split1[0] - split0[0]) / elapsed:.0f} %, system "
              f"{100 * (split1[1] - split0[1]) / elapsed:.0f} %; "
              f"{(split1[2] - split0[2]) / elapsed / 1000:.0f}k minor page faults/s)")
        cycles = sum(steps[:playing])
        if cycles:  # robust to the machine's load: CPU time, not wall time, per cycle
            print(f"server CPU per sandbox cycle {1000 * (cpu1 - cpu0) / cycles:.1f} ms "
                  f"({cycles} cycles)")
    if by_thread:
        print("server CPU by thread (% of one core): " + ", ".join(
            f"{name} {100 * seconds / elapsed:.0f}" for name, seconds in
            sorted(by_thread.items(), key=lambda item: -item[1]) if seconds > 0))
    print(f"these clients' CPU {100 * own / elapsed:.0f} % of one core (one process, "
          f"{len(clients)} websocket clients)")
    print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
