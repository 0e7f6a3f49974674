"""Connection strings in pymavlink's forms, and the MAVSDK URLs derived from them."""

from __future__ import annotations

import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from gcs_planner.errors import InputError

Kind = Literal["udpout", "udpin", "tcp", "serial"]
_HOSTPORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})$")

FORMS = "udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD"


@dataclass(frozen=True)
class Connection:
    """Where a vehicle is. ``udpout`` reaches a vehicle that listens; ``udpin`` waits for one that sends.

    Attributes
    ----------
    kind : {"udpout", "udpin", "tcp", "serial"}
        The transport.
    host : str
        Host name or address (network kinds).
    port : int
        Port (network kinds).
    device : str
        Serial device (``serial``).
    baud : int
        Serial line rate (bit/s; ``serial``).
    """

    kind: Kind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def pymavlink_url(self) -> str:
        if self.kind == "serial":
            return self.device
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def mavsdk_url(self) -> str:
        if self.kind == "serial":
            return f"serial://{self.device}:{self.baud}"
        if self.kind == "tcp":
            return f"tcpout://{self.host}:{self.port}"
        return f"{self.kind}://{self.host}:{self.port}"

    def __str__(self) -> str:
        return f"serial:{self.device}:{self.baud}" if self.kind == "serial" else self.pymavlink_url


def parse_connection(text: str) -> Connection:
    """Parse ``udpout:HOST:PORT`` and the other forms; InputError names what is wrong.

    Parameters
    ----------
    text : str
        ``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``udp:HOST:PORT`` (listen), ``tcp:HOST:PORT`` or
        ``serial:DEVICE:BAUD``.

    Returns
    -------
    Connection
        The parsed connection (``udp`` becomes ``udpin``).
    """
    raw = text.strip()
    kind, sep, rest = raw.partition(":")
    if not sep or kind not in ("udpout", "udpin", "udp", "tcp", "serial"):
        raise InputError(f"connection {text!r} is not one of {FORMS}")
    if kind == "serial":
        device, sep, baud = rest.rpartition(":")
        if not sep or not device or not baud.isdigit() or int(baud) <= 0:
            raise InputError(f"connection {text!r}: serial needs DEVICE:BAUD, e.g. serial:/dev/ttyUSB0:57600")
        return Connection("serial", device=device, baud=int(baud))
    m = _HOSTPORT.match(rest)
    if not m:
        raise InputError(f"connection {text!r}: expected {kind}:HOST:PORT")
    port = int(m["port"])
    if not 0 < port < 65536:
        raise InputError(f"connection {text!r}: port {port} is not in 1..65535")
    # pymavlink's bare "udp:" means listen; say so explicitly
    resolved: Kind = "udpin" if kind == "udp" else kind  # type: ignore[assignment]
    return Connection(resolved, host=m["host"].strip("[]"), port=port)


def read_signing_key(path: str | Path, *, follow_symlinks: bool = True) -> bytes:
    """A MAVLink 2 signing key: a regular file holding 32 raw bytes or 64 hex digits (and a newline).

    Read with a bound: the file's size is checked before anything is read, so ``/dev/zero`` or a
    huge file is refused at once instead of being read into memory.

    Parameters
    ----------
    path : str or Path
        The key file.
    follow_symlinks : bool
        Whether a symbolic link is followed (else refused).

    Returns
    -------
    bytes
        The 32-byte key.
    """
    flags = os.O_RDONLY | os.O_CLOEXEC | os.O_NONBLOCK | (0 if follow_symlinks else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputError(f"cannot read signing key {str(path)!r}: {exc.strerror}") from exc
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"signing key {str(path)!r} is not a regular file")
        if st.st_size not in (32, 64, 65, 66):  # raw, or hex with an optional LF / CRLF
            raise InputError(f"signing key {str(path)!r} must hold 32 raw bytes or 64 hex digits, it holds {st.st_size} bytes")
        data = os.read(fd, 67)
    except OSError as exc:
        raise InputError(f"cannot read signing key {str(path)!r}: {exc.strerror}") from exc
    finally:
        os.close(fd)
    text = data.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    if len(data) == 32:
        return data
    raise InputError(f"signing key {str(path)!r} must hold 32 raw bytes or 64 hex digits, it holds {len(data)} bytes")
