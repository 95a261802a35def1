"""Dask scheduler addresses: their form, ``tcp://HOST:PORT``, and a probe that the peer at one
speaks Dask's protocol before a client connects to it.

Once its TCP connection is up, a ``dask.distributed`` client waits for the peer's handshake
without a time limit, and it reads the first 8 bytes the peer sends as the length of a
message: a peer that accepts and says nothing holds it for good, and an HTTP server's
``HTTP/1.1`` becomes a request for 3 EiB. A refused port is retried until the connect timeout
(10 s and more). :func:`probe_scheduler` therefore opens a plain socket first, with a deadline,
and reads the handshake that a Dask server sends as soon as it accepts a connection: an 8-byte
little-endian message length, then the message's frame count and frame lengths (8 bytes each)
and a msgpack map holding the peer's Python version and pickle protocol. It closes the socket
without answering (the scheduler notes a connection closed before its handshake, at info
level), and starts no thread: nothing is left waiting after an error. A peer that passes and
then stops answering (a Dask worker's address, say) is the client's to time out
(:func:`lugretool.executor.executor` closes that client).
"""

from __future__ import annotations

import ipaddress
import re
import socket
import struct
import time

from lugretool.errors import LugretoolError, UsageError

PREFIX = "tcp://"
#: the form an address must have, as the errors say it
FORM = "tcp://HOST:PORT (e.g. tcp://127.0.0.1:8786 or tcp://[::1]:8786)"
_LABEL = r"(?!-)[A-Za-z0-9-]{1,63}(?<!-)"
_HOSTNAME = re.compile(rf"{_LABEL}(?:\.{_LABEL})*\.?")
_PORT = re.compile(r"[0-9]{1,5}")
#: largest handshake a Dask server sends first [bytes]; a real one is about 60
_HANDSHAKE_LIMIT = 1 << 20
_MAX_FRAMES = 64


def shown(text: str, limit: int = 60) -> str:
    """``text`` quoted for a one-line message, its quoted form cut to about ``limit`` characters
    (an unprintable character is quoted as an escape of up to 10)."""
    quoted = repr(text)
    if len(quoted) <= limit + 2:
        return quoted
    cut = text[:limit]
    while len(repr(cut)) > limit + 2:
        cut = cut[:-1]
    return repr(cut) + f"... ({len(text)} characters)"


def parse_address(address: str) -> tuple[str, int]:
    """``(host, port)`` of a Dask scheduler address ``tcp://HOST:PORT``.

    HOST is a host name, an IPv4 address or an IPv6 address in brackets; PORT is 1..65535.

    Raises
    ------
    UsageError
        For any other text, saying what is wrong and the form expected.
    """
    if not address.startswith(PREFIX):
        raise UsageError(f"scheduler {shown(address)} must be serial, local or a Dask address tcp://HOST:PORT")
    rest = address[len(PREFIX) :]
    if not rest:
        raise UsageError(f"scheduler {shown(address)} needs a host and port, e.g. tcp://127.0.0.1:8786")

    def bad(reason: str) -> UsageError:
        return UsageError(f"scheduler {shown(address)} is not a Dask address {FORM}: {reason}")

    if rest.startswith("["):
        end = rest.find("]")
        if end < 0:
            raise bad("its IPv6 host has no closing ]")
        host, after = rest[1:end], rest[end + 1 :]
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise bad(f"{shown(host)} is not an IPv6 address") from None
    else:
        host, colon, port_text = rest.partition(":")
        if ":" in port_text:
            raise bad("an IPv6 host goes in brackets, e.g. tcp://[::1]:8786")
        if not host:
            raise bad("no host before the port")
        if len(host) > 253 or not _HOSTNAME.fullmatch(host):
            raise bad(f"{shown(host)} is not a host name or IP address")
        after = colon + port_text
    if not after:
        raise bad("no port")
    if not after.startswith(":"):
        raise bad(f"{shown(after)} after the host; expected :PORT")
    port_text = after[1:]
    if not _PORT.fullmatch(port_text) or not 1 <= int(port_text) <= 65535:
        raise bad(f"port {shown(port_text)} must be a number in 1..65535")
    return host, int(port_text)


def probe_scheduler(address: str, timeout: float) -> None:
    """Check within ``timeout`` [s] that a Dask server answers at ``address`` (module docstring).

    Raises
    ------
    UsageError
        If ``address`` is malformed (:func:`parse_address`).
    LugretoolError
        If nothing listens there, the connection or the handshake takes longer than
        ``timeout``, or the peer sends anything but a Dask handshake; the message names the
        address and what happened.
    """
    host, port = parse_address(address)
    deadline = time.monotonic() + timeout

    def fail(reason: str) -> LugretoolError:
        return LugretoolError(f"cannot reach the Dask scheduler at {address}: {reason}")

    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except TimeoutError:
        raise fail(f"no connection within {timeout:g} s") from None
    except socket.gaierror as err:
        raise fail(f"host {shown(host)} not found ({err.strerror or err})") from None
    except OSError as err:
        raise fail(err.strerror or str(err)) from None
    with sock:
        header = _receive(sock, 8, deadline, address, timeout)
        (total,) = struct.unpack("<Q", header)
        if not 16 <= total <= _HANDSHAKE_LIMIT:
            hint = " (an HTTP server)" if header.startswith(b"HTTP") else ""
            raise LugretoolError(
                f"{address} is not a Dask scheduler: it answered {header!r}{hint}, not a Dask handshake"
            )
        body = _receive(sock, total, deadline, address, timeout)
    (frames,) = struct.unpack_from("<Q", body)
    start = 8 * (frames + 1)
    sizes = struct.unpack_from(f"<{frames}Q", body, 8) if 1 <= frames <= _MAX_FRAMES and start <= total else ()
    if not sizes or start + sum(sizes) != total or not _is_handshake(body[start : start + sizes[0]]):
        raise LugretoolError(f"{address} is not a Dask scheduler: its first message is not a Dask handshake")


def _is_handshake(frame: bytes) -> bool:
    """Whether ``frame`` is a Dask handshake: a msgpack map that says the peer's Python version
    and pickle protocol."""
    import msgpack  # type: ignore[import-untyped]  # distributed's own message format

    if not frame or frame[0] not in _MSGPACK_MAPS:
        return False
    try:
        info = msgpack.loads(frame, raw=False, strict_map_key=False)
    except Exception:
        return False
    return isinstance(info, dict) and "python" in info and "pickle-protocol" in info


#: first bytes of a msgpack map (fixmap, map 16, map 32): a Dask handshake is one
_MSGPACK_MAPS = frozenset(range(0x80, 0x90)) | {0xDE, 0xDF}


def _receive(sock: socket.socket, size: int, deadline: float, address: str, timeout: float) -> bytes:
    """``size`` bytes from ``sock`` before ``deadline`` (``time.monotonic``)."""
    data = bytearray()
    while len(data) < size:
        left = deadline - time.monotonic()
        try:
            if left <= 0:
                raise TimeoutError
            sock.settimeout(left)
            chunk = sock.recv(min(size - len(data), 1 << 16))
        except TimeoutError:
            raise LugretoolError(
                f"{address} sent no Dask handshake within {timeout:g} s: it is not a Dask scheduler, "
                "or one too busy to answer"
            ) from None
        except OSError as err:
            raise LugretoolError(f"{address} closed the connection: {err.strerror or err}") from None
        if not chunk:
            raise LugretoolError(f"{address} closed the connection without a Dask handshake: not a Dask scheduler")
        data += chunk
    return bytes(data)
