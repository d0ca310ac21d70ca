"""A minimal ROS 2 node that drives a TurtleBot3 with a Mapless Lab policy (docs/DEPLOY.md).

LaserScan (/scan) + odometry (/odom) + a goal in the odom frame -> the raw-io ONNX policy ->
Twist (/cmd_vel), at the policy's control period. Everything that decides what the policy sees
(scan resampling, goal encoding, previous command) is lab.deploy.DeployedPolicy, tested against
the simulator; this file only converts messages. Needs rclpy (a ROS 2 install) and
`pip install mapless-lab[deploy]`:

    lab export default -o default_raw.onnx --raw-io
    python3 experiments/deploy/ros2_policy_node.py --ros-args \
        -p policy:=default_raw.onnx -p goal_x:=1.5 -p goal_y:=0.5
"""

from __future__ import annotations

import math

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import LaserScan

from lab.deploy import DeployedPolicy
from lab.sim.scan import ScanLayout, goal_in_robot_frame


class PolicyNode(Node):
    def __init__(self) -> None:
        super().__init__("mapless_policy")
        self.policy = DeployedPolicy(self.declare_parameter("policy", "policy.onnx").value)
        self.goal = (
            float(self.declare_parameter("goal_x", 1.0).value),
            float(self.declare_parameter("goal_y", 0.0).value),
        )
        self.scan_yaw = float(self.declare_parameter("scan_yaw", 0.0).value)  # scan frame in base
        self.pose: tuple[float, float, float] | None = None
        self.scan: LaserScan | None = None
        self.prev_cmd: tuple[float, float] | None = None  # None: the episode's first step
        self.prev_ranges: list[float] | None = None  # the scan the last command was made from
        self.cmd_pub = self.create_publisher(Twist, "cmd_vel", 10)
        self.create_subscription(LaserScan, "scan", self.on_scan, 10)
        self.create_subscription(Odometry, "odom", self.on_odom, 10)
        self.create_timer(self.policy.dt, self.tick)  # the control period it was trained with

    def on_scan(self, msg: LaserScan) -> None:
        self.scan = msg

    def on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        self.pose = (p.x, p.y, yaw)

    def tick(self) -> None:
        if self.scan is None or self.pose is None:
            return
        goal = goal_in_robot_frame(self.pose, self.goal)
        twist = Twist()
        if math.hypot(*goal) < self.policy.goal_radius:
            self.cmd_pub.publish(twist)  # arrived: stop
            self.get_logger().info("goal reached", once=True)
            return
        s = self.scan
        layout = ScanLayout(
            len(s.ranges), s.angle_min, s.angle_increment, s.range_min, s.range_max, self.scan_yaw
        )
        v, w = self.policy.command(s.ranges, layout, goal, self.prev_cmd, self.prev_ranges)
        self.prev_cmd, self.prev_ranges = (v, w), list(s.ranges)
        twist.linear.x, twist.angular.z = v, w
        self.cmd_pub.publish(twist)


def main() -> None:
    rclpy.init()
    node = PolicyNode()
    try:
        rclpy.spin(node)
    finally:
        node.cmd_pub.publish(Twist())  # leave the robot standing
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
