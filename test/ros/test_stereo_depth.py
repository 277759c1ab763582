#!/usr/bin/python3
"""rostest: stereo_depth turns a short bag made from the real KITTI pair into a DisparityImage
and a PointCloud2, and reports bad input (a 16UC1 image, a size mismatch, an empty
camera_info) on /rosout while it keeps running."""
import os
import re
import struct
import tempfile
import threading
import time
import unittest

import cv2
import numpy as np
import rosbag
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from stereo_msgs.msg import DisparityImage

FX, FY, CX, CY, BF = 707.0912, 707.0912, 601.8873, 183.1104, 379.8145  # KITTI04-12.yaml
LEFT_FRAME, RIGHT_FRAME = 'stereo_left_optical', 'stereo_right_optical'
TOPICS = ['stereo/left/image_rect', 'stereo/right/image_rect',
          'stereo/left/camera_info', 'stereo/right/camera_info']


def image_msg(array, encoding, stamp, frame):
    msg = Image()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.height, msg.width = array.shape[:2]
    msg.encoding = encoding
    msg.step = array.strides[0]
    msg.data = array.tobytes()
    return msg


def info_msg(stamp, frame, width, height, tx):
    msg = CameraInfo()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.width, msg.height = width, height
    msg.K = [FX, 0, CX, 0, FY, CY, 0, 0, 1]
    msg.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    msg.P = [FX, 0, CX, tx, 0, FY, CY, 0, 0, 0, 1, 0]
    return msg


def make_bag(path, shared):
    """Six stamps: three bad pairs, then two rgb8 pairs and one mono8 pair of KITTI 06 frame 12.
    Returns the stamps of the good pairs."""
    folder = os.path.join(shared, 'kitti06_stereo')
    left = cv2.imread(os.path.join(folder, 'kitti06-12-color.png'))
    right = cv2.imread(os.path.join(folder, 'kitti06-12-R-color.png'))
    if left is None or right is None:
        raise unittest.SkipTest('real test data missing: %s' % folder)
    h, w = left.shape[:2]
    t0 = rospy.Time(1600000000)
    stamps = [t0 + rospy.Duration(0.1 * i) for i in range(6)]
    left_rgb, right_rgb = cv2.cvtColor(left, cv2.COLOR_BGR2RGB), cv2.cvtColor(right, cv2.COLOR_BGR2RGB)
    grey_l, grey_r = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY), cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
    frames = [
        (image_msg(grey_l.astype(np.uint16) * 256, '16UC1', stamps[0], LEFT_FRAME),
         image_msg(grey_r.astype(np.uint16) * 256, '16UC1', stamps[0], RIGHT_FRAME), True),
        (image_msg(left_rgb, 'rgb8', stamps[1], LEFT_FRAME),
         image_msg(np.ascontiguousarray(right_rgb[:, :1200]), 'rgb8', stamps[1], RIGHT_FRAME), True),
        (image_msg(left_rgb, 'rgb8', stamps[2], LEFT_FRAME),
         image_msg(right_rgb, 'rgb8', stamps[2], RIGHT_FRAME), False),  # empty camera_infos
        (image_msg(left_rgb, 'rgb8', stamps[3], LEFT_FRAME),
         image_msg(right_rgb, 'rgb8', stamps[3], RIGHT_FRAME), True),
        (image_msg(left_rgb, 'rgb8', stamps[4], LEFT_FRAME),
         image_msg(right_rgb, 'rgb8', stamps[4], RIGHT_FRAME), True),
        (image_msg(grey_l, 'mono8', stamps[5], LEFT_FRAME),
         image_msg(grey_r, 'mono8', stamps[5], RIGHT_FRAME), True),
    ]
    with rosbag.Bag(path, 'w', compression='lz4') as bag:
        for left_msg, right_msg, calibrated in frames:
            stamp = left_msg.header.stamp
            if calibrated:
                left_info = info_msg(stamp, LEFT_FRAME, w, h, 0.0)
                right_info = info_msg(stamp, RIGHT_FRAME, w, h, -BF)
            else:
                left_info, right_info = CameraInfo(), CameraInfo()
                left_info.header.stamp = right_info.header.stamp = stamp
            for topic, msg in zip(TOPICS, [left_msg, right_msg, left_info, right_info]):
                bag.write(topic, msg, stamp)
    return stamps[3:], left


class StereoDepthOutputs(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_stereo_depth')
        cls.tmp = tempfile.TemporaryDirectory()
        bag_path = os.path.join(cls.tmp.name, 'kitti_pair.bag')
        shared = os.environ.get('SATLOC_SHARED_DATA') or rospy.get_param('~shared')
        cls.good_stamps, cls.left_bgr = make_bag(bag_path, shared)
        cls.lock = threading.Lock()
        cls.disparities, cls.clouds, cls.logs, cls.statuses = {}, {}, [], []
        cls.pubs = {t: rospy.Publisher(t, CameraInfo if 'info' in t else Image, queue_size=10) for t in TOPICS}
        rospy.Subscriber('/rosout', Log, cls.on_log)
        rospy.Subscriber('/diagnostics', DiagnosticArray, cls.on_diagnostics)
        time.sleep(1.0)
        # Lazy: nothing listens to the outputs yet, so the node must not subscribe its inputs.
        cls.connections_before = sum(p.get_num_connections() for p in cls.pubs.values())
        rospy.Subscriber('stereo/disparity', DisparityImage, cls.on_disparity, queue_size=10)
        rospy.Subscriber('stereo/points2', PointCloud2, cls.on_cloud, queue_size=10)
        deadline = time.time() + 30
        while time.time() < deadline and not all(p.get_num_connections() for p in cls.pubs.values()):
            time.sleep(0.1)
        cls.connections_after = [p.get_num_connections() for p in cls.pubs.values()]
        cls.play(bag_path)
        deadline = time.time() + 60
        while time.time() < deadline and not (len(cls.disparities) >= 3 and len(cls.clouds) >= 3):
            time.sleep(0.1)
        time.sleep(1.0)  # anything late, such as an output for a bad pair, arrives now
        cls.check_missing_info = rospy.get_param('~check_missing_info', False)
        if cls.check_missing_info:
            cls.play_without_camera_info(bag_path, rospy.get_param('~missing_info_s', 3.0))

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    @classmethod
    def play(cls, bag_path):
        """Publishes the bag's messages in order, one stamp after the other (a lockstep play).
        With ~trailing_frame, the first (16UC1) set follows once more with a later stamp: an
        approximate synchronizer emits a set only when newer messages arrive, and this one
        gives no output of its own."""
        first = []
        with rosbag.Bag(bag_path) as bag:
            for topic, msg, _ in bag.read_messages():
                if len(first) < len(TOPICS):
                    first.append((topic, msg))
                cls.pubs[topic].publish(msg)
                if topic.endswith('right/camera_info'):
                    time.sleep(0.4)
        if rospy.get_param('~trailing_frame', False):
            for topic, msg in first:
                msg.header.stamp += rospy.Duration(10.0)
                cls.pubs[topic].publish(msg)

    @classmethod
    def play_without_camera_info(cls, bag_path, duration):
        """Publishes the last good image pair again and again, with new stamps but no camera_info."""
        with rosbag.Bag(bag_path) as bag:
            images = {t: m for t, m, _ in bag.read_messages(topics=TOPICS[:2])}
        stamp = rospy.Time(1700000000)
        end = time.time() + duration
        while time.time() < end:
            stamp += rospy.Duration(0.2)
            for topic, msg in images.items():
                msg.header.stamp = stamp
                cls.pubs[topic].publish(msg)
            time.sleep(0.2)

    @classmethod
    def on_log(cls, msg):
        with cls.lock:
            cls.logs.append(msg)

    @classmethod
    def on_diagnostics(cls, msg):
        with cls.lock:
            cls.statuses.extend(s for s in msg.status if 'stereo_depth' in s.name)

    @classmethod
    def on_disparity(cls, msg):
        with cls.lock:
            cls.disparities[msg.header.stamp] = msg

    @classmethod
    def on_cloud(cls, msg):
        with cls.lock:
            cls.clouds[msg.header.stamp] = msg

    def error_logs(self):
        with self.lock:
            return [m.msg for m in self.logs if m.level >= Log.ERROR and 'stereo_depth' in m.msg]

    def test_inputs_are_subscribed_lazily(self):
        self.assertEqual(self.connections_before, 0)
        self.assertTrue(all(c > 0 for c in self.connections_after), self.connections_after)

    def test_only_the_good_pairs_give_outputs(self):
        self.assertEqual(sorted(self.disparities), sorted(self.good_stamps))
        self.assertEqual(sorted(self.clouds), sorted(self.good_stamps))

    def test_disparity_image(self):
        self.assertTrue(self.disparities)
        for msg in self.disparities.values():
            self.assertEqual(msg.header.frame_id, LEFT_FRAME)
            self.assertEqual(msg.image.encoding, '32FC1')
            self.assertEqual((msg.image.width, msg.image.height), (1226, 370))
            self.assertAlmostEqual(msg.f, FX, places=3)
            self.assertAlmostEqual(msg.T, BF / FX, places=5)
            self.assertEqual(msg.min_disparity, 0.0)
            self.assertEqual(msg.max_disparity, 127.0)  # num_disparities 128 in the .test
            self.assertEqual(msg.valid_window.y_offset, 148)  # roi_top_fraction 0.4 (in the .test) of 370 rows
            self.assertEqual(msg.valid_window.height, 370 - 148)
            d = np.frombuffer(msg.image.data, np.float32).reshape(370, 1226)
            self.assertTrue(np.all(d[:148] < 0))  # above the region of interest: no disparity
            roi = d[148:]
            self.assertGreater(np.mean(roi >= 0), 0.8)
            self.assertLessEqual(roi.max(), 127.0)
            # The road 6 to 10 m ahead, straight below the principal point: d = bf / Z.
            v = int(round(CY + FY * 1.65 / 8.0))
            self.assertAlmostEqual(float(np.median(d[v, 560:640])), BF / 8.0, delta=0.15 * BF / 8.0)

    def test_point_cloud(self):
        self.assertTrue(self.clouds)
        for msg in self.clouds.values():
            self.assertEqual(msg.header.frame_id, LEFT_FRAME)
            self.assertEqual([(f.name, f.offset, f.datatype, f.count) for f in msg.fields],
                             [('x', 0, PointField.FLOAT32, 1), ('y', 4, PointField.FLOAT32, 1),
                              ('z', 8, PointField.FLOAT32, 1), ('rgb', 12, PointField.FLOAT32, 1)])
            self.assertEqual(msg.point_step, 16)
            self.assertEqual(msg.height, 1)
            self.assertGreater(msg.width, 100000)
            pts = np.frombuffer(msg.data, np.float32).reshape(-1, 4)
            xyz = pts[:, :3]
            self.assertTrue(np.all(np.isfinite(xyz)))
            self.assertTrue(np.all((xyz[:, 2] >= 0.5) & (xyz[:, 2] <= 40.0)))  # the YAML's range
            # The road ahead (|x| < 2 m, 6 to 15 m) lies about 1.65 m below the camera.
            road = xyz[(np.abs(xyz[:, 0]) < 2) & (xyz[:, 2] > 6) & (xyz[:, 2] < 15) & (xyz[:, 1] > 1)]
            self.assertGreater(len(road), 2000)
            self.assertAlmostEqual(float(np.median(road[:, 1])), 1.65, delta=0.15)

    def test_point_colours_come_from_the_left_image(self):
        msg = self.clouds.get(self.good_stamps[0])
        self.assertIsNotNone(msg)
        pts = np.frombuffer(msg.data, np.float32).reshape(-1, 4)[::97]
        packed = pts[:, 3].copy().view(np.uint32)
        rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=1)
        u = np.round(FX * pts[:, 0] / pts[:, 2] + CX).astype(int)
        v = np.round(FY * pts[:, 1] / pts[:, 2] + CY).astype(int)
        expected = self.left_bgr[v, u][:, ::-1]
        self.assertGreater(np.mean(np.all(rgb == expected, axis=1)), 0.99)
        self.assertGreater(len(np.unique(packed)), 1000)  # colour, not one grey

    def test_bad_input_is_reported(self):
        errors = self.error_logs()
        self.assertTrue(any("unsupported encoding '16UC1'" in e and 'stereo/left/image_rect' in e
                            for e in errors), errors)
        self.assertTrue(any('left and right images differ in size' in e for e in errors), errors)
        self.assertTrue(any('camera_info has no projection' in e for e in errors), errors)

    def test_refusals_and_rates_are_on_diagnostics(self):
        """diagnostic_updater's statuses under the node's name: the refused pairs (WARN, with the
        last reason) and the used ones, and the input's rate and stamps."""
        def counts():
            with self.lock:
                return [s for s in self.statuses if s.name.endswith('stereo_depth: processing')]
        deadline = time.time() + 5.0  # once a second: the status after the last pair may be on its way
        while time.time() < deadline and not any(
                int({kv.key: kv.value for kv in s.values}['processed']) >= 3 for s in counts()):
            time.sleep(0.2)
        with self.lock:
            statuses = list(self.statuses)
        processing = [s for s in statuses if s.name.endswith('stereo_depth: processing')]
        self.assertTrue(processing, [s.name for s in statuses])
        refused = [s for s in processing if s.level >= DiagnosticStatus.WARN and 'refused' in s.message]
        self.assertTrue(refused, [(s.level, s.message) for s in processing])
        # The counts only grow; the last status may be a second older than the last pair.
        counts = [{kv.key: kv.value for kv in s.values} for s in processing]
        self.assertGreaterEqual(max(int(c['processed']) for c in counts), 3, counts[-1])
        self.assertGreaterEqual(max(int(c['rejected']) for c in counts), 3, counts[-1])
        reasons = ("unsupported encoding", "differ in size", "camera_info has no projection")
        self.assertTrue(any(r in s.message for s in refused for r in reasons), [s.message for s in refused])
        names = set(s.name for s in statuses)
        self.assertTrue(any(n.endswith('stereo/left/image_rect rate') for n in names), names)
        self.assertTrue(any(n.endswith('stereo/left/image_rect stamps') for n in names), names)

    def test_a_range_short_of_the_nearest_ground_is_named(self):
        """With the camera's mount on tf (stereo_depth.test: 1.65 m high, 20 deg down), the node
        says once that 128 disparities do not reach the ground it sees, and how many would."""
        if not rospy.get_param('~expect_ground_warning', False):
            self.skipTest('~expect_ground_warning is false in this .test (no mount on tf)')
        pattern = re.compile(r'disparities up to (\d+) px reach down to ([\d.]+) m, but the camera '
                             r'\(1\.65 m above base_link, 20\.0 deg down\) sees the ground from ([\d.]+) m '
                             r'.* set ~num_disparities to (\d+) or more')
        with self.lock:
            found = [pattern.search(m.msg) for m in self.logs if m.level == Log.WARN and 'stereo_depth' in m.msg]
        found = [f for f in found if f]
        self.assertEqual(len(found), 1, 'once per calibration')
        disparities, reach, ground, needed = int(found[0][1]), float(found[0][2]), float(found[0][3]), int(found[0][4])
        self.assertEqual(disparities, 127)  # the largest of num_disparities 128
        self.assertGreater(reach, ground)
        self.assertTrue(needed > 128 and needed % 16 == 0 and needed * ground >= 127 * reach, needed)

    def test_missing_camera_info_is_reported(self):
        if not self.check_missing_info:
            self.skipTest('~check_missing_info is false in this .test')
        self.assertTrue(any('no camera_info on /stereo/left/camera_info' in e for e in self.error_logs()),
                        self.error_logs())


if __name__ == '__main__':
    rostest.rosrun('satloc', 'test_stereo_depth', StereoDepthOutputs)
