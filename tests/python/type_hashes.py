"""The REP 2011 type hashes of the ROS 2 services and action messages the fleet serves,
computed from their interface texts with rosbags (no ROS installation).

rosbags hashes messages; a service type is hashed as the message rosidl describes it with:
fields `request_message`, `response_message` and `event_message` (`<Service>_Event`: `info`
of `service_msgs/msg/ServiceEventInfo`, `request` and `response` as sequences of at most
one). Two quirks of rosbags are undone: it reads `char` as char where rosidl's `.msg`
adapter makes it `uint8` (ServiceEventInfo's `client_gid`), and it files types of a `srv`
package folder under `msg`. This gives the published hashes of `action_msgs/srv/CancelGoal`
and of `example_interfaces/action/Fibonacci`'s services, which `--check` verifies first.

Prints `<type> <hash>` for every type the fleet's `proto::ros2::action` names.
"""

import sys

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

NAVIGATE_TO_POSE = (
    "geometry_msgs/PoseStamped pose\nstring behavior_tree\n",
    "uint16 error_code\nstring error_msg\n",
    "geometry_msgs/PoseStamped current_pose\n"
    "builtin_interfaces/Duration navigation_time\n"
    "builtin_interfaces/Duration estimated_time_remaining\n"
    "int16 number_of_recoveries\nfloat32 distance_remaining\n",
)

# Published hashes (Jazzy) that the method must reproduce.
KNOWN = {
    "action_msgs/srv/CancelGoal":
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
    "example_interfaces/action/Fibonacci_SendGoal":
        "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
    "example_interfaces/action/Fibonacci_GetResult":
        "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57",
    "example_interfaces/action/Fibonacci_FeedbackMessage":
        "RIHS01_c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2",
    "service_msgs/msg/ServiceEventInfo":
        "RIHS01_41bcbbe07a75c9b52bc96bfd5c24d7f0fc0a08c0cb7921b3373c5732345a6f45",
}

SERVED = [
    "nav2_msgs/action/NavigateToPose_SendGoal",
    "nav2_msgs/action/NavigateToPose_GetResult",
    "nav2_msgs/action/NavigateToPose_FeedbackMessage",
    "action_msgs/srv/CancelGoal",
    "action_msgs/msg/GoalStatusArray",
    "geometry_msgs/msg/PoseStamped",
]


class Interfaces:
    """Message texts to register, services and actions spelled out as rosidl does."""

    def __init__(self):
        self.defs = {}

    def msg(self, name, text):
        self.defs.update(get_types_from_msg(text, name))

    def service(self, base, request, response):
        self.msg(base + "_Request", request)
        self.msg(base + "_Response", response)
        self.msg(base + "_Event", f"service_msgs/ServiceEventInfo info\n"
                 f"{base}_Request[<=1] request\n{base}_Response[<=1] response\n")
        self.msg(base, f"{base}_Request request_message\n{base}_Response response_message\n"
                 f"{base}_Event event_message\n")

    def action(self, pkg, name, goal, result, feedback):
        b = f"{pkg}/action/{name}"
        self.msg(b + "_Goal", goal)
        self.msg(b + "_Result", result)
        self.msg(b + "_Feedback", feedback)
        self.service(b + "_SendGoal", f"unique_identifier_msgs/UUID goal_id\n{b}_Goal goal\n",
                     "bool accepted\nbuiltin_interfaces/Time stamp\n")
        self.service(b + "_GetResult", "unique_identifier_msgs/UUID goal_id\n",
                     f"int8 status\n{b}_Result result\n")
        self.msg(b + "_FeedbackMessage", f"unique_identifier_msgs/UUID goal_id\n{b}_Feedback feedback\n")


def unfile(x):
    """rosbags files `pkg/srv/Name` as `pkg/srv/msg/Name`: back where rosidl has it."""
    if isinstance(x, str):
        return x.replace("/srv/msg/", "/srv/")
    if isinstance(x, (tuple, list)):
        return type(x)(unfile(i) for i in x)
    return x


def store():
    ts = get_typestore(Stores.ROS2_JAZZY)
    i = Interfaces()
    i.msg("service_msgs/msg/ServiceEventInfo",
          "uint8 event_type\nbuiltin_interfaces/Time stamp\nuint8[16] client_gid\nint64 sequence_number\n")
    i.service("action_msgs/srv/CancelGoal", "action_msgs/GoalInfo goal_info\n",
              "int8 return_code\naction_msgs/GoalInfo[] goals_canceling\n")
    i.action("example_interfaces", "Fibonacci", "int32 order\n", "int32[] sequence\n", "int32[] sequence\n")
    i.action("nav2_msgs", "NavigateToPose", *NAVIGATE_TO_POSE)
    ts.fielddefs.pop("service_msgs/msg/ServiceEventInfo", None)
    ts.register({unfile(k): unfile(v) for k, v in i.defs.items()})
    return ts


def main():
    ts = store()
    if "--check" in sys.argv:
        for name, expected in KNOWN.items():
            got = ts.hash_rihs01(name)
            if got != expected:
                print(f"{name}: {got}, published {expected}", file=sys.stderr)
                return 1
    for name in SERVED:
        print(name, ts.hash_rihs01(name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
