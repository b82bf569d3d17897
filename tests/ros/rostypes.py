"""ROS 2 Jazzy's types as rosbags knows them, with what rosbags lacks for
servoease's node registered from their definitions (control_msgs'
FollowJointTrajectory and its tolerances, action_msgs' CancelGoal), and
RIHS01 type hashes (REP 2011) for messages, services and actions,
computed here independently of the node's own.

A service's or action's hash is that of its type description: a service
is the message ``request_message, response_message, event_message`` (the
event ``info, request[<=1], response[<=1]``), as rosidl generates it.
The construction is checked against the example in rmw_zenoh's design
document (example_interfaces/srv/AddTwoInts)."""

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

# rosidl reads `char` in a .msg as uint8; rosbags keeps `char`, which
# changes the hash of ServiceEventInfo (its client_gid).
SERVICE_EVENT_INFO = """uint8 REQUEST_SENT = 0
uint8 REQUEST_RECEIVED = 1
uint8 RESPONSE_SENT = 2
uint8 RESPONSE_RECEIVED = 3
uint8 event_type
builtin_interfaces/msg/Time stamp
uint8[16] client_gid
int64 sequence_number
"""

JOINT_TOLERANCE = """string name
float64 position
float64 velocity
float64 acceleration
"""

JOINT_COMPONENT_TOLERANCE = """uint16 X_AXIS=1
uint16 Y_AXIS=2
uint16 Z_AXIS=3
uint16 TRANSLATION=4
uint16 ROTATION=5
string joint_name
uint16 component
float64 position
float64 velocity
float64 acceleration
"""

FJT = "control_msgs/action/FollowJointTrajectory"
FJT_GOAL = """trajectory_msgs/msg/JointTrajectory trajectory
trajectory_msgs/msg/MultiDOFJointTrajectory multi_dof_trajectory
control_msgs/msg/JointTolerance[] path_tolerance
control_msgs/msg/JointComponentTolerance[] component_path_tolerance
control_msgs/msg/JointTolerance[] goal_tolerance
control_msgs/msg/JointComponentTolerance[] component_goal_tolerance
builtin_interfaces/msg/Duration goal_time_tolerance
"""
FJT_RESULT = """int32 SUCCESSFUL = 0
int32 INVALID_GOAL = -1
int32 INVALID_JOINTS = -2
int32 OLD_HEADER_TIMESTAMP = -3
int32 PATH_TOLERANCE_VIOLATED = -4
int32 GOAL_TOLERANCE_VIOLATED = -5
int32 error_code
string error_string
"""
FJT_FEEDBACK = """std_msgs/msg/Header header
string[] joint_names
trajectory_msgs/msg/JointTrajectoryPoint desired
trajectory_msgs/msg/JointTrajectoryPoint actual
trajectory_msgs/msg/JointTrajectoryPoint error
int32 index
string[] multi_dof_joint_names
trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_desired
trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_actual
trajectory_msgs/msg/MultiDOFJointTrajectoryPoint multi_dof_error
int32 multi_dof_index
"""


def _rename(obj, old, new):
    if isinstance(obj, str):
        return obj.replace(old, new)
    if isinstance(obj, (tuple, list)):
        return type(obj)(_rename(o, old, new) for o in obj)
    return obj


def _msg(text, name):
    """A definition registered under `name` even where rosbags would file
    it elsewhere (it puts everything under `<pkg>/msg/`)."""
    pkg, kind, base = name.split("/")
    if kind == "msg":
        return get_types_from_msg(text, name)
    tmp = f"tmp_{pkg}_{kind}/msg/"
    real = f"{pkg}/{kind}/"
    t = get_types_from_msg(text.replace(real, tmp), tmp + base)
    return {_rename(k, tmp, real): _rename(v, tmp, real) for k, v in t.items()}


def _service(types, name, request, response):
    types.update(_msg(request, name + "_Request"))
    types.update(_msg(response, name + "_Response"))
    types.update(_msg(f"service_msgs/msg/ServiceEventInfo info\n{name}_Request[<=1] request\n{name}_Response[<=1] response\n", name + "_Event"))
    types.update(_msg(f"{name}_Request request_message\n{name}_Response response_message\n{name}_Event event_message\n", name))


def typestore():
    """Jazzy's types, with servoease's action and its services."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.fielddefs.update(get_types_from_msg(SERVICE_EVENT_INFO, "service_msgs/msg/ServiceEventInfo"))
    types = {}
    types.update(_msg(JOINT_TOLERANCE, "control_msgs/msg/JointTolerance"))
    types.update(_msg(JOINT_COMPONENT_TOLERANCE, "control_msgs/msg/JointComponentTolerance"))
    types.update(_msg(FJT_GOAL, FJT + "_Goal"))
    types.update(_msg(FJT_RESULT, FJT + "_Result"))
    types.update(_msg(FJT_FEEDBACK, FJT + "_Feedback"))
    uuid = "unique_identifier_msgs/msg/UUID"
    _service(types, FJT + "_SendGoal", f"{uuid} goal_id\n{FJT}_Goal goal\n", "bool accepted\nbuiltin_interfaces/msg/Time stamp\n")
    _service(types, FJT + "_GetResult", f"{uuid} goal_id\n", f"int8 status\n{FJT}_Result result\n")
    types.update(_msg(f"{uuid} goal_id\n{FJT}_Feedback feedback\n", FJT + "_FeedbackMessage"))
    _service(
        types,
        "action_msgs/srv/CancelGoal",
        "action_msgs/msg/GoalInfo goal_info\n",
        "int8 ERROR_NONE=0\nint8 ERROR_REJECTED=1\nint8 ERROR_UNKNOWN_GOAL_ID=2\nint8 ERROR_GOAL_TERMINATED=3\nint8 return_code\naction_msgs/msg/GoalInfo[] goals_canceling\n",
    )
    _service(types, "example_interfaces/srv/AddTwoInts", "int64 a\nint64 b\n", "int64 sum\n")
    ts.register(types)
    return ts


def dds_name(ros_type):
    """`pkg/msg/Name` as rmw_zenoh's key expressions spell it:
    `pkg::msg::dds_::Name_`."""
    pkg, kind, base = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{base}_"
