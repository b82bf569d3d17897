//! The ROS 2 Jazzy messages the node speaks, as serde structs in their
//! definitions' field order (CDR is positional), and their type hashes.

use serde::{Deserialize, Serialize};

/// A message as CDR, little-endian, after its 4-byte encapsulation
/// header (`00 01 00 00`), as rmw_zenoh sends it.
///
/// # Errors
/// A value CDR cannot carry.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, String> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    let body =
        cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg).map_err(|e| e.to_string())?;
    out.extend_from_slice(&body);
    Ok(out)
}

/// A message of type `T` from CDR bytes with their encapsulation header
/// (little- or big-endian). Every length is checked against the bytes
/// there before anything is taken.
///
/// # Errors
/// Bytes that are not a `T`: too short, another encapsulation, a length
/// past the end, text that is not UTF-8.
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    let Some((head, body)) = bytes.split_at_checked(4) else {
        return Err(format!(
            "{} bytes, fewer than CDR's 4-byte header",
            bytes.len()
        ));
    };
    let decoded = match head.get(..2) {
        Some([0x00, 0x01]) => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        Some([0x00, 0x00]) => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        _ => {
            return Err(format!(
                "encapsulation {:02x} {:02x} is not plain CDR",
                head.first().copied().unwrap_or(0),
                head.get(1).copied().unwrap_or(0)
            ));
        }
    };
    decoded.map(|(v, _)| v).map_err(|e| e.to_string())
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0 to 999 999 999.
    pub nanosec: u32,
}

impl Time {
    /// The system clock now.
    pub fn now() -> Time {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Time {
            sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
            nanosec: d.subsec_nanos(),
        }
    }

    /// Nanoseconds since the epoch.
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `builtin_interfaces/msg/Duration` (the same two fields).
pub type Duration = Time;

/// Seconds of a `Duration` (its `nanosec` counts forward from `sec`).
pub fn seconds(d: &Duration) -> f64 {
    f64::from(d.sec) + f64::from(d.nanosec) * 1e-9
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// The frame.
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad or m.
    pub position: Vec<f64>,
    /// Velocities, rad/s or m/s.
    pub velocity: Vec<f64>,
    /// Efforts (none here).
    pub effort: Vec<f64>,
}

/// `trajectory_msgs/msg/JointTrajectoryPoint`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions, one per joint.
    pub positions: Vec<f64>,
    /// Velocities (empty, or one per joint).
    pub velocities: Vec<f64>,
    /// Accelerations (empty, or one per joint).
    pub accelerations: Vec<f64>,
    /// Efforts (not used).
    pub effort: Vec<f64>,
    /// From the trajectory's start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/JointTrajectory`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// When it starts (zero: on arrival).
    pub header: Header,
    /// The joints its points give, in their order.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPoint>,
}

/// The ROS types and their RIHS01 hashes (REP 2011) in ROS 2 Jazzy,
/// checked by the tests against rosbags' computation of them.
pub mod types {
    /// `sensor_msgs/msg/JointState`.
    pub const JOINT_STATE: (&str, &str) = (
        "sensor_msgs/msg/JointState",
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    );
    /// `trajectory_msgs/msg/JointTrajectory`.
    pub const JOINT_TRAJECTORY: (&str, &str) = (
        "trajectory_msgs/msg/JointTrajectory",
        "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
    );
}
