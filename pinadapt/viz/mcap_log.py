"""A run as an MCAP file of ROS 2 messages, for Foxglove, PlotJuggler and ``ros2 bag``.

MCAP is rosbag2's default storage format; Foxglove and PlotJuggler open it
directly, without ROS installed. Every channel carries ROS 2
``sensor_msgs/msg/JointState`` messages in CDR encoding (profile ``ros2``,
schema encoding ``ros2msg``), one message per sample, with the joint names
in ``name`` so a plot picks a joint by name:

- ``/joint_states``: ``position`` = measured q [rad], ``velocity`` = measured q̇ [rad/s],
  ``effort`` = applied τ [N·m];
- ``/reference``: ``position`` = the desired q_d [rad];
- ``/tracking_error``: ``position`` = e = q - q_d [rad];
- ``/joint_torque``: ``effort`` = applied τ [N·m].

A message's log time, publish time and header stamp are the sample's time t
(nanoseconds from the start of the run, so the log begins at 0 s). The run's
settings go in one MCAP metadata record named ``pinadapt``.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pinadapt._atomic import atomic_file, json_text
from pinadapt.errors import NonFiniteError, PinadaptTypeError, ShapeError

FloatArray = NDArray[np.float64]

__all__ = ["CHANNELS", "JOINT_STATE_MSGDEF", "METADATA_NAME", "write_mcap"]

#: The channels :func:`write_mcap` writes, in order.
CHANNELS = ("/joint_states", "/reference", "/tracking_error", "/joint_torque")

#: The name of the MCAP metadata record holding the run's settings.
METADATA_NAME = "pinadapt"

_SEP = "=" * 80

#: ``sensor_msgs/msg/JointState`` with its dependencies, as ROS 2 writes it in a bag's schema (ros2msg).
JOINT_STATE_MSGDEF = f"""std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
{_SEP}
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
{_SEP}
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def write_mcap(
    path: str | Path,
    *,
    t: Any,
    q: Any,
    qdot: Any,
    q_ref: Any,
    tau: Any,
    joint_names: Sequence[str],
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write a run to ``path`` as MCAP (ROS 2 ``JointState`` messages on the four channels of :data:`CHANNELS`).

    Args:
        path: the file to write (its directory must exist); written to a
            temporary file beside it and renamed, so it appears complete or not at all.
        t: sample times, shape (n,) [s], non-decreasing and >= 0.
        q: measured joint angles, shape (n, m) [rad].
        qdot: measured joint velocities, shape (n, m) [rad/s].
        q_ref: desired joint angles q_d, shape (n, m) [rad].
        tau: applied joint torques, shape (n, m) [N·m].
        joint_names: the m joint names, in the columns' order.
        metadata: the run's settings; each value is stored as a string (JSON
            for anything that is not a string) in the metadata record ``pinadapt``.

    Returns:
        The path written.

    Raises:
        ShapeError: an array does not have the shape above.
        NonFiniteError: t holds NaN/inf, is negative or decreases.
        PinadaptTypeError: ``joint_names`` is not a sequence of m strings.
    """
    from mcap.writer import CompressionType, Writer

    names = _names(joint_names)
    m = len(names)
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1:
        raise ShapeError("t", tt.shape, (tt.size,))
    n = tt.shape[0]
    if not np.all(np.isfinite(tt)) or (n and tt[0] < 0) or np.any(np.diff(tt) < 0):
        raise NonFiniteError("t: expected finite, non-negative, non-decreasing times [s]")
    series = {}
    for key, value in (("q", q), ("qdot", qdot), ("q_ref", q_ref), ("tau", tau)):
        arr = np.asarray(value, dtype=float)
        if arr.shape != (n, m):
            raise ShapeError(key, arr.shape, (n, m))
        series[key] = arr
    error = series["q"] - series["q_ref"]
    stamps = np.round(tt * 1e9).astype(np.int64)
    dest = Path(path)
    sec, nanosec = stamps // 1_000_000_000, stamps % 1_000_000_000
    empty = np.zeros((n, 0))
    fields = (  # (position, velocity, effort) of each channel's messages
        (series["q"], series["qdot"], series["tau"]),
        (series["q_ref"], empty, empty),
        (error, empty, empty),
        (empty, empty, series["tau"]),
    )
    encoded = [_joint_states_cdr(names, sec, nanosec, arrays) for arrays in fields]
    info = {"joint_names": json_text(names, indent=None), "units": "t s, position rad, velocity rad/s, effort N*m"}
    for key, value in (metadata or {}).items():
        info[str(key)] = value if isinstance(value, str) else json_text(value, indent=None)
    with atomic_file(dest, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="pinadapt")
        schema = writer.register_schema("sensor_msgs/msg/JointState", "ros2msg", JOINT_STATE_MSGDEF.encode())
        channels = [writer.register_channel(topic, "cdr", schema) for topic in CHANNELS]
        writer.add_metadata(METADATA_NAME, info)
        for i in range(n):  # in log-time order, channel after channel at each sample
            ns = int(stamps[i])
            for channel, rows in zip(channels, encoded, strict=True):
                writer.add_message(channel, ns, rows[i].tobytes(), ns, sequence=i)
        writer.finish()
    return dest


def _joint_states_cdr(
    names: list[str], sec: NDArray[np.int64], nanosec: NDArray[np.int64], arrays: tuple[FloatArray, ...]
) -> NDArray[np.uint8]:
    """n ``sensor_msgs/msg/JointState`` messages in CDR (XCDR1, little-endian), one row of bytes each.

    Every message of a channel has the same layout (the same names, the same
    array lengths), so the bytes are one template with the stamps and the
    float64 arrays written into their columns. Alignment is relative to the
    body after the 4-byte encapsulation header; a float64 sequence aligns to 8
    only when it has elements (as Fast-CDR, which ROS 2 uses, writes it).
    """
    out = bytearray(b"\x00\x01\x00\x00")  # CDR_LE encapsulation, options 0

    def align(k: int) -> None:
        out.extend(b"\x00" * ((-(len(out) - 4)) % k))

    def put_string(text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        align(4)
        out.extend(struct.pack("<I", len(raw)))
        out.extend(raw)

    out.extend(b"\x00" * 8)  # header.stamp: sec (int32), nanosec (uint32), at body offset 0
    put_string("")  # header.frame_id
    align(4)
    out.extend(struct.pack("<I", len(names)))
    for name in names:
        put_string(name)
    columns = []
    for arr in arrays:
        align(4)
        out.extend(struct.pack("<I", arr.shape[1]))
        if arr.shape[1]:
            align(8)
            columns.append((len(out), arr))
            out.extend(b"\x00" * (8 * arr.shape[1]))
    n = sec.shape[0]
    rows = np.tile(np.frombuffer(bytes(out), dtype=np.uint8), (n, 1))
    rows[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    rows[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(n, 4)
    for offset, arr in columns:
        data = np.ascontiguousarray(arr, dtype="<f8").view(np.uint8)
        rows[:, offset : offset + data.shape[1]] = data
    return rows


def _names(joint_names: Any) -> list[str]:
    if isinstance(joint_names, str) or not isinstance(joint_names, Sequence):
        raise PinadaptTypeError(f"joint_names: expected a sequence of strings, got {type(joint_names).__name__}")
    names = list(joint_names)
    if not all(isinstance(name, str) for name in names):
        raise PinadaptTypeError(f"joint_names: expected strings, got {names!r}")
    return names
