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
    /// FollowJointTrajectory's send_goal service.
    pub const SEND_GOAL: (&str, &str) = (
        "control_msgs/action/FollowJointTrajectory_SendGoal",
        "RIHS01_b13789dddc325a7a962825c45e28c77d37237ec129dd0c34dc5994562938c57f",
    );
    /// FollowJointTrajectory's get_result service.
    pub const GET_RESULT: (&str, &str) = (
        "control_msgs/action/FollowJointTrajectory_GetResult",
        "RIHS01_e3ceb38e3e1867c8dc0f46014df26e90eb93422f27e9e97f936e07f94be4bc8b",
    );
    /// FollowJointTrajectory's feedback topic.
    pub const FEEDBACK: (&str, &str) = (
        "control_msgs/action/FollowJointTrajectory_FeedbackMessage",
        "RIHS01_95618cc73912d99b9acaa17d2da5e832cb0bfdeede7534fa8ec600feca2a6c4b",
    );
    /// Every action's cancel_goal service.
    pub const CANCEL_GOAL: (&str, &str) = (
        "action_msgs/srv/CancelGoal",
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
    );
    /// Every action's status topic.
    pub const GOAL_STATUS_ARRAY: (&str, &str) = (
        "action_msgs/msg/GoalStatusArray",
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    );
}

/// `unique_identifier_msgs/msg/UUID`: 16 bytes (a CDR fixed array).
pub type Uuid = [u8; 16];

/// `geometry_msgs/msg/Vector3`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear.
    pub linear: Vector3,
    /// Angular.
    pub angular: Vector3,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectoryPoint` (taken, not used).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofPoint {
    /// Transforms.
    pub transforms: Vec<Transform>,
    /// Velocities.
    pub velocities: Vec<Twist>,
    /// Accelerations.
    pub accelerations: Vec<Twist>,
    /// From the start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectory` (taken, not used).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiDofTrajectory {
    /// Header.
    pub header: Header,
    /// Joints.
    pub joint_names: Vec<String>,
    /// Points.
    pub points: Vec<MultiDofPoint>,
}

/// `control_msgs/msg/JointTolerance`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTolerance {
    /// The joint.
    pub name: String,
    /// Position tolerance (0: unspecified, -1: none).
    pub position: f64,
    /// Velocity tolerance.
    pub velocity: f64,
    /// Acceleration tolerance.
    pub acceleration: f64,
}

/// `control_msgs/msg/JointComponentTolerance` (taken, not used).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointComponentTolerance {
    /// The joint.
    pub joint_name: String,
    /// Which component.
    pub component: u16,
    /// Position tolerance.
    pub position: f64,
    /// Velocity tolerance.
    pub velocity: f64,
    /// Acceleration tolerance.
    pub acceleration: f64,
}

/// `control_msgs/action/FollowJointTrajectory_Goal`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FjtGoal {
    /// The trajectory.
    pub trajectory: JointTrajectory,
    /// Multi-DOF joints (refused if given).
    pub multi_dof_trajectory: MultiDofTrajectory,
    /// Path tolerances.
    pub path_tolerance: Vec<JointTolerance>,
    /// Component path tolerances.
    pub component_path_tolerance: Vec<JointComponentTolerance>,
    /// Goal tolerances.
    pub goal_tolerance: Vec<JointTolerance>,
    /// Component goal tolerances.
    pub component_goal_tolerance: Vec<JointComponentTolerance>,
    /// How long after the trajectory's end the goal tolerance may take.
    pub goal_time_tolerance: Duration,
}

/// `control_msgs/action/FollowJointTrajectory_Result`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FjtResult {
    /// 0, or a negative code ([`super::trajectory::code`]).
    pub error_code: i32,
    /// What went wrong.
    pub error_string: String,
}

/// `control_msgs/action/FollowJointTrajectory_Feedback`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FjtFeedback {
    /// Stamp.
    pub header: Header,
    /// The goal's joints.
    pub joint_names: Vec<String>,
    /// Where the trajectory is.
    pub desired: JointTrajectoryPoint,
    /// Where the joints are.
    pub actual: JointTrajectoryPoint,
    /// desired − actual.
    pub error: JointTrajectoryPoint,
    /// The point being approached.
    pub index: i32,
    /// Multi-DOF (empty).
    pub multi_dof_joint_names: Vec<String>,
    /// Multi-DOF (empty).
    pub multi_dof_desired: MultiDofPoint,
    /// Multi-DOF (empty).
    pub multi_dof_actual: MultiDofPoint,
    /// Multi-DOF (empty).
    pub multi_dof_error: MultiDofPoint,
    /// Multi-DOF (0).
    pub multi_dof_index: i32,
}

/// `..._SendGoal_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalRequest {
    /// The goal's ID.
    pub goal_id: Uuid,
    /// The goal.
    pub goal: FjtGoal,
}

/// `..._SendGoal_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalResponse {
    /// Taken.
    pub accepted: bool,
    /// When.
    pub stamp: Time,
}

/// `..._GetResult_Request`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultRequest {
    /// Whose.
    pub goal_id: Uuid,
}

/// `..._GetResult_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultResponse {
    /// The goal's final status ([`status`]).
    pub status: i8,
    /// Its result.
    pub result: FjtResult,
}

/// `..._FeedbackMessage`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FeedbackMessage {
    /// Whose.
    pub goal_id: Uuid,
    /// The feedback.
    pub feedback: FjtFeedback,
}

/// `action_msgs/msg/GoalInfo`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalInfo {
    /// The goal.
    pub goal_id: Uuid,
    /// When it was accepted.
    pub stamp: Time,
}

/// `action_msgs/msg/GoalStatus`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatus {
    /// The goal.
    pub goal_info: GoalInfo,
    /// [`status`].
    pub status: i8,
}

/// `action_msgs/msg/GoalStatusArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    /// Every goal known.
    pub status_list: Vec<GoalStatus>,
}

/// `action_msgs/srv/CancelGoal_Request`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    /// Which (a zero ID and stamp: all).
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal_Response`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    /// 0: none; 1: rejected; 2: unknown goal; 3: goal terminated.
    pub return_code: i8,
    /// Those being canceled.
    pub goals_canceling: Vec<GoalInfo>,
}

/// `action_msgs/msg/GoalStatus`'s statuses.
pub mod status {
    /// Accepted, not yet executing.
    pub const ACCEPTED: i8 = 1;
    /// Executing.
    pub const EXECUTING: i8 = 2;
    /// Being canceled.
    pub const CANCELING: i8 = 3;
    /// Done.
    pub const SUCCEEDED: i8 = 4;
    /// Canceled.
    pub const CANCELED: i8 = 5;
    /// Aborted.
    pub const ABORTED: i8 = 6;
}
