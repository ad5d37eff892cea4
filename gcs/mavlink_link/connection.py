"""MAVLink connections from a URL, one reader thread each, with per-system-id peer addressing.

A `udpin:` socket hears many vehicles on one port. pymavlink's own `mavudp` sends every
outgoing frame to every peer it has heard from (DESIGN §9 pitfall), so here UDP is a plain
socket: the peer address of each system id is remembered from its latest valid frame and
frames for that vehicle go to that address only. `tcp:` and serial devices have a single
peer and use pymavlink's transports for the byte stream. Frames are parsed by our own
codecs (one per peer, so interleaved datagrams of two vehicles never mix); bad bytes,
malformed frames and bad signatures are counted in `ConnectionStats`, never raised.
"""

from __future__ import annotations

import logging
import select
import socket
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

from gcs.mavlink_link.protocol import GCS_COMPONENT_ID, GCS_SYSTEM_ID, MAV, new_codec, pack, reset_parser

Address = tuple[str, int] | str
"""A UDP peer (host, port), or the device name of a single-peer stream (tcp, serial)."""
MessageHandler = Callable[[MAV.MAVLink_message, "Connection"], None]

MAX_DATAGRAM_BYTES = 65_535
RECEIVE_POLL_S = 0.2
"""Longest a reader thread blocks before checking for shutdown [s]."""
MAX_PEER_PARSERS = 256
"""Parsers kept for distinct UDP source addresses; the oldest is dropped beyond this (garbage senders)."""
_SOCKET_BUFFER_BYTES = 4 * 1024 * 1024

log = logging.getLogger(__name__)


@dataclass(slots=True)
class ConnectionStats:
    """Counters of one connection (read them any time; they only grow)."""

    datagrams: int = 0
    bytes_received: int = 0
    messages: int = 0
    bad_frames: int = 0
    """Frames or byte runs that failed to parse: bad prefix, length, CRC, signature, payload."""
    bad_bytes: int = 0
    truncated_frames: int = 0
    """Datagrams that ended inside a frame."""
    unknown_messages: int = 0
    """Well-formed frames of message ids outside the common dialect."""
    signature_rejections: int = 0
    messages_sent: int = 0
    send_errors: int = 0
    unaddressed_sends: int = 0
    """Frames for a system id whose address is not known yet (dropped)."""
    by_type: dict[str, int] = field(default_factory=dict)


def parse_url(url: str) -> tuple[str, str]:
    """Split a connection URL into (kind, rest): kind is udpin, udpout, tcp or serial.

    Accepted: `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcp:HOST:PORT` (also with `://`),
    `udp://:PORT` (MAVSDK style, = udpin), `serial:DEVICE[:BAUD]` or a bare `/dev/...` path.
    """
    text = url.strip()
    for kind in ("udpin", "udpout", "tcp", "serial", "udp"):
        for sep in ("://", ":"):
            if text.startswith(kind + sep):
                rest = text[len(kind) + len(sep) :]
                return ("udpin" if kind == "udp" else kind), rest
    if text.startswith(("/dev/", "COM")):
        return "serial", text
    raise ValueError(
        f"unsupported MAVLink URL {url!r}; use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or serial:DEV"
    )


def _host_port(rest: str, url: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"{url!r}: expected HOST:PORT")
    return (host or "0.0.0.0"), int(port)


class FrameDecoder:
    """Parses datagrams or stream chunks into messages with one codec per source address."""

    def __init__(self, stats: ConnectionStats, signing_key: bytes | None, *, datagrams: bool) -> None:
        self.stats = stats
        self._signing_key = signing_key
        self._datagrams = datagrams
        self._parsers: OrderedDict[Address, MAV.MAVLink] = OrderedDict()

    def decode(self, data: bytes, address: Address) -> list[MAV.MAVLink_message]:
        """Valid messages in `data` from `address`; everything else is counted."""
        parser = self._parsers.get(address)
        if parser is None:
            parser = new_codec(GCS_SYSTEM_ID, GCS_COMPONENT_ID, self._signing_key)
            self._parsers[address] = parser
            if len(self._parsers) > MAX_PEER_PARSERS:
                self._parsers.popitem(last=False)
        stats = self.stats
        stats.bytes_received += len(data)
        try:
            parsed = parser.parse_buffer(data) or []
        except Exception:
            parsed = []
            stats.bad_frames += 1
            stats.bad_bytes += reset_parser(parser)
        if self._datagrams and parser.buf_len() > 0:
            stats.truncated_frames += 1
            stats.bad_bytes += reset_parser(parser)
        good: list[MAV.MAVLink_message] = []
        for message in parsed:
            name = message.get_type()
            if name == "BAD_DATA":
                stats.bad_frames += 1
                stats.bad_bytes += len(message.get_msgbuf())
                if "signature" in str(getattr(message, "reason", "")).lower():
                    stats.signature_rejections += 1
            elif name == "UNKNOWN" or name.startswith("UNKNOWN"):
                stats.unknown_messages += 1
            else:
                stats.messages += 1
                stats.by_type[name] = stats.by_type.get(name, 0) + 1
                good.append(message)
        return good


class Connection:
    """One MAVLink connection (socket or stream) with a reader thread.

    Args:
        url: see `parse_url`.
        on_message: called in the reader thread with each valid message; it must be quick.
        signing_key: optional 32-byte MAVLink 2 signing secret.
        system_id, component_id: our address in outgoing frames.
        name: for logs and thread names.
    """

    def __init__(
        self,
        url: str,
        on_message: MessageHandler,
        *,
        signing_key: bytes | None = None,
        system_id: int = GCS_SYSTEM_ID,
        component_id: int = GCS_COMPONENT_ID,
        name: str | None = None,
    ) -> None:
        self.url = url
        self.kind, rest = parse_url(url)
        self.name = name or url
        self.stats = ConnectionStats()
        self._on_message = on_message
        self._codec = new_codec(system_id, component_id, signing_key)
        self._send_lock = threading.Lock()
        self._peers: dict[int, Address] = {}
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        self._socket: socket.socket | None = None
        self._stream = None
        self._default_peer: Address | None = None
        self._decoder = FrameDecoder(self.stats, signing_key, datagrams=self.kind in ("udpin", "udpout"))
        if self.kind in ("udpin", "udpout"):
            host, port = _host_port(rest, url)
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _SOCKET_BUFFER_BYTES)
            if self.kind == "udpin":
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((host, port))
            else:
                sock.bind(("0.0.0.0", 0))
                self._default_peer = (host, port)
            self._socket = sock
        else:
            from pymavlink import mavutil

            device = f"tcp:{rest}" if self.kind == "tcp" else rest
            baud = 57_600
            if self.kind == "serial" and ":" in rest and rest.rsplit(":", 1)[1].isdigit():
                device, baud_text = rest.rsplit(":", 1)
                baud = int(baud_text)
            self._stream = mavutil.mavlink_connection(device, baud=baud, autoreconnect=True)
            self._default_peer = device

    @property
    def local_port(self) -> int | None:
        """The bound UDP port (useful with port 0), None for streams."""
        return None if self._socket is None else int(self._socket.getsockname()[1])

    def peer_of(self, system_id: int) -> Address | None:
        """Where frames for `system_id` go: its last source address (or the fixed peer)."""
        return self._peers.get(system_id, self._default_peer)

    def system_ids(self) -> list[int]:
        return sorted(self._peers)

    def start(self) -> None:
        """Start the reader thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._read_loop, name=f"mavlink-rx {self.name}", daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._closed.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._socket is not None:
            self._socket.close()
        if self._stream is not None:
            self._stream.close()

    def send(self, message: MAV.MAVLink_message, system_id: int | None = None) -> bool:
        """Encode and send `message` to the vehicle `system_id`, or to every known peer when None.

        Returns False when there is nowhere to send it (no address yet) or the send failed.
        """
        with self._send_lock:
            buffer = pack(self._codec, message)
        if system_id is None:
            targets = set(self._peers.values()) or ({self._default_peer} if self._default_peer else set())
        else:
            peer = self.peer_of(system_id)
            targets = {peer} if peer is not None else set()
        if not targets:
            self.stats.unaddressed_sends += 1
            return False
        ok = True
        for target in targets:
            ok = self.send_bytes(buffer, target) and ok
        return ok

    def send_bytes(self, data: bytes, target: Address) -> bool:
        """Send raw bytes (an encoded frame) to a peer."""
        try:
            if self._socket is not None:
                assert isinstance(target, tuple)
                self._socket.sendto(data, target)
            elif self._stream is not None:
                self._stream.write(data)
        except OSError:
            self.stats.send_errors += 1
            return False
        self.stats.messages_sent += 1
        return True

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            try:
                received = self._receive()
            except OSError:
                if self._closed.is_set():
                    return
                log.warning("%s: receive failed", self.name, exc_info=True)
                self._closed.wait(RECEIVE_POLL_S)
                continue
            if received is None:
                continue
            data, address = received
            self.stats.datagrams += 1
            for message in self._decoder.decode(data, address):
                system_id = message.get_srcSystem()
                if self._socket is not None and system_id != 0:
                    self._peers[system_id] = address
                elif self._default_peer is not None:
                    self._peers[system_id] = self._default_peer
                try:
                    self._on_message(message, self)
                except Exception:
                    log.exception("%s: message handler failed on %s", self.name, message.get_type())

    def _receive(self) -> tuple[bytes, Address] | None:
        if self._socket is not None:
            ready, _, _ = select.select([self._socket], [], [], RECEIVE_POLL_S)
            if not ready:
                return None
            data, address = self._socket.recvfrom(MAX_DATAGRAM_BYTES)
            return data, (str(address[0]), int(address[1]))
        assert self._stream is not None
        fd = getattr(self._stream, "fd", None)
        if fd is not None:
            select.select([fd], [], [], RECEIVE_POLL_S)
        else:
            self._closed.wait(0.005)
        data = self._stream.recv(MAX_DATAGRAM_BYTES)
        if not data:
            return None
        return bytes(data), str(self._default_peer)
