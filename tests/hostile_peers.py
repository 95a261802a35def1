"""Shared by the sweep and scheduler tests: a time limit (a hang fails the test instead of
holding it), and throwaway servers on 127.0.0.1 that are not Dask schedulers."""

from __future__ import annotations

import contextlib
import signal
import socket
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise TimeoutError in the main thread after ``seconds``."""

    def alarm(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def server(kind: str, payload: bytes = b"") -> Iterator[str]:
    """A server on 127.0.0.1 that ``kind``: "silent" (accepts, says nothing), "http" (answers a
    request with HTTP), "http-first" (sends an HTTP response at once), "send" (sends
    ``payload``, then waits), "close" (closes each connection at once); its address
    ``tcp://127.0.0.1:PORT``. Its threads are named ``test-server``."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    connections: list[socket.socket] = []

    def answer(conn: socket.socket) -> None:
        with contextlib.suppress(OSError):
            if kind == "http":
                conn.recv(65536)
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
            elif kind == "http-first":
                conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nok")
            elif kind == "send":
                conn.sendall(payload)
            elif kind == "close":
                conn.close()

    def serve() -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            connections.append(conn)
            threading.Thread(target=answer, args=(conn,), daemon=True, name="test-server").start()

    thread = threading.Thread(target=serve, daemon=True, name="test-server")
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        with contextlib.suppress(OSError):
            listener.shutdown(socket.SHUT_RDWR)  # wakes the accept() (close alone does not)
        listener.close()
        for conn in connections:
            conn.close()
        thread.join(2.0)


def closed_port() -> str:
    """The address of a port on 127.0.0.1 that nothing listens on (connections are refused)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()
    return f"tcp://127.0.0.1:{port}"
