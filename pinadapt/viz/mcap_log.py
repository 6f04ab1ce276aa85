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

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pinadapt._atomic import atomic_file, json_text
from pinadapt.errors import NonFiniteError, PinadaptTypeError, ShapeError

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
    from mcap_ros2.writer import Writer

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
    with atomic_file(dest, "wb") as fh:
        writer = Writer(fh)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        info = {"joint_names": json_text(names, indent=None), "units": "t s, position rad, velocity rad/s, effort N*m"}
        for key, value in (metadata or {}).items():
            info[str(key)] = value if isinstance(value, str) else json_text(value, indent=None)
        writer.add_metadata(METADATA_NAME, info)
        for i in range(n):
            ns = int(stamps[i])
            header = {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": ""}
            q_i, qd_i, tau_i = series["q"][i].tolist(), series["qdot"][i].tolist(), series["tau"][i].tolist()
            messages = (
                {"position": q_i, "velocity": qd_i, "effort": tau_i},
                {"position": series["q_ref"][i].tolist(), "velocity": [], "effort": []},
                {"position": error[i].tolist(), "velocity": [], "effort": []},
                {"position": [], "velocity": [], "effort": tau_i},
            )
            for topic, fields in zip(CHANNELS, messages, strict=True):
                msg = {"header": header, "name": names, **fields}
                writer.write_message(topic, schema, msg, log_time=ns, publish_time=ns, sequence=i)
        writer.finish()
    return dest


def _names(joint_names: Any) -> list[str]:
    if isinstance(joint_names, str) or not isinstance(joint_names, Sequence):
        raise PinadaptTypeError(f"joint_names: expected a sequence of strings, got {type(joint_names).__name__}")
    names = list(joint_names)
    if not all(isinstance(name, str) for name in names):
        raise PinadaptTypeError(f"joint_names: expected strings, got {names!r}")
    return names
