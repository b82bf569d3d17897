"""servoease as a ROS 2 node, checked from the wire: rmw_zenoh's tokens,
CDR that rosbags reads, attachments, and trajectories followed by the
simulated servos within their limits."""

import math
import struct
import time

import numpy as np
import pytest
import zenoh
from conftest import ROOT, TYPES, rostypes

ARM = ROOT / "examples" / "ros" / "arm.toml"
JOINTS = ["shoulder_pan", "shoulder_lift", "wrist_roll"]
# Axis units per radian, as the file's `unit`s say.
PER_RAD = {"shoulder_pan": 180 / math.pi, "shoulder_lift": 180 / math.pi, "wrist_roll": 1.0}


def test_the_type_hashes_are_computed_as_rmw_zenoh_documents_them():
    # rmw_zenoh's design document: std_msgs/String and AddTwoInts' keys.
    assert TYPES.hash_rihs01("std_msgs/msg/String") == "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    assert TYPES.hash_rihs01("example_interfaces/srv/AddTwoInts") == "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


def parse(token):
    """A token in rmw_zenoh's format: admin space, domain, zid, node id,
    entity id, kind, enclave, namespace, node, [topic, type, hash, qos]."""
    parts = token.split("/")
    assert parts[0] == "@ros2_lv" and len(parts) in (9, 13), token
    out = dict(zip(["admin", "domain", "zid", "nid", "eid", "kind", "enclave", "ns", "name", "topic", "type", "hash", "qos"], parts))
    return out


def test_the_liveliness_tokens_say_what_the_node_is(node_factory):
    node = node_factory(ARM, "--name", "arm", "--namespace", "/lab", "--domain", "3")
    tokens = [parse(t) for t in node.tokens()]
    kinds = {t["kind"]: t for t in tokens}
    assert set(kinds) >= {"NN", "MP", "MS"}, tokens
    for t in tokens:
        assert (t["domain"], t["enclave"], t["ns"], t["name"]) == ("3", "%", "%lab", "arm")
        assert len({x["zid"] for x in tokens}) == 1
    pub = [t for t in tokens if t["kind"] == "MP" and t["topic"] == "%joint_states"]
    assert pub and pub[0]["type"] == rostypes.dds_name("sensor_msgs/msg/JointState")
    assert pub[0]["hash"] == TYPES.hash_rihs01("sensor_msgs/msg/JointState")
    sub = [t for t in tokens if t["kind"] == "MS"]
    assert sub[0]["topic"] == "%lab%arm%joint_trajectory"
    assert sub[0]["type"] == rostypes.dds_name("trajectory_msgs/msg/JointTrajectory")
    assert sub[0]["hash"] == TYPES.hash_rihs01("trajectory_msgs/msg/JointTrajectory")
    assert all(t["qos"] == "::,10:,:,:,," for t in (pub[0], sub[0]))


def states_key(domain=0):
    ty = "sensor_msgs/msg/JointState"
    return f"{domain}/joint_states/{rostypes.dds_name(ty)}/{TYPES.hash_rihs01(ty)}"


def collect(node, key, seconds):
    got = []

    def on(sample):
        att = sample.attachment.to_bytes() if sample.attachment is not None else b""
        got.append((time.time(), bytes(sample.payload.to_bytes()), bytes(att)))

    sub = node.session.declare_subscriber(key, on)
    time.sleep(seconds)
    sub.undeclare()
    return got


def attachment(raw):
    """rmw_zenoh's attachment: i64 sequence, i64 source timestamp (ns),
    then the GID as Zenoh's serializer writes a sequence (length 16)."""
    assert len(raw) == 33 and raw[16] == 16, raw.hex()
    seq, ts = struct.unpack("<qq", raw[:16])
    return seq, ts, raw[17:]


def test_joint_states_decode_as_jointstate_with_the_files_axes(node_factory):
    node = node_factory(ARM)
    got = collect(node, states_key(), 1.0)
    assert len(got) >= 10
    seqs, gids = [], set()
    for arrived, payload, att in got:
        msg = TYPES.deserialize_cdr(payload, "sensor_msgs/msg/JointState")
        assert list(msg.name) == JOINTS
        assert len(msg.position) == 3 and len(msg.velocity) == 3
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        assert abs(stamp - arrived) < 2.0
        seq, ts, gid = attachment(att)
        assert abs(ts * 1e-9 - arrived) < 2.0
        seqs.append(seq)
        gids.add(gid)
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "one sequence, no gaps"
    assert len(gids) == 1


def trajectory(joints, points):
    """A JointTrajectory as rosbags builds it: points (t, positions[,
    velocities])."""
    T = TYPES.types
    pts = []
    for p in points:
        t, pos = p[0], p[1]
        vel = p[2] if len(p) > 2 else []
        pts.append(T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array(pos, dtype=np.float64),
            velocities=np.array(vel, dtype=np.float64),
            accelerations=np.array([], dtype=np.float64),
            effort=np.array([], dtype=np.float64),
            time_from_start=T["builtin_interfaces/msg/Duration"](sec=int(t), nanosec=int(round((t % 1) * 1e9))),
        ))
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="")
    msg = T["trajectory_msgs/msg/JointTrajectory"](header=header, joint_names=list(joints), points=pts)
    return TYPES.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory")


def trajectory_key(node_path="servoease/joint_trajectory"):
    ty = "trajectory_msgs/msg/JointTrajectory"
    return f"0/{node_path}/{rostypes.dds_name(ty)}/{TYPES.hash_rihs01(ty)}"


def send(node, payload, seq=1):
    gid = bytes(range(16))
    att = struct.pack("<qq", seq, time.time_ns()) + bytes([16]) + gid
    node.session.put(trajectory_key(), bytes(payload), attachment=att)


def test_a_trajectory_is_followed_within_the_limits_passing_each_point_near_its_time(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    # With velocities: cubic segments, as MoveIt's trajectories are
    # played; from rest to rest in 1 s each, within the axes' limits
    # (wrist_roll: 1.5 rad/s and 6 rad/s² at most, of 3 and 12).
    points = [(1.0, [0.5, 1.0], [0.0, 0.0]), (2.0, [-0.3, 0.0], [0.0, 0.0])]
    states = []

    def on(sample):
        m = TYPES.deserialize_cdr(bytes(sample.payload.to_bytes()), "sensor_msgs/msg/JointState")
        states.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, list(m.position)))

    sub = node.session.declare_subscriber(states_key(), on)
    sent_at = time.time()
    send(node, trajectory(["shoulder_pan", "wrist_roll"], points))
    time.sleep(3.0)
    sub.undeclare()
    for t, want, *_ in points:
        # Each joint comes within 0.01 rad of the point between 0.2 s
        # before its time and 0.15 s after it (the tracker follows the
        # trajectory some 40-60 ms behind).
        due = sent_at + t
        for k, j in ((0, 0), (1, 2)):
            at = [s[0] for s in states if due - 0.2 <= s[0] <= due + 0.15 and abs(s[1][j] - want[k]) < 0.01]
            assert at, (t, JOINTS[j], [(round(s[0] - sent_at, 3), round(s[1][j], 4)) for s in states if abs(s[0] - due) < 0.3])
    # The simulated servo of shoulder_pan (deg, 683..3413 over -120..120):
    # its goals within its velocity limit, 180°/s, at 100 Hz.
    rows = [r for r in node.rows() if r["command"] == "goal_position" and r["id"] == "1"]
    ticks = np.array([float(r["value"]) for r in rows])
    deg = -120 + (ticks - 683) * 240 / (3413 - 683)
    q = 240 / (3413 - 683)
    assert np.max(np.abs(np.diff(deg))) <= 180 / 100 + q + 1e-9
    assert deg[-1] == pytest.approx(math.degrees(-0.3), abs=q)


def test_bad_messages_are_dropped_counted_and_said(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    node.session.put(trajectory_key(), b"\x00\x01\x00\x00\xff")
    send(node, trajectory(["elbow"], [(1.0, [0.1])]))
    send(node, trajectory(["shoulder_pan"], [(1.0, [float("nan")])]))
    send(node, trajectory(["shoulder_pan"], [(1.0, [0.1]), (0.5, [0.2])]))
    time.sleep(0.5)
    assert len(collect(node, states_key(), 0.3)) > 0, "still publishing"
    code = node.stop()
    err = node.stderr()
    assert "is not a JointTrajectory" in err
    assert 'unknown joint "elbow"' in err and "shoulder_pan, shoulder_lift, wrist_roll" in err
    assert "not a finite number" in err
    assert "times must increase" in err
    assert "4 messages dropped" in err, err
    assert code == 130


def test_a_trajectory_too_fast_for_the_limits_is_slowed_to_them(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    # Positions only (linear segments): 2 rad of wrist_roll in 0.2 s asks
    # 10 rad/s of an axis limited to 3 rad/s and 12 rad/s².
    send(node, trajectory(["wrist_roll"], [(0.2, [2.0])]))
    time.sleep(2.0)
    rows = [r for r in node.rows() if r["command"] == "goal_position" and r["id"] == "3"]
    rad = -3.14159 + np.array([float(r["value"]) for r in rows]) * 2 * 3.14159 / 4095
    q = 2 * 3.14159 / 4095
    v = np.diff(rad) * 100
    assert np.max(np.abs(v)) <= 3.0 + q * 100 + 1e-9
    assert np.max(np.abs(np.diff(v)) * 100) <= 12.0 + 2 * q * 1e4 + 1e-9
    assert rad[-1] == pytest.approx(2.0, abs=q)
