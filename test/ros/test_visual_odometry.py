#!/usr/bin/python3
"""rostest: visual_odometry on a synthetic stereo drive with a known motion.

The images are a random texture on the ground plane, warped into each camera with the
plane's homography (cv2.warpPerspective); the drive goes 0.8 m forward and turns 1 degree
left per frame at 10 Hz. Each frame is published and its vo/odometry awaited (lockstep).
"""
import math
import threading
import unittest

import cv2
import numpy as np
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

W, H = 640, 480
F, CX, CY, BASELINE, HEIGHT = 500.0, 319.5, 239.5, 0.12, 1.7
TEXEL = 0.02                  # m per texture pixel
TEX_X0, TEX_Z0 = -41.0, -5.0  # world (x, z) of texture pixel (0, 0)
STEP_M, YAW_DEG, FRAMES = 0.8, 1.0, 20
# The optical frame in base_link: z forward = base x, x right = -base y, y down = -base z.
OPTICAL_IN_BASE_Q = (-0.5, 0.5, -0.5, 0.5)


def make_texture(seed=3, size=4096):
    rng = np.random.RandomState(seed)
    tex = np.zeros((size, size), np.float32)
    for block, weight, interp in ((5, 90.0, cv2.INTER_NEAREST), (13, 70.0, cv2.INTER_NEAREST),
                                  (60, 50.0, cv2.INTER_LINEAR)):
        small = rng.uniform(0, 1, (size // block + 1, size // block + 1)).astype(np.float32)
        big = cv2.resize(small, None, fx=block, fy=block, interpolation=interp)
        tex += weight * big[:size, :size]
    return np.clip(tex + 20, 0, 255).astype(np.uint8)


def camera_pose(k):
    """World pose (R, t) of the left camera at frame k; world = camera frame at frame 0 (y down)."""
    R = np.eye(3)
    t = np.zeros(3)
    for _ in range(k):
        t = t + R @ np.array([0.0, 0.0, STEP_M])
        a = -math.radians(YAW_DEG)  # left turn: rotation about -y of the optical frame
        R = R @ np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return R, t


def render(tex, R, t):
    """The ground y = HEIGHT seen by a camera at (R, t): texture -> image homography."""
    K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
    M = np.array([[TEXEL, 0, TEX_X0], [0, 0, HEIGHT], [0, TEXEL, TEX_Z0]])
    M[:, 2] -= t
    Hm = K @ R.T @ M
    img = cv2.warpPerspective(tex, Hm, (W, H), flags=cv2.INTER_LINEAR, borderValue=128)
    horizon = int(CY + F * HEIGHT / 35.0)  # beyond 35 m: fog (no aliasing, no mirrored sky)
    img[:horizon + 1, :] = 170
    return img


class VisualOdometryTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_visual_odometry')
        cls.tex = make_texture()
        cls.lock = threading.Lock()
        cls.odoms, cls.infos, cls.logs = [], [], []
        rospy.Subscriber('vo/odometry', Odometry, cls._store(cls.odoms))
        rospy.Subscriber('vo/info', DiagnosticArray, cls._store(cls.infos))
        rospy.Subscriber('/rosout', Log, cls._store(cls.logs))
        cls.pubs = [rospy.Publisher(n, c, queue_size=4) for n, c in (
            ('stereo/left/image_rect', Image), ('stereo/right/image_rect', Image),
            ('stereo/left/camera_info', CameraInfo), ('stereo/right/camera_info', CameraInfo))]
        static = TransformStamped()
        static.header.stamp = rospy.Time.now()
        static.header.frame_id = 'base_link'
        static.child_frame_id = 'stereo_left_optical'
        static.transform.translation.z = HEIGHT
        (static.transform.rotation.x, static.transform.rotation.y, static.transform.rotation.z,
         static.transform.rotation.w) = OPTICAL_IN_BASE_Q
        cls.static_broadcaster = tf2_ros.StaticTransformBroadcaster()
        cls.static_broadcaster.sendTransform(static)
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        deadline = rospy.Time.now() + rospy.Duration(30)
        while any(p.get_num_connections() == 0 for p in cls.pubs) and rospy.Time.now() < deadline:
            rospy.sleep(0.1)
        cls.stamp0 = rospy.Time.now()

    @classmethod
    def _store(cls, target):
        def callback(msg):
            with cls.lock:
                target.append(msg)
        return callback

    def publish(self, k, stamp, encoding='mono8', left=None, right=None):
        if left is None:
            R, t = camera_pose(k)
            left = render(self.tex, R, t)
            right = render(self.tex, R, t + R @ np.array([BASELINE, 0, 0]))
        msgs = []
        for img, tx in ((left, 0.0), (right, -F * BASELINE)):
            m = Image()
            m.header.stamp, m.header.frame_id = stamp, 'stereo_left_optical'
            m.height, m.width, m.encoding = H, W, encoding
            m.step = img.strides[0]
            m.data = img.tobytes()
            msgs.append(m)
        for tx in (0.0, -F * BASELINE):
            info = CameraInfo()
            info.header.stamp, info.header.frame_id = stamp, 'stereo_left_optical'
            info.width, info.height = W, H
            info.K = [F, 0, CX, 0, F, CY, 0, 0, 1]
            info.P = [F, 0, CX, tx, 0, F, CY, 0, 0, 0, 1, 0]
            msgs.append(info)
        for pub, m in zip(self.pubs, msgs):
            pub.publish(m)

    def wait_odometry(self, stamp, timeout=10.0):
        deadline = rospy.Time.now() + rospy.Duration(timeout)
        while rospy.Time.now() < deadline:
            with self.lock:
                for o in self.odoms:
                    if o.header.stamp == stamp:
                        return o
            rospy.sleep(0.01)
        return None

    def drive(self, t0):
        out = []
        for k in range(FRAMES):
            stamp = t0 + rospy.Duration(0.1 * k)
            self.publish(k, stamp)
            odom = self.wait_odometry(stamp)
            self.assertIsNotNone(odom, 'no vo/odometry for frame %d' % k)
            out.append(odom)
        return out

    def test_1_drive(self):
        odoms = self.drive(self.stamp0)
        last = odoms[-1]
        self.assertEqual(last.header.frame_id, 'odom')
        self.assertEqual(last.child_frame_id, 'base_link')
        xy = np.array([[o.pose.pose.position.x, o.pose.pose.position.y] for o in odoms])
        length = np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1))
        truth = STEP_M * (FRAMES - 1)
        self.assertLess(abs(length - truth), 0.02 * truth, 'path %.3f m, truth %.3f m' % (length, truth))
        # End pose in base_link terms: the optical z axis is base x, and -optical y is base z.
        R, t = camera_pose(FRAMES - 1)
        end_truth = np.array([t[2], -t[0]])
        self.assertLess(np.linalg.norm(xy[-1] - end_truth), 0.02 * truth, 'end %s truth %s' % (xy[-1], end_truth))
        q = last.pose.pose.orientation
        yaw = math.degrees(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))
        self.assertAlmostEqual(yaw, YAW_DEG * (FRAMES - 1), delta=0.5)
        cov = np.array(last.pose.covariance).reshape(6, 6)
        self.assertTrue(np.all(np.diag(cov) > 0), 'pose covariance %s' % np.diag(cov))
        self.assertGreater(np.array(last.twist.covariance).reshape(6, 6)[0, 0], 0)
        self.assertAlmostEqual(last.twist.twist.linear.x, STEP_M / 0.1, delta=0.3)
        # The covariance grows along the drive (it integrates the increments' covariances).
        self.assertGreater(cov[0, 0], np.array(odoms[2].pose.covariance)[0])
        # tf odom -> base_link at the last stamp is the published pose.
        tf = self.tf_buffer.lookup_transform('odom', 'base_link', last.header.stamp, rospy.Duration(2.0))
        self.assertAlmostEqual(tf.transform.translation.x, last.pose.pose.position.x, places=6)
        self.assertAlmostEqual(tf.transform.translation.y, last.pose.pose.position.y, places=6)
        # vo/info of the last frame: tracked, with matches and inliers.
        with self.lock:
            info = [i for i in self.infos if i.header.stamp == last.header.stamp][-1]
        values = {kv.key: kv.value for kv in info.status[0].values}
        self.assertEqual(values['lost'], 'false')
        self.assertGreater(int(values['inliers']), 25, str(values))
        self.assertGreaterEqual(int(values['matches']), int(values['inliers']))
        self.assertGreater(float(values['ms']), 0.0)

    def test_2_wrong_encoding_then_reset(self):
        t0 = self.stamp0 + rospy.Duration(100.0)
        bad = np.zeros((H, W), np.float32)
        self.publish(0, t0, encoding='32FC1', left=bad.view(np.uint8).reshape(H, W * 4),
                     right=bad.view(np.uint8).reshape(H, W * 4))
        self.assertIsNone(self.wait_odometry(t0, timeout=2.0))
        deadline = rospy.Time.now() + rospy.Duration(5)
        found = False
        while not found and rospy.Time.now() < deadline:
            with self.lock:
                found = any('32FC1' in l.msg and 'encoding' in l.msg for l in self.logs)
            rospy.sleep(0.05)
        self.assertTrue(found, 'no clear error naming the wrong encoding on /rosout')
        # The node still runs: reset, then a frame starts again at the odom origin.
        rospy.wait_for_service('visual_odometry/reset', timeout=10)
        self.assertTrue(rospy.ServiceProxy('visual_odometry/reset', Trigger)().success)
        stamp = t0 + rospy.Duration(0.1)
        self.publish(5, stamp)
        odom = self.wait_odometry(stamp)
        self.assertIsNotNone(odom, 'the node stopped after the bad frame')
        self.assertAlmostEqual(odom.pose.pose.position.x, 0.0, places=9)
        stamp2 = stamp + rospy.Duration(0.1)
        self.publish(6, stamp2)
        odom2 = self.wait_odometry(stamp2)
        self.assertAlmostEqual(odom2.pose.pose.position.x, STEP_M, delta=0.03)

    def test_3_time_jump_resets_and_odom_stays_continuous(self):
        t0 = self.stamp0 + rospy.Duration(200.0)
        odoms = []
        for k, dt in ((0, 0.0), (1, 0.1), (2, 5.0)):  # 4.9 s gap > max_time_jump
            stamp = t0 + rospy.Duration(dt)
            self.publish(k, stamp)
            odoms.append(self.wait_odometry(stamp))
            self.assertIsNotNone(odoms[-1])
        before, after = odoms[1], odoms[2]
        # The odometry restarted (the twist is unknown: -1 on the diagonal), from where odom was
        # (REP 105: odom is continuous), not from the origin.
        self.assertEqual([after.twist.covariance[7 * i] for i in range(6)], [-1.0] * 6)
        self.assertGreater(before.twist.covariance[0], 0.0)
        self.assertAlmostEqual(after.pose.pose.position.x, before.pose.pose.position.x, places=6)
        self.assertAlmostEqual(after.pose.pose.position.y, before.pose.pose.position.y, places=6)
        self.assertAlmostEqual(before.pose.pose.position.x - odoms[0].pose.pose.position.x, STEP_M, delta=0.03)

    def test_4_unrectified_pair_warns(self):
        t0 = self.stamp0 + rospy.Duration(300.0)
        for k in range(3):
            R, t = camera_pose(k)
            left = render(self.tex, R, t)
            right = render(self.tex, R, t + R @ np.array([BASELINE, 0, 0]))
            right = np.roll(right, 6, axis=0)  # 6 rows of vertical misalignment
            stamp = t0 + rospy.Duration(0.1 * k)
            self.publish(k, stamp, left=left, right=right)
            self.assertIsNotNone(self.wait_odometry(stamp), 'the node stopped on an unrectified pair')
        with self.lock:
            warned = [l.msg for l in self.logs if 'rectified' in l.msg and l.level == Log.WARN]
        self.assertTrue(warned, 'no warning about an unrectified pair on /rosout')
        self.assertIn('6.0 px', warned[0])


if __name__ == '__main__':
    rostest.rosrun('satloc', 'visual_odometry_synthetic', VisualOdometryTest)
