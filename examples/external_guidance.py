#!/usr/bin/env python3
"""A plain rclpy node as the guidance of a run (an *external controller*): no project classes, only the topic
contract.

    examples/external_guidance.py [--vehicle ac] [--source ext] [--alt-m 10000] [--k-theta-deg-per-m 0.02]

Declare it in the scenario, then start it before (or while) run_sim starts:

    guidance:
      ext: {external: true, mode: lockstep, controls: [ac]}

Contract (lock-step): every macro step k the vehicle publishes ``/<vehicle>/state`` (iac_interfaces/VehicleState,
header stamped t_k, ``step`` = k) and then waits for exactly one ``/<vehicle>/command`` (iac_interfaces/
VehicleCommand) stamped t_k with ``step`` = k; fields named in ``mask`` replace the command of step k-1, the rest
hold. QoS: reliable, volatile, keep-last 10 (``iac_runtime.qos.QOS_STEP``). The run waits for the command (its
step timeout, 10 s by default, names the vehicle if the controller is missing); a command computed only from
the step-k messages makes the run deterministic (same bag every time). ``mode: free``: the vehicle flies the
latest command received, nothing waits.

This law holds the aircraft's altitude with its pitch: theta = theta_trim + k (h_ref - h), limited to +-5 deg
around the trim, throttle at the trim (study 2's aircraft: theta 8.6024 deg, throttle 0.5030).
"""
import argparse
import math
import os
import sys

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from iac_interfaces.msg import VehicleCommand, VehicleState  # noqa: E402

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


class AltitudeHold(Node):
    def __init__(self, a):
        super().__init__(f'{a.source}_guidance')
        self.a = a
        self.pub = self.create_publisher(VehicleCommand, f'/{a.vehicle}/command', QOS)
        self.create_subscription(VehicleState, f'/{a.vehicle}/state', self.on_state, QOS)

    def on_state(self, s):
        a = self.a
        d = max(-a.limit_deg, min(a.limit_deg, a.k_theta_deg_per_m * (a.alt_m - s.alt)))
        cmd = VehicleCommand(header=s.header, name=a.vehicle, step=s.step, source=a.source,
                             mask=VehicleCommand.THETA | VehicleCommand.THROTTLE,
                             theta=math.radians(a.theta_trim_deg + d), throttle=a.throttle)
        self.pub.publish(cmd)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--vehicle', default='ac')
    ap.add_argument('--source', default='ext', help='VehicleCommand.source (the scenario guidance name)')
    ap.add_argument('--alt-m', type=float, default=10000.0, help='altitude to hold [m]')
    ap.add_argument('--k-theta-deg-per-m', type=float, default=0.02)
    ap.add_argument('--limit-deg', type=float, default=5.0)
    ap.add_argument('--theta-trim-deg', type=float, default=8.6024)
    ap.add_argument('--throttle', type=float, default=0.5030)
    a = ap.parse_args(argv)
    rclpy.init()
    node = AltitudeHold(a)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
