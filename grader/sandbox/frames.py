"""Reading the child's messages off the pipe: whole frames only, each within a deadline and a size limit, so
that a child that begins a message and never finishes it cannot hold the grader."""

from __future__ import annotations

import os
import time


class Frames:
    """The child's messages, read off its end of the pipe with a deadline (multiprocessing's framing: a 4-byte
    big-endian length, or -1 and an 8-byte one, then the bytes), never more than ``limit`` bytes each.

    Connection.recv_bytes would block for as long as the child takes to finish a message it has begun."""

    HEADER = 4

    def __init__(self, descriptor: int, limit: int):
        self.descriptor = descriptor
        self.limit = limit
        self.buffer = bytearray()

    def _complete(self) -> bytes | None:
        if len(self.buffer) < 4:
            return None
        size, header = int.from_bytes(self.buffer[:4], "big", signed=True), 4
        if size == -1:
            if len(self.buffer) < 12:
                return None
            size, header = int.from_bytes(self.buffer[4:12], "big"), 12
        if size < 0 or size > self.limit:
            raise ValueError(f"a message of {size} bytes")
        if len(self.buffer) < header + size:
            return None
        frame = bytes(self.buffer[header:header + size])
        del self.buffer[:header + size]
        return frame

    def next(self, timeout: float) -> bytes | None:
        """The next whole message, None when none is complete within ``timeout`` s; EOFError when the child's end
        is closed; ValueError for a message larger than the limit."""
        import select

        end = time.monotonic() + timeout
        while True:
            frame = self._complete()
            if frame is not None:
                return frame
            left = end - time.monotonic()
            if left <= 0:
                return None
            readable, _, _ = select.select([self.descriptor], [], [], left)
            if not readable:
                return None
            chunk = os.read(self.descriptor, 1 << 20)
            if not chunk:
                raise EOFError
            self.buffer += chunk


class PolledFrames:
    """The same as Frames where a pipe cannot be waited for with select (Windows' named pipes): through the
    connection's own poll and recv_bytes."""

    def __init__(self, connection, limit: int):
        self.connection = connection
        self.limit = limit

    def next(self, timeout: float) -> bytes | None:
        if not self.connection.poll(timeout):
            return None
        return self.connection.recv_bytes(maxlength=self.limit)


def frames_of(connection, limit: int = 64 * 1024 * 1024):
    return Frames(connection.fileno(), limit) if os.name == "posix" else PolledFrames(connection, limit)
