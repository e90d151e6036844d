"""An MJPEG-over-HTTP reader that keeps each frame's exposure time from its part header.

``cv2.VideoCapture`` decodes an MJPEG stream but drops the multipart headers, and with them the
one fact latency compensation needs: when the frame was exposed. A camera that stamps its frames
with the robot controller's clock (the simulated controller's stream does: ``X-Cell-Time``, the
controller's ``timestamp`` of the state the frame shows) lets the client use each frame's true
age instead of an assumed latency. The JPEG itself is decoded by OpenCV (``cv2.imdecode``).

    reader = StampedMjpegReader("http://127.0.0.1:8765/stream.mjpg")
    ok, bgr, stamp = reader.read()  # stamp: controller time [s], NaN when the part has none
"""

from __future__ import annotations

import math
import socket
from urllib.parse import urlsplit

import numpy as np

from tendtree.skills.errors import SensorError

#: The part header that carries the exposure time on the controller's clock [s].
STAMP_HEADER = b"x-cell-time"
#: Longest header line and JPEG accepted (a stream that sends more is not a camera).
_MAX_LINE = 8192
_MAX_JPEG = 32 * 1024 * 1024


class StampedMjpegReader:
    """Reads ``multipart/x-mixed-replace`` JPEG parts from an HTTP URL.

    Args:
        url: ``http://host:port/path`` of the stream.
        timeout_s: socket time-out of the connection and of each read [s].

    Raises:
        SensorError: the stream cannot be opened or is not a multipart JPEG stream.
    """

    def __init__(self, url: str, timeout_s: float = 5.0) -> None:
        u = urlsplit(url)
        if u.scheme != "http" or not u.hostname:
            raise SensorError(f"a stamped MJPEG stream needs an http:// URL, got {url!r}")
        path = (u.path or "/") + (f"?{u.query}" if u.query else "")
        try:
            self._sock = socket.create_connection((u.hostname, u.port or 80), timeout_s)
            self._sock.sendall(f"GET {path} HTTP/1.0\r\nHost: {u.hostname}\r\n\r\n".encode())
            self._f = self._sock.makefile("rb")
            status = self._line()
            headers = self._headers()
        except OSError as e:
            raise SensorError(f"cannot open the camera stream {url!r}: {e}") from e
        if b" 200" not in status:
            self.close()
            raise SensorError(f"camera stream {url!r} answered {status.decode(errors='replace')!r}")
        ctype = headers.get(b"content-type", b"")
        if b"boundary=" not in ctype:
            self.close()
            raise SensorError(f"camera stream {url!r} is not multipart ({ctype.decode()!r})")
        self._boundary = b"--" + ctype.split(b"boundary=", 1)[1].strip().strip(b'"')

    def _line(self) -> bytes:
        line = self._f.readline(_MAX_LINE)
        if not line:
            raise ConnectionError("camera stream ended")
        return line.rstrip(b"\r\n")

    def _headers(self) -> dict[bytes, bytes]:
        out: dict[bytes, bytes] = {}
        while line := self._line():
            k, _, v = line.partition(b":")
            out[k.strip().lower()] = v.strip()
        return out

    def read(self) -> tuple[bool, np.ndarray | None, float]:
        """The next frame: (ok, BGR image (H, W, 3) uint8, exposure time [s] or NaN).

        ``ok`` is False when the stream ended, broke, or sent a part that is not a JPEG."""
        import cv2

        try:
            while self._line() != self._boundary:
                pass
            headers = self._headers()
            n = int(headers.get(b"content-length", b"-1"))
            if not 0 < n <= _MAX_JPEG:
                return False, None, math.nan
            data = self._f.read(n)
        except (OSError, ConnectionError, ValueError):
            return False, None, math.nan
        if len(data) != n:
            return False, None, math.nan
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            return False, None, math.nan
        try:
            stamp = float(headers.get(STAMP_HEADER, b"nan"))
        except ValueError:
            stamp = math.nan
        return True, img, stamp

    def close(self) -> None:
        """Close the stream (a ``read`` blocked in another thread returns not ok)."""
        try:
            self._sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._f.close()
        self._sock.close()
