"""MCAP logs: the file reads back with the MCAP reader, channel by channel, with the run's values."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pinadapt.cli import main
from pinadapt.errors import ShapeError
from pinadapt.viz.mcap_log import CHANNELS, JOINT_STATE_MSGDEF, METADATA_NAME, write_mcap

NAMES = ["shoulder", "elbow"]


def _arrays(n: int = 50) -> dict[str, np.ndarray]:
    t = np.arange(n) * 1e-3
    q = np.c_[np.sin(3 * t), 0.5 * np.cos(2 * t)]
    return {"t": t, "q": q, "qdot": 2 * q + 0.1, "q_ref": 0.9 * q, "tau": 10 * q - 1.0}


def _decoded(path, topics=None) -> list:
    """(channel topic, log time [ns], decoded message) of every message, in log-time order."""
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(c.topic, m.log_time, msg) for _, c, m, msg in reader.iter_decoded_messages(topics=topics)]


def _summary(path) -> tuple[dict[str, int], dict[str, str], dict[str, str]]:
    """Messages per channel, schema name per channel, and the pinadapt metadata record."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        counts = {c.topic: summary.statistics.channel_message_counts[c.id] for c in summary.channels.values()}
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        encodings = {c.message_encoding for c in summary.channels.values()}
        assert encodings == {"cdr"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    return counts, schemas, meta[METADATA_NAME]


def test_write_mcap_reads_back_channel_by_channel(tmp_path):
    a = _arrays()
    path = write_mcap(tmp_path / "run.mcap", **a, joint_names=NAMES, metadata={"rate_hz": 1000.0, "robot": "two_link"})
    counts, schemas, meta = _summary(path)
    assert counts == dict.fromkeys(CHANNELS, 50)
    assert set(schemas.values()) == {"sensor_msgs/msg/JointState"}
    assert meta["robot"] == "two_link" and json.loads(meta["rate_hz"]) == 1000.0
    assert json.loads(meta["joint_names"]) == NAMES
    by_topic: dict[str, list] = {c: [] for c in CHANNELS}
    for topic, log_time, msg in _decoded(path):
        by_topic[topic].append((log_time, msg))
    k = 17
    log_time, js = by_topic["/joint_states"][k]
    assert log_time == 17_000_000 and js.header.stamp.nanosec == 17_000_000
    assert list(js.name) == NAMES
    np.testing.assert_array_equal(js.position, a["q"][k])
    np.testing.assert_array_equal(js.velocity, a["qdot"][k])
    np.testing.assert_array_equal(js.effort, a["tau"][k])
    np.testing.assert_array_equal(by_topic["/reference"][k][1].position, a["q_ref"][k])
    np.testing.assert_allclose(by_topic["/tracking_error"][k][1].position, a["q"][k] - a["q_ref"][k], rtol=0)
    np.testing.assert_array_equal(by_topic["/joint_torque"][k][1].effort, a["tau"][k])
    assert not list(tmp_path.glob("*.part"))


def test_the_messages_are_the_bytes_the_ros2_encoder_writes(tmp_path):
    # mcap-ros2-support's encoder (from the message definition) as the reference, incl. the empty arrays' alignment
    from mcap_ros2.writer import Writer as Ros2Writer

    a = _arrays(3)
    path = write_mcap(tmp_path / "run.mcap", **a, joint_names=NAMES)
    with open(path, "rb") as fh:
        ours = [(c.topic, m.data) for _, c, m in make_reader(fh).iter_messages()]
    ref = tmp_path / "ref.mcap"
    with open(ref, "wb") as fh:
        writer = Ros2Writer(fh)
        schema = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_MSGDEF)
        for i, t in enumerate(a["t"]):
            ns = round(t * 1e9)
            stamp = {"sec": ns // 10**9, "nanosec": ns % 10**9}
            e = (a["q"][i] - a["q_ref"][i]).tolist()
            q, qd, tau, qr = a["q"][i].tolist(), a["qdot"][i].tolist(), a["tau"][i].tolist(), a["q_ref"][i].tolist()
            for topic, pos, vel, eff in (
                ("/joint_states", q, qd, tau),
                ("/reference", qr, [], []),
                ("/tracking_error", e, [], []),
                ("/joint_torque", [], [], tau),
            ):
                msg = {"header": {"stamp": stamp, "frame_id": ""}, "name": NAMES, "position": pos, "velocity": vel}
                writer.write_message(topic, schema, {**msg, "effort": eff}, log_time=ns, sequence=i)
        writer.finish()
    with open(ref, "rb") as fh:
        theirs = [(c.topic, m.data) for _, c, m in make_reader(fh).iter_messages()]
    assert len(ours) == 12 and ours == theirs


def test_write_mcap_refuses_a_shape_that_does_not_match_the_names(tmp_path):
    a = _arrays()
    with pytest.raises(ShapeError, match="q"):
        write_mcap(tmp_path / "run.mcap", **a, joint_names=["only_one"])
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_run_mcap_writes_the_run(tmp_path, capsys):
    out, log = tmp_path / "out", tmp_path / "logs" / "run.mcap"
    assert main(["run", "--t-final", "0.2", "--no-figures", "--out", str(out), "--mcap", str(log)]) in (0, 1)
    capsys.readouterr()
    ts = np.load(out / "timeseries.npz")
    n = len(ts["t"])
    counts, _, meta = _summary(log)
    assert counts == dict.fromkeys(CHANNELS, n) and n > 100
    assert meta["robot"] == "two_link" and json.loads(meta["params"])["simulation"]["rate_hz"] == 1000
    _, log_time, last = _decoded(log, topics=["/joint_states"])[-1]
    np.testing.assert_array_equal(last.position, ts["q"][-1])
    np.testing.assert_array_equal(last.effort, ts["u"][-1])
    assert log_time == round(ts["t"][-1] * 1e9)


def test_run_refuses_an_mcap_path_that_is_a_directory_before_the_run(tmp_path, capsys):
    assert main(["run", "--mcap", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "--mcap file" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # failed before the design and the run
