"""The UDP protocol of ``pinadapt robot-server`` (little-endian; full description in docs/realtime.md).

Every packet starts with an 8-byte header ``<2sBBI``: magic ``b"PA"``, protocol version
(:data:`VERSION`), packet type, sequence number (uint32). Arrays are float64, one entry per
joint (m joints), in the robot's joint order. Units: s, rad, rad/s, N·m.

=========  ==================  ==================================================================
type       direction           body after the header
=========  ==================  ==================================================================
HELLO      client -> server    m (uint16), flags (uint16; bit 0: q0 follows), q0 (m float64, rad)
WELCOME    server -> client    m (uint16), 0 (uint16), rate_hz, watchdog_s (float64), effort (m),
                               rate_limit (m) [N·m, N·m/s]
STATE      server -> client    t [s] (float64), q, q̇, τ applied (m each), torque_seq (uint32, the
                               last torque packet applied), late, refused, clipped, flags (uint32)
TORQUE     client -> server    state_seq (uint32, the STATE it answers), 0 (uint32), τ (m float64)
BYE        client -> server    empty: end the session (the server zeroes the torque)
REPORT     server -> client    UTF-8 JSON: the session's counters (answer to BYE)
ERROR      server -> client    UTF-8 text: why a HELLO or a packet was refused
=========  ==================  ==================================================================

The STATE ``seq`` is the server's tick number k (t = k T). ``flags``: bit 0 the watchdog
has tripped (torque zeroed), bit 1 a session is active, bit 2 a reflex (a joint position or
velocity limit) stopped the arm. HELLO flags other than bit 0 are refused.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

MAGIC = b"PA"
VERSION = 1
HELLO, WELCOME, STATE, TORQUE, BYE, REPORT, ERROR = 1, 2, 3, 4, 5, 6, 7
NAMES = {HELLO: "HELLO", WELCOME: "WELCOME", STATE: "STATE", TORQUE: "TORQUE", BYE: "BYE", REPORT: "REPORT"}
NAMES[ERROR] = "ERROR"

HEADER = struct.Struct("<2sBBI")
_M_FLAGS = struct.Struct("<HH")
_WELCOME_FIXED = struct.Struct("<HHdd")
_STATE_TAIL = struct.Struct("<IIIII")
_TORQUE_FIXED = struct.Struct("<II")

#: STATE flags.
FLAG_WATCHDOG, FLAG_SESSION, FLAG_REFLEX = 1, 2, 4
#: HELLO flags: q0 follows.
HELLO_Q0 = 1
#: The packet types a client sends (any other type sent to the server is malformed).
CLIENT_TYPES = frozenset({HELLO, TORQUE, BYE})
#: Largest datagram either side sends or reads [bytes].
MAX_PACKET = 65507


class ProtocolError(ValueError):
    """A datagram that is not a packet of this protocol (wrong magic, version, type or length)."""


@dataclass(frozen=True)
class State:
    """A STATE packet: the robot's measurement at tick ``seq``.

    Attributes: seq (tick k), t [s], q [rad], qdot [rad/s], tau [N·m] (applied over the last tick),
    torque_seq (last torque packet applied), late (ticks whose torque did not answer the previous
    state), refused (non-finite torque packets), clipped (ticks with a limited torque), flags.
    """

    seq: int
    t: float
    q: FloatArray
    qdot: FloatArray
    tau: FloatArray
    torque_seq: int
    late: int
    refused: int
    clipped: int
    flags: int


@dataclass(frozen=True)
class Welcome:
    """A WELCOME packet: the server's rate [Hz], watchdog [s], effort [N·m] and rate limits [N·m/s]."""

    m: int
    rate_hz: float
    watchdog_s: float
    effort: FloatArray
    rate_limit: FloatArray


def header(kind: int, seq: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, kind, seq & 0xFFFFFFFF)


def parse_header(data: bytes) -> tuple[int, int]:
    """(type, seq) of a datagram; :class:`ProtocolError` if it is not one of this protocol."""
    if len(data) < HEADER.size:
        raise ProtocolError(f"packet of {len(data)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, kind, seq = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}, expected {VERSION}")
    if kind not in NAMES:
        raise ProtocolError(f"packet type {kind}, expected one of {sorted(NAMES)}")
    return kind, seq


def _floats(data: bytes, offset: int, n: int) -> FloatArray:
    return np.frombuffer(data, dtype="<f8", count=n, offset=offset).astype(np.float64)  # a writable copy


def _expect(data: bytes, size: int, what: str) -> None:
    if len(data) != size:
        raise ProtocolError(f"{what} packet of {len(data)} bytes, expected {size}")


def hello(seq: int, m: int, q0: FloatArray | None = None) -> bytes:
    body = _M_FLAGS.pack(m, 0 if q0 is None else 1)
    return header(HELLO, seq) + body + (b"" if q0 is None else np.asarray(q0, "<f8").tobytes())


def _at_least(data: bytes, size: int, what: str) -> None:
    if len(data) < size:
        raise ProtocolError(f"{what} packet of {len(data)} bytes, shorter than its {size}-byte fixed part")


def parse_hello(data: bytes) -> tuple[int, FloatArray | None]:
    """(m, q0 or None); :class:`ProtocolError` for a short packet, a wrong length or unknown flag bits."""
    start = HEADER.size + _M_FLAGS.size
    _at_least(data, start, "HELLO")
    m, flags = _M_FLAGS.unpack_from(data, HEADER.size)
    if flags & ~HELLO_Q0:
        raise ProtocolError(f"HELLO flags {flags:#06x}: only bit 0 (q0 follows) is defined")
    _expect(data, start + (8 * m if flags & HELLO_Q0 else 0), "HELLO")
    return m, (_floats(data, start, m) if flags & HELLO_Q0 else None)


def welcome(seq: int, rate_hz: float, watchdog_s: float, effort: FloatArray, rate_limit: FloatArray) -> bytes:
    m = len(effort)
    fixed = _WELCOME_FIXED.pack(m, 0, rate_hz, watchdog_s)
    return header(WELCOME, seq) + fixed + np.asarray(effort, "<f8").tobytes() + np.asarray(rate_limit, "<f8").tobytes()


def parse_welcome(data: bytes) -> Welcome:
    start = HEADER.size + _WELCOME_FIXED.size
    _at_least(data, start, "WELCOME")
    m, _, rate, watchdog = _WELCOME_FIXED.unpack_from(data, HEADER.size)
    _expect(data, start + 16 * m, "WELCOME")
    return Welcome(m, rate, watchdog, _floats(data, start, m), _floats(data, start + 8 * m, m))


def state_size(m: int) -> int:
    return HEADER.size + 8 + 24 * m + _STATE_TAIL.size


def state(
    seq: int,
    t: float,
    q: FloatArray,
    qdot: FloatArray,
    tau: FloatArray,
    counters: tuple[int, int, int, int, int],
) -> bytes:
    """A STATE packet; counters = (torque_seq, late, refused, clipped, flags)."""
    arrays = np.concatenate([[t], q, qdot, tau]).astype("<f8").tobytes()
    return header(STATE, seq) + arrays + _STATE_TAIL.pack(*(c & 0xFFFFFFFF for c in counters))


def parse_state(data: bytes, m: int) -> State:
    _expect(data, state_size(m), "STATE")
    _, seq = HEADER.unpack_from(data)[2:]
    values = _floats(data, HEADER.size, 1 + 3 * m)
    tail = _STATE_TAIL.unpack_from(data, HEADER.size + 8 * (1 + 3 * m))
    q, qdot, tau = values[1 : 1 + m], values[1 + m : 1 + 2 * m], values[1 + 2 * m :]
    return State(seq, float(values[0]), q.copy(), qdot.copy(), tau.copy(), *tail)


def torque_size(m: int) -> int:
    return HEADER.size + _TORQUE_FIXED.size + 8 * m


def torque(seq: int, state_seq: int, tau: FloatArray) -> bytes:
    return header(TORQUE, seq) + _TORQUE_FIXED.pack(state_seq & 0xFFFFFFFF, 0) + np.asarray(tau, "<f8").tobytes()


def parse_torque(data: bytes, m: int) -> tuple[int, FloatArray]:
    """(state_seq, τ) of a TORQUE packet with m joints (τ may be non-finite: the server checks)."""
    _expect(data, torque_size(m), "TORQUE")
    (state_seq, _) = _TORQUE_FIXED.unpack_from(data, HEADER.size)
    return state_seq, _floats(data, HEADER.size + _TORQUE_FIXED.size, m)


def text(kind: int, seq: int, message: str) -> bytes:
    return header(kind, seq) + message.encode("utf-8")[: MAX_PACKET - HEADER.size]


def report(seq: int, values: dict[str, Any]) -> bytes:
    return text(REPORT, seq, json.dumps(values, default=str))


def parse_text(data: bytes) -> str:
    return data[HEADER.size :].decode("utf-8", errors="replace")
