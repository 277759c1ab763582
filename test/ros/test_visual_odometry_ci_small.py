#!/usr/bin/python3
"""rostest: visual_odometry on the ci_small simulated drive against its ground truth.

Plays DATASET/drive.bag frame by frame (each pair waits for its vo/odometry), anchors the
VO path at the true start pose and checks that it ends within 2 % of the distance driven,
with no lost frame.
"""
import os
import subprocess
import sys
import threading
import unittest

import numpy as np
import rosbag
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

TOPICS = ['stereo/left/image_rect', 'stereo/right/image_rect', 'stereo/left/camera_info',
          'stereo/right/camera_info']


def quat_to_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_matrix(p, q):
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(*q)
    T[:3, 3] = p
    return T


def read_tum(path):
    rows = np.loadtxt(path, comments='#')
    return rows[:, 0], [pose_matrix(r[1:4], r[4:8]) for r in rows]


def ensure_dataset(folder):
    if os.path.exists(os.path.join(folder, 'drive.bag')):
        return
    os.makedirs(os.path.dirname(folder) or '.', exist_ok=True)
    subprocess.check_call(['rosrun', 'satloc', 'simulate', '--preset', 'ci_small', '--out', folder, '--quiet'])


class CiSmallDrive(unittest.TestCase):
    def test_drive(self):
        rospy.init_node('test_visual_odometry_ci_small')
        dataset = rospy.get_param('~dataset')
        ensure_dataset(dataset)
        lock = threading.Lock()
        odoms = {}

        def on_odom(msg):
            with lock:
                odoms[msg.header.stamp] = msg
        rospy.Subscriber('vo/odometry', Odometry, on_odom)
        lost = []

        def on_info(msg):
            values = {kv.key: kv.value for kv in msg.status[0].values}
            if values.get('lost') == 'true':
                with lock:
                    lost.append(msg.header.stamp.to_sec())
        rospy.Subscriber('vo/info', DiagnosticArray, on_info)
        pubs = {t: None for t in TOPICS}
        bag = rosbag.Bag(os.path.join(dataset, 'drive.bag'))
        static = [tf for _, m, _ in bag.read_messages(topics=['/tf_static', 'tf_static']) for tf in m.transforms]
        self.assertTrue(static, 'drive.bag has no /tf_static (base_link -> camera extrinsics)')
        broadcaster = tf2_ros.StaticTransformBroadcaster()
        broadcaster.sendTransform(static)
        frames = {}
        for topic, msg, _ in bag.read_messages(topics=TOPICS + ['/' + t for t in TOPICS]):
            name = topic.lstrip('/')
            if pubs[name] is None:
                pubs[name] = rospy.Publisher(name, type(msg), queue_size=4)
            frames.setdefault(msg.header.stamp, {})[name] = msg
        stamps = sorted(s for s, f in frames.items() if len(f) == 4)
        self.assertGreater(len(stamps), 50, 'too few complete stereo frames in drive.bag')
        deadline = rospy.Time.now() + rospy.Duration(30)
        while any(p.get_num_connections() == 0 for p in pubs.values()) and rospy.Time.now() < deadline:
            rospy.sleep(0.1)
        for stamp in stamps:
            for name in TOPICS:
                pubs[name].publish(frames[stamp][name])
            wait_until = rospy.Time.now() + rospy.Duration(10)
            while stamp not in odoms and rospy.Time.now() < wait_until:
                rospy.sleep(0.002)
            self.assertIn(stamp, odoms, 'no vo/odometry for the frame at %.3f' % stamp.to_sec())
        # Ground truth of base_link in map at the image stamps.
        t_gt, T_gt = read_tum(os.path.join(dataset, 'ground_truth.tum'))
        index = [int(np.argmin(np.abs(t_gt - s.to_sec()))) for s in stamps]
        self.assertLess(max(abs(t_gt[i] - s.to_sec()) for i, s in zip(index, stamps)), 1e-3)
        gt = [np.linalg.inv(T_gt[index[0]]) @ T_gt[i] for i in index]  # relative to the start
        vo = [pose_matrix([o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z],
                          [o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z,
                           o.pose.pose.orientation.w]) for o in (odoms[s] for s in stamps)]
        vo = [np.linalg.inv(vo[0]) @ T for T in vo]
        distance = sum(np.linalg.norm(gt[k + 1][:3, 3] - gt[k][:3, 3]) for k in range(len(gt) - 1))
        end_error = np.linalg.norm(vo[-1][:3, 3] - gt[-1][:3, 3])
        length = sum(np.linalg.norm(vo[k + 1][:3, 3] - vo[k][:3, 3]) for k in range(len(vo) - 1))
        print('ci_small: %d frames, %.1f m driven; VO path %.1f m, end error %.2f m (%.2f %%), %d lost'
              % (len(stamps), distance, length, end_error, 100 * end_error / distance, len(lost)), file=sys.stderr)
        rospy.sleep(0.5)
        self.assertEqual(lost, [], 'lost frames at %s' % lost)
        self.assertLess(end_error, 0.02 * distance)
        self.assertLess(abs(length - distance), 0.02 * distance)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'visual_odometry_ci_small', CiSmallDrive)
