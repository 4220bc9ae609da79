#!/usr/bin/env python3
"""Makes host-tools/tests/fixtures/bags/: a small ROS 2 bag, in MCAP and in
sqlite3, written by an independent implementation (the `rosbags` package,
`pip install rosbags`), and the values rovnet must read from it.

The bag holds 8 s of a BlueROV2 Heavy at 10 Hz as mavros and a motion
capture would publish it, in ROS's REP 103 axes (world ENU, body FLU):
/mavros/rc/out (mavros_msgs/RCOut), /mavros/imu/data (sensor_msgs/Imu),
/mocap/rov/pose (geometry_msgs/PoseStamped), /mocap/rov/twist
(geometry_msgs/TwistStamped, frame base_link: body axes),
/mavros/battery (sensor_msgs/BatteryState), /mavros/state
(mavros_msgs/State: armed from 1 s to 7 s). expected.csv gives, at each
message time, the values in rovnet's axes (NED, FRD body) computed here
independently of rovnet.

    python3 scripts/bag_fixtures.py host-tools/tests/fixtures/bags
"""
import csv
import math
import os
import shutil
import sys

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

RCOUT = "std_msgs/Header header\nuint16[] channels\n"
STATE = ("std_msgs/Header header\nbool connected\nbool armed\nbool guided\n"
         "bool manual_input\nstring mode\nuint8 system_status\n")
T0 = 1_700_000_000


def truth(k):
    """Time, PWM, NED position, roll/pitch/yaw (NED), body FRD rates and
    velocity, battery volts of sample k."""
    t = 0.1 * k
    pwm = [1500 + int(200 * math.sin(0.3 * t + i)) for i in range(8)]
    pos = [0.5 * t, 0.2 * math.sin(t), 1.0 + 0.1 * t]
    att = [0.1 * math.sin(0.5 * t), -0.05 * math.cos(0.4 * t), 0.3 * t - 1.0]
    rates = [0.05 * math.cos(0.5 * t), 0.02 * math.sin(0.4 * t), 0.3]
    vel = [0.5, 0.2 * math.cos(t), 0.1]
    return t, pwm, pos, att, rates, vel, 15.5 - 0.01 * t


def quat_enu_flu(roll, pitch, yaw):
    """The REP 103 quaternion (x, y, z, w) of a NED/FRD attitude:
    R_enu_flu = A·R_ned_frd·B, A = B⁻¹ the axis swaps."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    r = [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
         [-sp, cp * sr, cp * cr]]
    a = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    b = [1, -1, -1]
    m = [[sum(a[i][k] * r[k][j] for k in range(3)) * b[j] for j in range(3)] for i in range(3)]
    w = math.sqrt(max(0.0, 1 + m[0][0] + m[1][1] + m[2][2])) / 2
    x = (m[2][1] - m[1][2]) / (4 * w)
    y = (m[0][2] - m[2][0]) / (4 * w)
    z = (m[1][0] - m[0][1]) / (4 * w)
    return x, y, z, w


def write_bag(path, storage, ts):
    if os.path.exists(path):
        shutil.rmtree(path)
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    G = ts.types
    with Writer(path, version=8, storage_plugin=storage) as w:
        conn = {
            "rc": w.add_connection("/mavros/rc/out", "mavros_msgs/msg/RCOut", typestore=ts),
            "imu": w.add_connection("/mavros/imu/data", "sensor_msgs/msg/Imu", typestore=ts),
            "pose": w.add_connection("/mocap/rov/pose", "geometry_msgs/msg/PoseStamped", typestore=ts),
            "twist": w.add_connection("/mocap/rov/twist", "geometry_msgs/msg/TwistStamped", typestore=ts),
            "bat": w.add_connection("/mavros/battery", "sensor_msgs/msg/BatteryState", typestore=ts),
            "state": w.add_connection("/mavros/state", "mavros_msgs/msg/State", typestore=ts),
        }
        import numpy as np
        for k in range(81):
            t, pwm, pos, att, rates, vel, volts = truth(k)
            ns = T0 * 10**9 + round(t * 1e9)
            stamp = Time(sec=T0 + int(t), nanosec=round((t - int(t)) * 1e9))
            hdr = lambda frame: Header(stamp=stamp, frame_id=frame)
            V3, Q = G["geometry_msgs/msg/Vector3"], G["geometry_msgs/msg/Quaternion"]
            qx, qy, qz, qw = quat_enu_flu(*att)
            q = Q(x=qx, y=qy, z=qz, w=qw)
            flu = lambda v: V3(x=v[0], y=-v[1], z=-v[2])
            msgs = [
                ("rc", G["mavros_msgs/msg/RCOut"](header=hdr(""), channels=np.array(pwm, dtype=np.uint16))),
                ("imu", G["sensor_msgs/msg/Imu"](
                    header=hdr("base_link"), orientation=q, orientation_covariance=np.zeros(9),
                    angular_velocity=flu(rates), angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=V3(x=0.0, y=0.0, z=9.81), linear_acceleration_covariance=np.zeros(9))),
                ("pose", G["geometry_msgs/msg/PoseStamped"](
                    header=hdr("world"),
                    pose=G["geometry_msgs/msg/Pose"](position=G["geometry_msgs/msg/Point"](x=pos[1], y=pos[0], z=-pos[2]), orientation=q))),
                ("twist", G["geometry_msgs/msg/TwistStamped"](
                    header=hdr("base_link"), twist=G["geometry_msgs/msg/Twist"](linear=flu(vel), angular=flu(rates)))),
            ]
            if k % 5 == 0:
                msgs.append(("bat", G["sensor_msgs/msg/BatteryState"](
                    header=hdr(""), voltage=volts, temperature=20.0, current=-5.0, charge=0.0, capacity=0.0,
                    design_capacity=0.0, percentage=0.5, power_supply_status=2, power_supply_health=1,
                    power_supply_technology=3, present=True, cell_voltage=np.zeros(0, dtype=np.float32),
                    cell_temperature=np.zeros(0, dtype=np.float32), location="", serial_number="")))
            if k % 10 == 0:
                msgs.append(("state", G["mavros_msgs/msg/State"](
                    header=hdr(""), connected=True, armed=1 <= t <= 7, guided=False, manual_input=True,
                    mode="MANUAL", system_status=4)))
            for name, m in msgs:
                w.write(conn[name], ns, ts.serialize_cdr(m, conn[name].msgtype))


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    types.update(get_types_from_msg(RCOUT, "mavros_msgs/msg/RCOut"))
    types.update(get_types_from_msg(STATE, "mavros_msgs/msg/State"))
    ts.register(types)
    write_bag(os.path.join(out, "tank_mcap"), StoragePlugin.MCAP, ts)
    write_bag(os.path.join(out, "tank_db3"), StoragePlugin.SQLITE3, ts)
    with open(os.path.join(out, "expected.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "pwm1", "pwm2", "pwm3", "pwm4", "pwm5", "pwm6", "pwm7", "pwm8", "x", "y", "z",
                    "phi", "theta", "psi", "p", "q", "r", "u", "v", "w", "volts"])
        for k in range(81):
            t, pwm, pos, att, rates, vel, volts = truth(k)
            psi = math.atan2(math.sin(att[2]), math.cos(att[2]))
            w.writerow(["%.9g" % x for x in [t] + pwm + pos + [att[0], att[1], psi] + rates + vel + [volts]])


if __name__ == "__main__":
    main()
