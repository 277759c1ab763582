#!/usr/bin/python3
"""rostest: stereo_depth + topview_builder on the ci_small simulated drive.

The first frames of DATASET/drive.bag are played in lockstep (each pair waits for its
topview/grid). odom -> base_link is the ground-truth pose, so the accumulated views can be
checked against the dataset's own map bundle:
- frames and stamps: every output is in base_link, at its image's stamp, on the grid of
  config/topview_builder.yaml (0.25 m cells, x -10..40 m, y -10..10 m);
- the road mask: placed at the true pose, the view's dark asphalt between the bright kerbs
  lines up with DATASET/map/road.png across the road (the best lateral shift is 0 +- 1 cell),
  where the view mirrored left/right does not;
- the features (the same operator as map_server's) on the road are its painted centre line;
- bad input (an empty cloud, an all-NaN cloud, an unknown frame, no odom pose, a step back in
  time) gets its own message naming the problem, and the node keeps publishing.
"""
import os
import sys
import threading
import time
import unittest

import cv2
import numpy as np
import rosbag
import rospy
import rostest
import tf2_ros
import yaml
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image, PointCloud2, PointField

IMAGES = ['stereo/left/image_rect', 'stereo/right/image_rect', 'stereo/left/camera_info',
          'stereo/right/camera_info']
FRAMES = 30          # frames of the drive played
CHECK_FROM = 8       # frames from which the view counts as accumulated
RES = 0.25


def yaw_of(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def grid_array(msg):
    """OccupancyGrid data as a (height, width) int array, row 0 = the grid's origin row."""
    return np.array(msg.data, np.int16).reshape(msg.info.height, msg.info.width)


class RoadMask:
    """DATASET/map/road.png as a float image (1 = road) with its placement in map."""

    def __init__(self, bundle):
        with open(os.path.join(bundle, 'map.yaml')) as f:
            meta = yaml.safe_load(f)
        img = cv2.imread(os.path.join(bundle, meta['road']), cv2.IMREAD_GRAYSCALE)
        road = img < 128 if not meta.get('road_negate', False) else img >= 128
        self.road = road.astype(np.float32)
        self.res = float(meta['resolution'])
        self.x0, self.y0 = float(meta['origin'][0]), float(meta['origin'][1])

    def sample(self, mx, my):
        """Bilinear road value at map points (arrays of equal shape)."""
        col = (mx - self.x0) / self.res - 0.5
        row = self.road.shape[0] - (my - self.y0) / self.res - 0.5
        return cv2.remap(self.road, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def cell_centres(info, lateral_shift=0):
    """base_link x, y of each cell centre, the rows shifted by `lateral_shift` cells."""
    cols, rows = np.meshgrid(np.arange(info.width), np.arange(info.height))
    x = info.origin.position.x + (cols + 0.5) * info.resolution
    y = info.origin.position.y + (rows + 0.5 + lateral_shift) * info.resolution
    return x, y


def road_in_view(road, info, pose, lateral_shift=0):
    x, y = cell_centres(info, lateral_shift)
    px, py, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    return road.sample(px + c * x - s * y, py + s * x + c * y)


def ncc(a, b):
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / max(np.sqrt((a * a).sum() * (b * b).sum()), 1e-12))


def lateral_fit(grey, known, road, info, pose, mirror=False, shifts=range(-12, 13)):
    """Best lateral shift (cells) of the road mask against the view's darkness, and its NCC.
    Only the known cells within 20 m ahead and 6 m to each side count (the road and kerbs)."""
    x, y = cell_centres(info)
    box = known & (x > 0) & (x < 20) & (np.abs(y) < 6)
    g = grey[::-1] if mirror else grey
    box = box[::-1] if mirror else box
    darkness = 100.0 - g[box].astype(np.float64)
    scores = {d: ncc(darkness, road_in_view(road, info, pose, d)[box]) for d in shifts}
    best = max(scores, key=scores.get)
    return best, scores[best]


def centre_line_features(features, road, info):
    """(features within 0.5 m of the road's centre line, features on the road), 3 to 20 m ahead.

    ci_small's two-lane roads carry one painted line, in their middle: in each column of
    the view where the road mask is one run 5 to 9 m wide, the line is that run's centre."""
    x, y = cell_centres(info)
    near = total = 0
    for c in np.flatnonzero((x[0] > 3) & (x[0] < 20)):
        rows = np.flatnonzero(road[:, c])
        if len(rows) == 0 or rows[-1] - rows[0] + 1 != len(rows) or not 5 <= len(rows) * info.resolution <= 9:
            continue
        centre = y[rows, c].mean()
        on = rows[features[rows, c]]
        total += len(on)
        near += int(np.sum(np.abs(y[on, c] - centre) <= 0.5))
    return near, total


class TopviewBuilderCiSmall(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_topview_builder', anonymous=True)
        self.dataset = rospy.get_param('~dataset')
        self.lock = threading.Lock()
        self.grids, self.features, self.images, self.logs = {}, {}, {}, []
        rospy.Subscriber('topview/grid', OccupancyGrid, self.keep(self.grids))
        rospy.Subscriber('topview/features', OccupancyGrid, self.keep(self.features))
        rospy.Subscriber('topview/image', Image, self.keep(self.images))
        rospy.Subscriber('/rosout', Log, self.on_log)
        self.tf = tf2_ros.TransformBroadcaster()
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.cloud_pub = rospy.Publisher('stereo/points2', PointCloud2, queue_size=5)

    def keep(self, store):
        def callback(msg):
            with self.lock:
                store[msg.header.stamp] = msg
        return callback

    def on_log(self, msg):
        # As a nodelet the messages come from the manager's node: match their own prefix.
        if msg.msg.startswith('topview_builder:'):
            with self.lock:
                self.logs.append(msg.msg)

    def cloud_publisher_registered(self):
        """True once a node other than this test publishes stereo/points2 (stereo_depth)."""
        import rosgraph
        publishers, _, _ = rosgraph.Master(rospy.get_name()).getSystemState()
        topic = rospy.resolve_name('stereo/points2')
        return any(t == topic and set(nodes) - {rospy.get_name()} for t, nodes in publishers)

    def send_odom(self, stamp, pose):
        t = TransformStamped()
        t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, 'odom', 'base_link'
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = pose[0]
        (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
         t.transform.rotation.w) = pose[1]
        self.tf.sendTransform(t)

    def wait_for(self, store, stamp, timeout=10.0):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                if stamp in store:
                    return store[stamp]
            rospy.sleep(0.005)
        return None

    def wait_log(self, text, timeout=5.0):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                if any(text in m for m in self.logs):
                    return True
            rospy.sleep(0.05)
        return False

    def read_drive(self):
        bag = rosbag.Bag(os.path.join(self.dataset, 'drive.bag'))
        static = [tf for _, m, _ in bag.read_messages(topics=['/tf_static', 'tf_static']) for tf in m.transforms]
        self.assertTrue(static, 'drive.bag has no /tf_static')
        frames, poses = {}, {}
        for topic, msg, _ in bag.read_messages(topics=IMAGES + ['ground_truth/odom', '/ground_truth/odom']):
            name = topic.lstrip('/')
            if name == 'ground_truth/odom':
                p = msg.pose.pose
                poses[msg.header.stamp] = ((p.position.x, p.position.y, p.position.z),
                                           (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
            else:
                frames.setdefault(msg.header.stamp, {})[name] = msg
        bag.close()
        stamps = sorted(s for s, f in frames.items() if len(f) == 4 and s in poses)[:FRAMES]
        self.assertEqual(len(stamps), FRAMES, 'drive.bag has fewer than %d complete frames' % FRAMES)
        return static, frames, poses, stamps

    def play(self, static, frames, poses, stamps):
        self.static_tf.sendTransform(static)
        pubs = {t: rospy.Publisher(t, type(frames[stamps[0]][t]), queue_size=4) for t in IMAGES}
        deadline = time.time() + 30
        while (any(p.get_num_connections() == 0 for p in pubs.values())
               or self.cloud_pub.get_num_connections() == 0 or not self.cloud_publisher_registered()) \
                and time.time() < deadline:
            rospy.sleep(0.1)
        rospy.sleep(1.0)  # stereo_depth -> topview_builder: registered; let the connection settle
        for stamp in stamps:
            self.send_odom(stamp, poses[stamp])
            for name in IMAGES:
                pubs[name].publish(frames[stamp][name])
            self.assertIsNotNone(self.wait_for(self.grids, stamp),
                                 'no topview/grid for the frame at %.3f' % stamp.to_sec())
        self.wait_for(self.images, stamps[-1], 2.0)

    def check_layout(self, stamps):
        for stamp in stamps:
            grid = self.grids[stamp]
            features = self.wait_for(self.features, stamp, 2.0)
            image = self.wait_for(self.images, stamp, 2.0)
            self.assertIsNotNone(features, 'no topview/features at %.3f' % stamp.to_sec())
            self.assertIsNotNone(image, 'no topview/image at %.3f' % stamp.to_sec())
            for msg in (grid, features):
                self.assertEqual(msg.header.frame_id, 'base_link')
                self.assertAlmostEqual(msg.info.resolution, RES, places=5)
                self.assertEqual((msg.info.width, msg.info.height), (200, 80))
                self.assertAlmostEqual(msg.info.origin.position.x, -10.0, places=5)
                self.assertAlmostEqual(msg.info.origin.position.y, -10.0, places=5)
            self.assertEqual(image.header.frame_id, 'base_link')
            self.assertEqual((image.width, image.height, image.encoding), (200, 80, 'bgr8'))
            g, f = grid_array(grid), grid_array(features)
            self.assertTrue(np.all((g >= -1) & (g <= 100)))
            self.assertTrue(set(np.unique(f)) <= {-1, 0, 100}, np.unique(f))
            np.testing.assert_array_equal(g < 0, f < 0, 'grid and features differ in their unknown cells')
            # The image shows the same cells with row 0 the largest y (the far left).
            black = np.frombuffer(image.data, np.uint8).reshape(80, 200, 3).max(axis=2) == 0
            self.assertLess(np.mean(black[::-1] & (g >= 0)), 0.01)

    def check_against_road(self, poses, stamps):
        road = RoadMask(os.path.join(self.dataset, 'map'))
        shifts, mirrored, on_line, counts, coverage = [], [], [], [], []
        for stamp in stamps[CHECK_FROM:]:
            grid, features = self.grids[stamp], self.features[stamp]
            (px, py, _), q = poses[stamp]
            pose = (px, py, yaw_of(type('Q', (), dict(zip('xyzw', q)))))
            g = grid_array(grid)
            known = g >= 0
            best, score = lateral_fit(g, known, road, grid.info, pose)
            score_mirror = lateral_fit(g, known, road, grid.info, pose, mirror=True, shifts=[0])[1]
            shifts.append(best)
            mirrored.append(score - score_mirror)
            feat = grid_array(features) == 100
            near, total = centre_line_features(feat, road_in_view(road, grid.info, pose) > 0.5, grid.info)
            counts.append(total)
            if total:
                on_line.append(near / total)
            x, y = cell_centres(grid.info)
            ahead = (x > 0) & (x < 20) & (np.abs(y) < 4)
            coverage.append(float(known[ahead].mean()))
            dump = os.environ.get('SATLOC_TOPVIEW_DUMP', '')  # a folder for the views, to look at
            if dump:
                os.makedirs(dump, exist_ok=True)
                cv2.imwrite(os.path.join(dump, '%.1f.png' % stamp.to_sec()), np.vstack(
                    [np.clip(g, 0, 100)[::-1] * 2.55, feat[::-1] * 255.0]))
        print('topview_builder ci_small: lateral shifts %s, NCC margin over the mirrored view %.2f (min), '
              'road features per view %s, share on the centre line %s, coverage 20 m x 8 m ahead %.3f (median)'
              % (shifts, min(mirrored), counts, np.round(on_line, 2).tolist(), np.median(coverage)),
              file=sys.stderr)
        self.assertLessEqual(np.median(np.abs(shifts)), 1)
        self.assertLessEqual(max(np.abs(shifts)), 2)
        self.assertGreater(min(mirrored), 0.1, 'the view mirrored left/right fits the road as well')
        self.assertGreaterEqual(np.median(counts), 20, 'the painted centre line is not among the features')
        # On the feasible ci_small drive the shares were 0.68-0.88 in most views (median 0.79 over all),
        # and 0.32-0.47 in the last three, with a car on the road ahead (its outline's features).
        self.assertGreaterEqual(np.median(on_line), 0.75, 'the features on the road are not its centre line')
        self.assertGreaterEqual(np.median(coverage), 0.9)

    def check_bad_input(self, stamp, pose):
        def cloud(stamp, frame, points):
            msg = PointCloud2()
            msg.header.stamp, msg.header.frame_id = stamp, frame
            msg.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate('xyz')]
            msg.point_step, msg.height, msg.width = 12, 1, len(points)
            msg.row_step = 12 * len(points)
            msg.is_dense = True
            msg.data = np.asarray(points, np.float32).reshape(-1, 3).tobytes()
            return msg
        ground = [(0.1 * i, 1.7, 5.05 + 0.1 * k) for k in range(100) for i in range(-10, 11)]
        cases = [('empty', [], 'stereo_left_optical', 'is an empty cloud', True),
                 ('nan', [(np.nan,) * 3] * 50, 'stereo_left_optical', 'NaN or infinite', True),
                 ('no extrinsics', ground, 'nowhere', 'no tf base_link <- nowhere', False),
                 ('no pose', ground, 'stereo_left_optical', 'no tf odom <- base_link', True)]
        for name, points, frame, text, published in cases:
            stamp += rospy.Duration(0.1)
            if name != 'no pose':
                self.send_odom(stamp, pose)
            self.cloud_pub.publish(cloud(stamp, frame, points))
            got = self.wait_for(self.grids, stamp, 3.0)
            self.assertTrue(self.wait_log(text), '%s: no message containing %r in %s' % (name, text, self.logs))
            if published:
                self.assertIsNotNone(got, '%s: no topview/grid published' % name)
            else:
                self.assertIsNone(got, '%s: a grid was published' % name)
        back = stamp - rospy.Duration(5.0)
        self.send_odom(back, pose)
        self.cloud_pub.publish(cloud(back, 'stereo_left_optical', ground))
        self.assertTrue(self.wait_log('time jumped'), 'no message for the step back in time')
        grid = self.wait_for(self.grids, back, 3.0)
        self.assertIsNotNone(grid, 'no grid after the step back in time: the node died?')
        # The ground strip 5-15 m ahead of the camera, 1 m either side of it, alone.
        known = grid_array(grid) >= 0
        x, y = cell_centres(grid.info)
        self.assertTrue(np.all(known[(x > 5.2) & (x < 14.7) & (np.abs(y) < 0.9)]))
        self.assertFalse(np.any(known[(x < 4.9) | (x > 15.1) | (np.abs(y) > 1.3)]))

    def test_drive(self):
        static, frames, poses, stamps = self.read_drive()
        self.play(static, frames, poses, stamps)
        self.check_layout(stamps)
        self.check_against_road(poses, stamps)
        self.check_bad_input(stamps[-1], poses[stamps[-1]])


if __name__ == '__main__':
    rostest.rosrun('satloc', 'topview_builder_ci_small', TopviewBuilderCiSmall)
