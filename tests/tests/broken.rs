//! Broken motion files: exit code 2, a message naming file, line, key and
//! problem, and not a byte on the port.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    missing_docs
)]

mod common;
use common::*;

const GOOD_HEAD: &str = r#"rate_hz = 50
[controller]
protocol = "maestro"

[[axis]]
name = "pan"
channel = 0
min = -90.0
max = 90.0

[[axis]]
name = "tilt"
channel = 1
min = -45.0
max = 45.0
"#;

/// `(name, file text, text the message must contain, the text whose line
/// (its last occurrence) the message must name)`.
fn cases() -> Vec<(&'static str, String, &'static str, Option<&'static str>)> {
    let with_move = |m: &str| format!("{GOOD_HEAD}\n[[move]]\n{m}\n");
    vec![
        (
            "no rate",
            GOOD_HEAD.replace("rate_hz = 50\n", "") + "[[move]]\nwait = 1.0\n",
            "rate_hz: missing",
            None,
        ),
        (
            "zero rate",
            with_move("wait = 1.0").replace("rate_hz = 50", "rate_hz = 0"),
            "rate_hz: = 0 must be above 0",
            Some("rate_hz = 0"),
        ),
        (
            "bad protocol",
            with_move("wait = 1.0").replace("\"maestro\"", "\"maestor\""),
            "controller.protocol: \"maestor\" is not one of",
            Some("maestor"),
        ),
        (
            "no axes",
            "rate_hz = 50\n[controller]\nprotocol = \"maestro\"\n[[move]]\nwait = 1.0\n".into(),
            "at least one axis",
            None,
        ),
        (
            "min above max",
            with_move("wait = 1.0").replace("max = 45.0", "max = -50.0"),
            "axis[1].max: = -50 must be above min = -45",
            Some("max = -50.0"),
        ),
        (
            "duplicate name",
            with_move("wait = 1.0").replace("name = \"tilt\"", "name = \"pan\""),
            "axis[1].name: \"pan\" is already the name of axis[0]",
            Some("name = \"pan\""),
        ),
        (
            "duplicate channel",
            with_move("wait = 1.0").replace("channel = 1", "channel = 0"),
            "axis[1].channel: = 0 is already used by axis[0] (pan)",
            Some("channel = 0"),
        ),
        (
            "channel too high",
            with_move("wait = 1.0").replace("channel = 1", "channel = 40"),
            "axis[1].channel: = 40 must be 0-23 for maestro",
            Some("channel = 40"),
        ),
        (
            "home outside",
            with_move("wait = 1.0").replace("max = 45.0", "max = 45.0\nhome = 60.0"),
            "axis[1].home: = 60 is outside min..max",
            Some("home = 60.0"),
        ),
        (
            "unknown axis",
            with_move("to = { yaw = 10.0 }\nduration = 1.0"),
            "moves[0].to.yaw: no axis named \"yaw\" (axes: pan, tilt)",
            Some("to = {"),
        ),
        (
            "target outside",
            with_move("to = { pan = 120.0 }\nduration = 1.0"),
            "moves[0].to.pan: = 120 is outside pan's range -90..90",
            Some("to = {"),
        ),
        (
            "negative duration",
            with_move("to = { pan = 10.0 }\nduration = -1.0"),
            "moves[0].duration: = -1 must be a positive number",
            Some("duration = -1.0"),
        ),
        (
            "k1 above k2",
            with_move(
                "to = { pan = 10.0 }\nduration = 1.0\nease = \"piecewise-sine\"\nk1 = 0.9\nk2 = 0.8",
            ),
            "moves[0].k1: = 0.9 must not exceed k2 = 0.8",
            Some("k1 = 0.9"),
        ),
        (
            "t1 out of range",
            with_move("to = { pan = 10.0 }\nduration = 1.0\nease = \"const-accel\"\nt1 = 1.5"),
            "moves[0].t1: = 1.5 must be between 0 and 1",
            Some("t1 = 1.5"),
        ),
        (
            "unknown ease",
            with_move("to = { pan = 10.0 }\nduration = 1.0\nease = \"bouncy\""),
            "moves[0].ease: \"bouncy\" is not one of",
            Some("bouncy"),
        ),
        (
            "keys out of order",
            with_move(
                "to = { pan = 10.0 }\nduration = 1.0\nease = \"keyed\"\nkeys = [[0.0, 0.0], [0.6, 0.5], [0.4, 1.0]]",
            ),
            "moves[0].keys: t must increase strictly",
            Some("keys = "),
        ),
        (
            "velocity no distance",
            with_move(
                "to = { pan = 10.0 }\nduration = 1.0\nease = \"velocity\"\nkeys = [[0.0, 1.0], [1.0, -1.0]]",
            ),
            "moves[0].keys: the velocities cover no distance",
            Some("keys = "),
        ),
        (
            "negative wait",
            with_move("wait = -0.5"),
            "moves[0].wait: = -0.5 must be a positive number",
            Some("wait = -0.5"),
        ),
        (
            "wait with ease",
            with_move("wait = 0.5\nease = \"sine\""),
            "moves[0].ease: does not apply to a wait move",
            Some("ease = "),
        ),
        (
            "both to and wait",
            with_move("to = { pan = 10.0 }\nwait = 0.5"),
            "moves[0].wait: a move is one of to, wait, path, orientation; this one has both to and wait",
            Some("wait = 0.5"),
        ),
        (
            "path off start",
            with_move(
                "path = \"catmull-rom\"\naxes = [\"pan\", \"tilt\"]\npoints = [[10.0, 0.0], [20.0, 5.0]]\nduration = 1.0",
            ),
            "moves[0].points[0]: = [10.0, 0.0] is not where the axes are: [0.0, 0.0]",
            Some("points = "),
        ),
        (
            "unknown path",
            with_move(
                "path = \"spiral\"\naxes = [\"pan\"]\npoints = [[0.0], [20.0]]\nduration = 1.0",
            ),
            "moves[0].path: \"spiral\" is not one of",
            Some("spiral"),
        ),
        (
            "bezier count",
            with_move(
                "path = \"bezier\"\naxes = [\"pan\"]\npoints = [[0.0], [20.0], [30.0], [40.0], [50.0]]\nduration = 1.0",
            ),
            "moves[0].points: needs 3k + 1 points",
            Some("points = "),
        ),
        (
            "duplicate points",
            with_move(
                "path = \"linear\"\naxes = [\"pan\"]\npoints = [[0.0], [20.0], [20.0]]\nduration = 1.0",
            ),
            "moves[0].points: has two equal consecutive points",
            Some("points = "),
        ),
        (
            "point dimension",
            with_move(
                "path = \"linear\"\naxes = [\"pan\", \"tilt\"]\npoints = [[0.0, 0.0], [20.0]]\nduration = 1.0",
            ),
            "moves[0].points[1]: has 1 numbers, one per axis of the move (2)",
            Some("points = "),
        ),
        (
            "roll without axis",
            with_move(
                "orientation = \"slerp\"\naxes = [\"pan\", \"tilt\"]\nkeys_ypr = [[0.0, 0.0, 0.0], [10.0, 5.0, 20.0]]\nduration = 1.0",
            ),
            "moves[0].keys_ypr[1]: has roll 20.000° but the move drives only 2 axes",
            Some("keys_ypr = "),
        ),
        (
            "no limits",
            with_move("to = { pan = 10.0 }"),
            "moves[0].duration: missing, and axis \"pan\" has no max_velocity",
            Some("to = {"),
        ),
        (
            "unknown key",
            with_move("to = { pan = 10.0 }\nduration = 1.0\nspeed = 3.0"),
            "unknown field `speed`",
            Some("speed = 3.0"),
        ),
        (
            "toml syntax",
            with_move("to = { pan = 10.0 \nduration = 1.0"),
            "expected `,`",
            Some("duration = 1.0"),
        ),
        // Keys that do not take the move from where it is to its `to`.
        (
            "keyed jumps",
            with_move(
                "to = { pan = 10.0 }\nduration = 1.0\nease = \"keyed\"\nkeys = [[0.0, 0.1], [1.0, 1.0]]",
            ),
            "moves[0].keys: must start at [0, 0] and end at [1, 1]",
            Some("keys ="),
        ),
        (
            "keyed stops short",
            with_move(
                "to = { pan = 10.0 }\nduration = 1.0\nease = \"keyed\"\nkeys = [[0.0, 0.0], [0.5, 0.4], [1.0, 0.8]]",
            ),
            "they run from [0, 0] to [1, 0.8]",
            Some("keys ="),
        ),
        // A limit is a limit. Sine ease over 80° in 0.1 s: peak velocity
        // π/2·80/0.1 = 1257°/s, peak acceleration π²/2·80/0.01 = 39478°/s².
        // The shortest duration that fits both: max(π/2·80/180,
        // √(π²/2·80/720)) = max(0.6981, 0.7405) = 0.7405 s.
        (
            "duration over the limits",
            with_move("to = { pan = 80.0 }\nduration = 0.1\nease = \"sine\"").replace(
                "max = 90.0",
                "max = 90.0\nmax_velocity = 180.0\nmax_acceleration = 720.0",
            ),
            "moves[0].duration: = 0.1 s needs an acceleration of 39478/s² on axis \"pan\", above its max_acceleration = 720; the shortest duration within every axis's limits is 0.7405 s",
            Some("duration = 0.1"),
        ),
        // Numbers that would overflow the sampler: a documented 24 h cap.
        (
            "duration 1e300",
            with_move("to = { pan = 10.0 }\nduration = 1e300"),
            "moves[0]: the motion would last 3.169e292 years (1e300 s) by the end of this move; a motion file may last at most 24 h",
            Some("duration = 1e300"),
        ),
        (
            "wait 1e12",
            with_move("wait = 1e12"),
            "would last 31688 years (1e12 s)",
            Some("wait = 1e12"),
        ),
        (
            "limit 1e-12",
            with_move("to = { pan = 10.0 }").replace(
                "max = 90.0",
                "max = 90.0\nmax_velocity = 1e-12\nmax_acceleration = 1.0",
            ),
            "moves[0]: the motion would last",
            Some("to = { pan = 10.0 }"),
        ),
        // Type errors name the key and speak plainly.
        (
            "baud as text",
            GOOD_HEAD.replace(
                "protocol = \"maestro\"",
                "protocol = \"maestro\"\nbaud = \"fast\"",
            ) + "[[move]]\nwait = 1.0\n",
            "controller.baud: expected a whole number, found the text \"fast\"",
            Some("baud ="),
        ),
        (
            "huge channel",
            GOOD_HEAD.replace("channel = 1", "channel = 99999999999999999999")
                + "[[move]]\nwait = 1.0\n",
            "axis[1].channel: expected a whole number, found 99999999999999999999, which is too large",
            Some("channel = 9999"),
        ),
        (
            "channel 1e308",
            GOOD_HEAD.replace("channel = 1", "channel = 1e308") + "[[move]]\nwait = 1.0\n",
            "axis[1].channel: expected a whole number, found the number 1e308",
            Some("channel = 1e308"),
        ),
        (
            "rate 1e308",
            GOOD_HEAD.replace("rate_hz = 50", "rate_hz = 1e308") + "[[move]]\nwait = 1.0\n",
            "rate_hz: = 1e308 must be above 0 and at most 10000",
            Some("rate_hz"),
        ),
        (
            "duration as text",
            with_move("to = { pan = 10.0 }\nduration = \"long\""),
            "moves[0].duration: expected a number, found the text \"long\"",
            Some("duration = \"long\""),
        ),
        (
            "baud dynamixel does not run at",
            GOOD_HEAD.replace(
                "protocol = \"maestro\"",
                "protocol = \"dynamixel\"\nbaud = 1234",
            ) + "[[move]]\nwait = 1.0\n",
            "controller.baud: 1234 is not a baud rate dynamixel runs at: one of 9600, 57600, 115200, 1000000",
            Some("baud = 1234"),
        ),
        (
            "tangents do not match",
            with_move(
                "path = \"hermite\"\naxes = [\"pan\", \"tilt\"]\npoints = [[0.0, 0.0], [10.0, 10.0], [20.0, 0.0]]\ntangents = [[1.0, 1.0]]\nduration = 2.0",
            ),
            "moves[0].tangents: has 1 tangent for 3 points: the tangents do not match the points",
            Some("tangents ="),
        ),
        (
            "quaternion far from unit",
            with_move(
                "orientation = \"slerp\"\naxes = [\"pan\", \"tilt\"]\nkeys = [[1.0, 0.0, 0.0, 0.0], [2.0, 0.0, 0.1, 0.0]]\nduration = 2.0",
            ),
            "moves[0].keys[1]: has length 2.002: a rotation quaternion [w, x, y, z] has length 1",
            Some("keys ="),
        ),
        // Several controllers: each named, each axis on one of them.
        (
            "axis without its controller",
            GOOD_HEAD.replace(
                "[controller]\nprotocol = \"maestro\"",
                "[[controller]]\nname = \"head\"\nprotocol = \"maestro\"\n\n[[controller]]\nname = \"arm\"\nprotocol = \"dynamixel\"",
            ) + "[[move]]\nwait = 1.0\n",
            "axis[0].controller: missing: the file has several controllers (head, arm)",
            Some("name = \"pan\""),
        ),
        (
            "controller without a name",
            GOOD_HEAD.replace(
                "[controller]\nprotocol = \"maestro\"",
                "[[controller]]\nname = \"head\"\nprotocol = \"maestro\"\n\n[[controller]]\nprotocol = \"dynamixel\"",
            ) + "[[move]]\nwait = 1.0\n",
            "controller[1].name: missing: with several [[controller]] tables each needs a name",
            Some("[[controller]]"),
        ),
        (
            "axis on an unknown controller",
            GOOD_HEAD.replace("channel = 0", "channel = 0\ncontroller = \"neck\"") + "[[move]]\nwait = 1.0\n",
            "axis[0].controller: \"neck\" is not a controller of this file (maestro)",
            Some("controller = \"neck\""),
        ),
        (
            "another protocol's key",
            GOOD_HEAD.replace("protocol = \"maestro\"", "protocol = \"maestro\"\nseries = \"scs\"") + "[[move]]\nwait = 1.0\n",
            "controller.series: only applies to protocol = \"feetech\", not \"maestro\"",
            Some("series ="),
        ),
        (
            "no such controller key",
            GOOD_HEAD.replace("protocol = \"maestro\"", "protocol = \"maestro\"\nspeed = 3") + "[[move]]\nwait = 1.0\n",
            "controller.speed: is not a controller key",
            Some("speed = 3"),
        ),
        (
            "out range",
            with_move("wait = 1.0").replace("max = 45.0", "max = 45.0\nout_max = 5000"),
            "axis[1].out_max: 1000..5000 leaves the maestro range 0..4095",
            Some("out_max = 5000"),
        ),
    ]
}

#[test]
fn broken_files_exit_2_name_the_problem_and_send_nothing() {
    let dir = scratch("broken");
    let sim = Sim::start("maestro", &dir);
    let cases = cases();
    assert!(cases.len() >= 20);
    for (name, text, want, line) in &cases {
        let file = motion(&dir, &format!("{}.toml", name.replace(' ', "-")), text);
        let f = file.to_str().unwrap();
        for args in [
            vec!["stream", f, "--port", sim.path.as_str()],
            vec!["plan", f],
        ] {
            let out = run(&args);
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} ({}): {err}", args[0]);
            assert!(
                err.starts_with(&format!("servoease: {f}")),
                "{name}: names the file: {err}"
            );
            assert!(
                err.contains(want),
                "{name}: {err:?} should contain {want:?}"
            );
            if let Some(marker) = line {
                let l = 1 + text
                    .lines()
                    .collect::<Vec<_>>()
                    .iter()
                    .rposition(|x| x.contains(marker))
                    .expect(marker);
                assert!(
                    err.contains(&format!("{f}:{l}:")),
                    "{name}: should name line {l}: {err}"
                );
            }
            assert!(out.stdout.is_empty(), "{name}: plan printed rows");
        }
    }
    // The port saw nothing at all: the simulator decoded no command.
    let mut sim = sim;
    sim.kill();
    let rec = read_record(&sim.record);
    assert!(rec.is_empty(), "bytes reached the port: {rec:?}");
}
