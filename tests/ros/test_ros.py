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


FJT = "control_msgs/action/FollowJointTrajectory"


def service_key(name, ty):
    return f"0/servoease/follow_joint_trajectory/_action/{name}/{rostypes.dds_name(ty)}/{TYPES.hash_rihs01(ty)}"


def call(node, name, ty, request_ty, msg, timeout=10.0, seq=[0]):
    """A service call as rmw_zenoh's client makes it: a get on the
    service's key with the request's CDR and an attachment."""
    seq[0] += 1
    att = struct.pack("<qq", seq[0], time.time_ns()) + bytes([16]) + bytes(range(16, 32))
    payload = bytes(TYPES.serialize_cdr(msg, request_ty))
    replies = list(node.session.get(service_key(name, ty), payload=payload, attachment=att, timeout=timeout))
    ok = [r.ok for r in replies if r.ok is not None]
    assert len(ok) == 1, replies
    rseq, _, rgid = attachment(bytes(ok[0].attachment.to_bytes()))
    assert (rseq, rgid) == (seq[0], bytes(range(16, 32))), "the reply carries the request's sequence and GID"
    return TYPES.deserialize_cdr(bytes(ok[0].payload.to_bytes()), ty + "_Response" if not ty.endswith("CancelGoal") else ty + "_Response")


def goal(joints, points, goal_tolerance=(), path_tolerance=(), goal_time=0.0):
    T = TYPES.types
    traj = TYPES.deserialize_cdr(trajectory(joints, points), "trajectory_msgs/msg/JointTrajectory")
    multi = T["trajectory_msgs/msg/MultiDOFJointTrajectory"](header=traj.header, joint_names=[], points=[])
    tol = [T["control_msgs/msg/JointTolerance"](name=n, position=p, velocity=0.0, acceleration=0.0) for n, p in goal_tolerance]
    path = [T["control_msgs/msg/JointTolerance"](name=n, position=p, velocity=0.0, acceleration=0.0) for n, p in path_tolerance]
    dur = T["builtin_interfaces/msg/Duration"](sec=int(goal_time), nanosec=int(round((goal_time % 1) * 1e9)))
    return T[FJT + "_Goal"](trajectory=traj, multi_dof_trajectory=multi, path_tolerance=path, component_path_tolerance=[],
                            goal_tolerance=tol, component_goal_tolerance=[], goal_time_tolerance=dur)


def uuid(k):
    return TYPES.types["unique_identifier_msgs/msg/UUID"](uuid=np.array([k] * 16, dtype=np.uint8))


def send_goal(node, gid_byte, g):
    req = TYPES.types[FJT + "_SendGoal_Request"](goal_id=uuid(gid_byte), goal=g)
    return call(node, "send_goal", FJT + "_SendGoal", FJT + "_SendGoal_Request", req)


def get_result(node, gid_byte):
    req = TYPES.types[FJT + "_GetResult_Request"](goal_id=uuid(gid_byte))
    return call(node, "get_result", FJT + "_GetResult", FJT + "_GetResult_Request", req, timeout=15.0)


def test_the_action_is_in_the_graph(node_factory):
    node = node_factory(ARM)
    tokens = [parse(t) for t in node.tokens()]
    base = "%servoease%follow_joint_trajectory%_action%"
    services = {t["topic"]: t for t in tokens if t["kind"] == "SS"}
    for name, ty in (("send_goal", FJT + "_SendGoal"), ("cancel_goal", "action_msgs/srv/CancelGoal"), ("get_result", FJT + "_GetResult")):
        t = services[base + name]
        assert (t["type"], t["hash"]) == (rostypes.dds_name(ty), TYPES.hash_rihs01(ty))
    pubs = {t["topic"]: t for t in tokens if t["kind"] == "MP"}
    assert pubs[base + "feedback"]["hash"] == TYPES.hash_rihs01(FJT + "_FeedbackMessage")
    assert pubs[base + "status"]["hash"] == TYPES.hash_rihs01("action_msgs/msg/GoalStatusArray")
    assert pubs[base + "status"]["qos"] == ":1:,1:,:,:,,", "transient local, depth 1"


def test_a_goal_is_followed_with_feedback_and_succeeds(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    fb = []
    fkey = f"0/servoease/follow_joint_trajectory/_action/feedback/{rostypes.dds_name(FJT + '_FeedbackMessage')}/{TYPES.hash_rihs01(FJT + '_FeedbackMessage')}"
    sub = node.session.declare_subscriber(fkey, lambda s: fb.append(TYPES.deserialize_cdr(bytes(s.payload.to_bytes()), FJT + "_FeedbackMessage")))
    g = goal(["shoulder_pan", "shoulder_lift"], [(0.8, [0.4, -0.2], [0.0, 0.0])], goal_tolerance=[("shoulder_pan", 0.01)])
    assert send_goal(node, 1, g).accepted
    res = get_result(node, 1)
    sub.undeclare()
    assert (res.status, res.result.error_code) == (4, 0), res
    assert len(fb) >= 10
    assert all(list(f.feedback.joint_names) == ["shoulder_pan", "shoulder_lift"] for f in fb)
    last = fb[-1].feedback
    assert abs(last.actual.positions[0] - 0.4) < 0.05
    assert np.allclose(np.array(last.desired.positions) - np.array(last.actual.positions), last.error.positions)
    # The servo got there, in its own units.
    rows = [r for r in node.rows() if r["command"] == "goal_position" and r["id"] == "1"]
    deg = -120 + (float(rows[-1]["value"]) - 683) * 240 / (3413 - 683)
    assert deg == pytest.approx(math.degrees(0.4), abs=0.2)


def test_a_cancel_brings_the_joints_to_rest_and_the_result_says_canceled(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    assert send_goal(node, 2, goal(["wrist_roll"], [(3.0, [3.0], [0.0])])).accepted
    time.sleep(0.6)
    info = TYPES.types["action_msgs/msg/GoalInfo"](goal_id=uuid(2), stamp=TYPES.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0))
    req = TYPES.types["action_msgs/srv/CancelGoal_Request"](goal_info=info)
    resp = call(node, "cancel_goal", "action_msgs/srv/CancelGoal", "action_msgs/srv/CancelGoal_Request", req)
    assert resp.return_code == 0 and len(resp.goals_canceling) == 1
    res = get_result(node, 2)
    assert res.status == 5, res
    time.sleep(0.3)
    states = collect(node, states_key(), 0.3)
    m = TYPES.deserialize_cdr(states[-1][1], "sensor_msgs/msg/JointState")
    assert abs(m.velocity[2]) < 1e-9, "at rest"
    assert 0.05 < m.position[2] < 2.9, "stopped on the way"
    rows = [r for r in node.rows() if r["command"] == "goal_position" and r["id"] == "3"]
    rad = -3.14159 + np.array([float(r["value"]) for r in rows]) * 2 * 3.14159 / 4095
    q = 2 * 3.14159 / 4095
    assert np.max(np.abs(np.diff(rad))) * 100 <= 3.0 + 100 * q + 1e-9


def test_a_goal_naming_unknown_joints_ends_with_the_results_error(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    assert send_goal(node, 3, goal(["elbow"], [(1.0, [0.1])])).accepted
    res = get_result(node, 3)
    assert (res.status, res.result.error_code) == (6, -2)
    assert 'unknown joint "elbow"' in res.result.error_string
    assert send_goal(node, 4, goal(["shoulder_pan"], [(1.0, [float("nan")])])).accepted
    res = get_result(node, 4)
    assert (res.status, res.result.error_code) == (6, -1) and "finite" in res.result.error_string


def test_a_path_tolerance_left_aborts_with_its_code_and_the_joint_rests(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    # 1 rad of wrist_roll in 0.2 s, linear: 5 rad/s asked of a 3 rad/s
    # axis, which falls behind at once; a path tolerance of 0.05 rad.
    g = goal(["wrist_roll"], [(0.2, [1.0])], path_tolerance=[("wrist_roll", 0.05)])
    assert send_goal(node, 5, g).accepted
    res = get_result(node, 5)
    assert (res.status, res.result.error_code) == (6, -4), res
    assert '"wrist_roll"' in res.result.error_string and "path tolerance" in res.result.error_string
    time.sleep(0.5)
    m = TYPES.deserialize_cdr(collect(node, states_key(), 0.2)[-1][1], "sensor_msgs/msg/JointState")
    assert abs(m.velocity[2]) < 1e-9 and m.position[2] < 0.9, "stopped short, at rest"


def test_a_zenoh_config_file_is_the_sessions(tmp_path, node_factory):
    # rmw_zenoh's ZENOH_SESSION_CONFIG_URI form: a JSON5 session config;
    # here it says where to listen, and the node opens nothing else.
    from conftest import free_port
    port = free_port()
    cfg = tmp_path / "session.json5"
    cfg.write_text('{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:%d"] }, scouting: { multicast: { enabled: false } } }' % port)
    # (The factory connects to the node on that port, and fails without.)
    node = node_factory(ARM, "--zenoh-config", str(cfg), port=port)
    assert any("/NN/" in n for n in node.tokens())


def listening_ports(pid):
    """TCP ports process `pid` listens on: its sockets' inodes against
    /proc/net/tcp{,6} rows in state LISTEN (0A)."""
    import os
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for row in list(f)[1:]:
                cols = row.split()
                if cols[3] == "0A" and cols[9] in inodes:
                    ports.add(int(cols[1].rsplit(":", 1)[1], 16))
    return ports


def test_the_node_listens_on_no_port_unless_told(tmp_path):
    # The test listens; the node only connects to it.
    from conftest import free_port, servoease_bin
    import subprocess
    port = free_port()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", f'["tcp/127.0.0.1:{port}"]')
    conf.insert_json5("connect/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    s = zenoh.open(conf)
    proc = subprocess.Popen([str(servoease_bin()), "ros", str(ARM), "--sim", "--connect", f"tcp/127.0.0.1:{port}"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline, names = time.monotonic() + 15, []
        while time.monotonic() < deadline and not names:
            names = [str(r.ok.key_expr) for r in s.liveliness().get("@ros2_lv/**", timeout=1.0) if r.ok]
        assert any("/NN/" in n for n in names), "the node connected"
        assert listening_ports(proc.pid) == set()
    finally:
        proc.send_signal(2)
        proc.wait(20)
        s.close()


def test_listen_opens_the_port_it_names(node_factory):
    # The other side of the test above: the check sees a listening node.
    node = node_factory(ARM)
    assert listening_ports(node.proc.pid) == {node.port}


def test_a_goal_tolerance_not_met_in_time_aborts_with_its_code(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    # 2 rad in 0.3 s asks 6.7 rad/s of a 3 rad/s axis: at the end it is
    # far off, and 0.05 s of goal_time_tolerance cannot make up for it.
    g = goal(["wrist_roll"], [(0.3, [2.0])], goal_tolerance=[("wrist_roll", 0.01)], goal_time=0.05)
    assert send_goal(node, 6, g).accepted
    res = get_result(node, 6)
    assert (res.status, res.result.error_code) == (6, -5), res
    assert "goal tolerance" in res.result.error_string


def test_a_new_goal_replaces_the_one_playing(node_factory):
    node = node_factory(ARM)
    time.sleep(0.3)
    assert send_goal(node, 7, goal(["shoulder_pan"], [(3.0, [1.0], [0.0])])).accepted
    time.sleep(0.3)
    assert send_goal(node, 8, goal(["shoulder_pan"], [(0.8, [-0.2], [0.0])])).accepted
    old, new = get_result(node, 7), get_result(node, 8)
    assert old.status == 6 and "replaced by a new goal" in old.result.error_string
    assert (new.status, new.result.error_code) == (4, 0)
    m = TYPES.deserialize_cdr(collect(node, states_key(), 0.2)[-1][1], "sensor_msgs/msg/JointState")
    assert m.position[0] == pytest.approx(-0.2, abs=0.01)
