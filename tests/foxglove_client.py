"""A minimal Foxglove WebSocket client for the tests (``websockets``, subprotocol
``foxglove.sdk.v1``), run in a background thread while the harness runs in the test's.

It speaks the Foxglove WebSocket protocol as the app does: reads ``serverInfo`` and
``advertise`` (JSON), subscribes to the advertised channels it wants (``subscribe``), and
collects the binary ``Message Data`` frames (opcode 1: uint32 subscription id, uint64 log time
[ns], payload) and ``Time`` frames (opcode 2: uint64 [ns]).  ``read=False`` makes a stalled
client: it subscribes to everything and then never reads again, so its TCP window and the
server's queue for it fill up.  Decoding uses rosbags with the advertised ``ros2msg`` schema
text only (what Foxglove has), never our own definitions.
"""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import threading
import time
from dataclasses import dataclass, field

import websockets
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

SUBPROTOCOL = "foxglove.sdk.v1"


def free_port() -> int:
    """A TCP port on 127.0.0.1 free right now (for the live view's server)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Received:
    topic: str
    log_time_ns: int
    payload: bytes


@dataclass
class LiveClient:
    """Connects (retrying until ``connect_timeout``), subscribes to ``topics`` (None: all)."""

    port: int
    topics: frozenset | None = None
    read: bool = True
    connect_timeout: float = 60.0
    server_info: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)  # channel id -> advertised channel
    messages: list = field(default_factory=list)
    times: list = field(default_factory=list)
    error: BaseException | None = None
    subprotocol: str | None = None

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._subscribed: dict[int, str] = {}  # subscription id -> topic
        self.connected = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> "LiveClient":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=30)

    def by_topic(self, topic: str) -> list[Received]:
        return [m for m in self.messages if m.topic == topic]

    # ------------------------------------------------------------------ protocol
    def _run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # noqa: BLE001 -- reported to the test
            self.error = exc

    async def _connect(self):
        """Connect, retrying until the server listens.  A stalled client gets a small TCP
        receive buffer, so that the kernel buffers little and the server's queue fills."""
        deadline = time.monotonic() + self.connect_timeout
        while True:
            sock = socket.socket()
            if not self.read:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
            try:
                sock.connect(("127.0.0.1", self.port))
                return await websockets.connect(f"ws://127.0.0.1:{self.port}", sock=sock,
                                                subprotocols=[SUBPROTOCOL], max_queue=1,
                                                max_size=None)
            except OSError:
                sock.close()
                if time.monotonic() > deadline or self._stop.is_set():
                    raise
                await asyncio.sleep(0.05)

    async def _main(self) -> None:
        ws = await self._connect()
        self.subprotocol = ws.subprotocol
        try:
            while not self._stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(frame, str):
                    await self._on_json(ws, json.loads(frame))
                else:
                    self._on_binary(frame)
                if not self.read and self._subscribed:
                    break
            while not self._stop.is_set():  # stalled: never read again
                await asyncio.sleep(0.1)
        finally:
            ws.transport.abort() if not self.read else await ws.close()

    async def _on_json(self, ws, msg: dict) -> None:
        if msg["op"] == "serverInfo":
            self.server_info = msg
            self.connected.set()
        elif msg["op"] == "advertise":
            subs = []
            for ch in msg["channels"]:
                self.channels[ch["id"]] = ch
                if self.topics is None or ch["topic"] in self.topics:
                    sub = len(self._subscribed) + 1
                    self._subscribed[sub] = ch["topic"]
                    subs.append({"id": sub, "channelId": ch["id"]})
            if subs:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def _on_binary(self, frame: bytes) -> None:
        if frame[0] == 1:
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            self.messages.append(Received(self._subscribed[sub], log_time, bytes(frame[13:])))
        elif frame[0] == 2:
            self.times.append(struct.unpack_from("<Q", frame, 1)[0])

    # ------------------------------------------------------------------ decoding
    def decoder(self, topic: str):
        """A function CDR bytes -> message, built from the advertised schema of ``topic``."""
        channel = next(c for c in self.channels.values() if c["topic"] == topic)
        store = get_typestore(Stores.EMPTY)
        store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
        return lambda data: store.deserialize_cdr(data, channel["schemaName"])
