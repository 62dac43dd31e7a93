"""viser's websocket protocol, spoken without a browser.

:func:`decode_frame` reads one server-to-client frame (a zstd-compressed msgpack header
and raw buffers), :func:`goal_move_message` encodes the message the page sends when its
gizmo is dragged, and :class:`ProtocolClient` is a client that connects as the page's
worker does but draws nothing (it measures the server alone). Used with
:mod:`rtla.view.headless` by the browser test and ``benchmarks/bench_view.py``.
"""

from __future__ import annotations

import contextlib
import time
from typing import Any

import numpy as np


def decode_frame(payload: bytes) -> list[dict[str, Any]]:
    """The messages of one server-to-client websocket frame of viser."""
    import msgspec
    import zstandard

    size = int.from_bytes(payload[:8], "little")
    compressed = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16 : 16 + compressed], size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def goal_move_message(position: Any, name: str = "/goal") -> bytes:
    """The bytes viser's page sends when its gizmo ``name`` is dragged to ``position``."""
    import msgspec

    x, y, z = (float(v) for v in np.asarray(position, dtype=float).reshape(3))
    return msgspec.msgpack.encode(
        {
            "type": "TransformControlsUpdateMessage",
            "name": name,
            "wxyz": (1.0, 0.0, 0.0, 0.0),
            "position": (x, y, z),
            "owner": "",
        }
    )


def node_positions(messages: list[dict[str, Any]]) -> dict[str, tuple[float, ...]]:
    """The last position sent for each scene node in ``messages``."""
    return {
        m["name"]: tuple(m["position"]) for m in messages if m.get("type") == "SetPositionMessage"
    }


class ProtocolClient:
    """A viewer client without a browser: viser's websocket protocol, spoken directly.

    It connects as the page's worker does (same subprotocol), receives every frame in
    a background thread with its arrival time (``time.perf_counter()``), and sends
    goal moves. It draws nothing, so it measures the server alone.

    Parameters
    ----------
    url
        The viewer's page (``http://HOST:PORT/``).
    """

    def __init__(self, url: str) -> None:
        import threading

        import viser
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        address = url.replace("http://", "ws://", 1)
        self._socket = connect(
            address,
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            max_size=None,
        )
        self.received: list[tuple[float, bytes]] = []
        self._thread = threading.Thread(target=self._receive, daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        with contextlib.suppress(Exception):
            while True:
                payload = self._socket.recv()
                if isinstance(payload, bytes):
                    self.received.append((time.perf_counter(), payload))

    def send(self, payload: bytes) -> tuple[float, int]:
        """Send ``payload``; (``perf_counter`` time, mark of the frames received so far)."""
        mark = len(self.received)
        sent = time.perf_counter()
        self._socket.send(payload)
        return sent, mark

    def received_since(self, mark: int) -> list[tuple[float, list]]:
        """Arrival times (s) and decoded messages of the frames after ``mark``."""
        return [(t, decode_frame(payload)) for t, payload in self.received[mark:]]

    def close(self) -> None:
        """Close the connection."""
        with contextlib.suppress(Exception):
            self._socket.close()
        self._thread.join(timeout=5.0)


__all__ = ["ProtocolClient", "decode_frame", "goal_move_message", "node_positions"]
