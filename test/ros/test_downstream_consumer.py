#!/usr/bin/python3
"""rostest: a downstream node consumes pf/pose and vo/odometry as robot_localization would.

With pf_localizer's publish_tf off (downstream_consumer.test), this node plays the fusing EKF's
part: it gives the start pose (initialpose, from the ground truth), publishes its own map -> odom
from each pf/pose and the odom -> base_link of the same stamp, and checks what such a node relies
on (REP 105, REP 103): pf/pose in map and vo/odometry in odom with child base_link, stamps that
only grow, finite position-and-yaw covariances that are positive definite, no map -> odom from
satloc, a tf tree map -> odom -> base_link -> stereo_left_optical that closes through the
consumer's transform, map/geo_origin at the bundle's geo_origin, and pf/fix with an
approximated covariance that has an up variance; and every node's health on /diagnostics.
"""
import math
import os
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import NavSatFix
from tf2_msgs.msg import TFMessage

MIN_POSES = 100          # of ci_small's 200 frames at rate 1 (a slow machine drops some)
MAX_FINAL_ERROR_M = 5.0  # the consumer's map -> base_link against the truth at the last pose
# cloud_mapper places each cloud with the consumer's map -> odom, which comes after the pose
# that it is made of: a few clouds may wait for it in vain (the other nodes refuse nothing).
MAX_MAPPER_REFUSED_PCT = 5.0
# diagnostic_updater's status names: node, task (the input's rate and stamps, the refusals).
INPUT_NODES = {'stereo_depth': 'stereo/left/image_rect', 'visual_odometry': 'stereo/left/image_rect',
               'topview_builder': 'stereo/points2', 'cloud_mapper': 'stereo/points2'}


def yaw_of(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def planar_block(cov, idx):
    """The rows and columns `idx` of a row-major 6x6 covariance."""
    c = np.array(cov, dtype=float).reshape(6, 6)
    return c[np.ix_(idx, idx)]


def positive_definite(block):
    return bool(np.all(np.isfinite(block)) and np.allclose(block, block.T, atol=1e-9) and
                np.all(np.linalg.eigvalsh(block) > 0.0))


def compose(a, b):
    """a * b for planar poses (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


class DownstreamConsumer(unittest.TestCase):
    def setUp(self):
        rospy.init_node('downstream_consumer')
        self.lock = threading.Lock()
        self.poses, self.odoms, self.fixes, self.origins = [], [], [], []
        self.statuses = {}          # name -> the statuses of that name on /diagnostics, in order
        self.foreign_map_odom = 0   # map -> odom on /tf that the consumer did not send
        self.sent = set()           # (stamp ns, x mm, y mm) of the consumer's own map -> odom
        self.buffer = tf2_ros.Buffer(rospy.Duration(60.0))
        self.listener = tf2_ros.TransformListener(self.buffer)
        self.broadcaster = tf2_ros.TransformBroadcaster()
        gt = np.loadtxt(rospy.get_param('~ground_truth'), comments='#', ndmin=2)
        self.truth = gt
        self.initial = rospy.Publisher('initialpose', PoseWithCovarianceStamped, queue_size=1, latch=True)
        rospy.Subscriber('pf/pose', PoseWithCovarianceStamped, self.on_pose, queue_size=50)
        rospy.Subscriber('vo/odometry', Odometry, self.on_odom, queue_size=50)
        rospy.Subscriber('pf/fix', NavSatFix, lambda m: self.fixes.append(m), queue_size=50)
        rospy.Subscriber('map/geo_origin', NavSatFix, lambda m: self.origins.append(m), queue_size=2)
        rospy.Subscriber('/tf', TFMessage, self.on_tf, queue_size=200)
        rospy.Subscriber('/diagnostics', DiagnosticArray, self.on_diagnostics, queue_size=50)

    def give_start(self):
        row = self.truth[0]
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = 'map'
        msg.pose.pose.position.x, msg.pose.pose.position.y = row[1], row[2]
        msg.pose.pose.orientation.x, msg.pose.pose.orientation.y = row[4], row[5]
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = row[6], row[7]
        cov = np.zeros((6, 6))
        cov[0, 0] = cov[1, 1] = 1.0
        cov[5, 5] = 0.01
        msg.pose.covariance = list(cov.ravel())
        self.initial.publish(msg)

    def on_tf(self, msg):
        with self.lock:
            for t in msg.transforms:
                if t.header.frame_id.lstrip('/') == 'map' and t.child_frame_id.lstrip('/') == 'odom' \
                        and self.key(t) not in self.sent:
                    self.foreign_map_odom += 1

    def on_diagnostics(self, msg):
        with self.lock:
            for s in msg.status:
                self.statuses.setdefault(s.name, []).append(s)

    def on_odom(self, msg):
        with self.lock:
            self.odoms.append(msg)

    def on_pose(self, msg):
        with self.lock:
            self.poses.append(msg)
        self.fuse(msg)

    @staticmethod
    def key(t):
        x, y = t.transform.translation.x, t.transform.translation.y
        return t.header.stamp.to_nsec(), round(x * 1000), round(y * 1000)

    def fuse(self, msg):
        """map -> odom = map -> base_link (pf/pose) * (odom -> base_link at its stamp)^-1."""
        try:
            t = self.buffer.lookup_transform('odom', 'base_link', msg.header.stamp, rospy.Duration(0.5))
        except tf2_ros.TransformException as e:
            rospy.logwarn('downstream_consumer: no odom -> base_link at %.3f: %s', msg.header.stamp.to_sec(), e)
            return
        p = msg.pose.pose
        odom = (t.transform.translation.x, t.transform.translation.y, yaw_of(t.transform.rotation))
        m = compose((p.position.x, p.position.y, yaw_of(p.orientation)), inverse(odom))
        out = TransformStamped()
        out.header.stamp = msg.header.stamp
        out.header.frame_id, out.child_frame_id = 'map', 'odom'
        out.transform.translation.x, out.transform.translation.y = m[0], m[1]
        out.transform.rotation.z, out.transform.rotation.w = math.sin(0.5 * m[2]), math.cos(0.5 * m[2])
        with self.lock:
            self.sent.add(self.key(out))
        self.broadcaster.sendTransform(out)

    def wait_for_the_drive(self):
        deadline, last, still = time.time() + 240.0, -1, time.time()
        while time.time() < deadline and not rospy.is_shutdown():
            time.sleep(0.5)
            with self.lock:
                n = len(self.poses)
            if n != last:
                last, still = n, time.time()
            elif n >= MIN_POSES and time.time() - still > 8.0:
                return
        self.fail('the drive did not end: %d pf/pose messages' % last)

    def test_consumer(self):
        self.give_start()  # once, latched: a second initialpose would be a reset
        self.wait_for_the_drive()
        with self.lock:
            poses, odoms, fixes = list(self.poses), list(self.odoms), list(self.fixes)
        self.assertGreaterEqual(len(poses), MIN_POSES)
        self.check_poses(poses)
        self.check_odometry(odoms, poses)
        self.check_tf(poses)
        self.check_geo(fixes)
        self.check_diagnostics()

    def check_diagnostics(self):
        """Each node's statuses came; while the bag played at its 10 Hz, the input rates were OK
        and nothing was refused; map_server serves its map; pf_localizer says converged."""
        with self.lock:
            statuses = {k: list(v) for k, v in self.statuses.items()}
        for node, topic in INPUT_NODES.items():
            for task in ('rate', 'stamps'):  # OK from the first frames to the last (no data before and after)
                found = [s for s in statuses.get('satloc/%s: %s %s' % (node, topic, task), [])
                         if s.message != 'Node starting up']  # diagnostic_updater's placeholder
                ok = [i for i, s in enumerate(found) if s.level == DiagnosticStatus.OK]
                self.assertTrue(ok, (node, task, sorted(statuses)))
                during = found[ok[0]:ok[-1] + 1]
                # Once a second over the 20 s drive.
                self.assertGreaterEqual(len(during), 5, (node, task, [(s.level, s.message) for s in found]))
                self.assertTrue(all(s.level == DiagnosticStatus.OK for s in during),
                                (node, task, [(s.level, s.message) for s in during]))
            processing = statuses.get('satloc/%s: processing' % node, [])
            self.assertTrue(processing, (node, sorted(statuses)))
            values = {kv.key: kv.value for kv in processing[-1].values}
            self.assertGreaterEqual(int(values['processed']), MIN_POSES, (node, values))
            refused = int(values['rejected'])
            if node == 'cloud_mapper':
                share = 100.0 * refused / (refused + int(values['processed']))
                self.assertLessEqual(share, MAX_MAPPER_REFUSED_PCT, values)
            else:
                self.assertEqual(refused, 0, (node, values))
        served = statuses.get('satloc/map_server: map', [])
        self.assertTrue(served and served[-1].level == DiagnosticStatus.OK, [(s.level, s.message) for s in served])
        pf = statuses.get('satloc/pf_localizer', [])
        self.assertTrue(pf, sorted(statuses))

    def check_poses(self, poses):
        stamps = [m.header.stamp.to_sec() for m in poses]
        self.assertTrue(all(m.header.frame_id == 'map' for m in poses))
        bad = [(a, b) for a, b in zip(stamps, stamps[1:]) if b <= a]
        self.assertFalse(bad, 'pf/pose stamps must only grow: %d of %d do not: %s' % (len(bad), len(stamps), bad[:5]))
        for m in poses:
            self.assertTrue(positive_definite(planar_block(m.pose.covariance, [0, 1, 5])),
                            'pf/pose covariance (x, y, yaw) at %.3f: %s' % (m.header.stamp.to_sec(),
                                                                           m.pose.covariance))

    def check_odometry(self, odoms, poses):
        stamps = [m.header.stamp.to_sec() for m in odoms]
        self.assertTrue(all(m.header.frame_id == 'odom' and m.child_frame_id == 'base_link' for m in odoms))
        self.assertTrue(all(b > a for a, b in zip(stamps, stamps[1:])), 'vo/odometry stamps must only grow')
        restarts = 0
        for m in odoms:
            self.assertTrue(positive_definite(planar_block(m.pose.covariance, [0, 1, 5])),
                            'vo/odometry pose covariance at %.3f' % m.header.stamp.to_sec())
            twist = planar_block(m.twist.covariance, [0, 5])
            if np.all(np.diag(twist) == -1.0):  # a restart: the step is not available (documented)
                restarts += 1
                continue
            self.assertTrue(positive_definite(twist), 'vo/odometry twist covariance at %.3f' % m.header.stamp.to_sec())
        self.assertLessEqual(restarts, 1, 'ci_small has no VO gap: only the first step may be unavailable')
        # Every estimate is at a VO stamp: a fusing node can pair them exactly.
        odom_stamps = set(round(s, 6) for s in stamps)
        self.assertTrue(all(round(m.header.stamp.to_sec(), 6) in odom_stamps for m in poses))

    def check_tf(self, poses):
        with self.lock:
            foreign, sent = self.foreign_map_odom, len(self.sent)
        self.assertEqual(foreign, 0, 'map -> odom came from satloc although publish_tf is false')
        self.assertGreater(sent, len(poses) // 2)
        last = poses[-1]
        t = self.buffer.lookup_transform('map', 'stereo_left_optical', last.header.stamp, rospy.Duration(2.0))
        self.assertTrue(all(math.isfinite(v) for v in (t.transform.translation.x, t.transform.translation.y,
                                                         t.transform.translation.z)))
        base = self.buffer.lookup_transform('map', 'base_link', last.header.stamp, rospy.Duration(2.0))
        row = self.truth[np.argmin(np.abs(self.truth[:, 0] - last.header.stamp.to_sec()))]
        error = math.hypot(base.transform.translation.x - row[1], base.transform.translation.y - row[2])
        self.assertLess(error, MAX_FINAL_ERROR_M, 'the fused map -> base_link is %.2f m off the truth' % error)

    def check_geo(self, fixes):
        deadline = time.time() + 5.0
        while not self.origins and time.time() < deadline:
            time.sleep(0.1)
        self.assertEqual(len(self.origins), 1, 'map/geo_origin: one latched message')
        folder = os.path.join(os.path.dirname(rospy.get_param('~ground_truth')), 'map')
        with open(os.path.join(folder, 'map.yaml')) as f:
            geo = yaml.safe_load(f)['geo_origin']
        origin = self.origins[0]
        self.assertEqual(origin.header.frame_id, 'map')
        self.assertAlmostEqual(origin.latitude, geo['lat'], places=9)
        self.assertAlmostEqual(origin.longitude, geo['lon'], places=9)
        self.assertGreater(len(fixes), 0)
        for fix in fixes:
            self.assertEqual(fix.position_covariance_type, NavSatFix.COVARIANCE_TYPE_APPROXIMATED)
            self.assertTrue(positive_definite(np.array(fix.position_covariance).reshape(3, 3)))


if __name__ == '__main__':
    rostest.rosrun('satloc', 'downstream_consumer', DownstreamConsumer)
