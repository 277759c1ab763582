#!/usr/bin/python3
"""rostest: cloud_mapper on clouds with a known answer.

A latched 40 x 40 satellite grid (0.25 m, lower-left corner at (-5, -5)) and a green image
come first. Then two clouds in a camera frame 1 m above base_link, at map -> base_link
(1, 2, 0) and (2, 2, 0):
- cloud 1: the road at map (1.02, 2.02, 0), a car roof over it at z 1.0, a canopy at z 2.0,
  all in one 5 cm cell, and a far road point at (4.02, 2.02, 0);
- cloud 2: the road again at (1.03, 2.01, 0.02), which merges with the first road point.
So map/cloud (frame map) and the ~save PLY hold 4 clusters: the road (count 2, mean z 0.01),
roof and canopy apart, the far point; the overlay pixel of the road shows the road's colour
(the lowest z), not the roof's, and the rest of the overlay is the satellite's green.
Then bad clouds (an unknown frame, no x/y/z fields, NaNs) get messages naming the problem
and the node still answers ~save.
"""
import os
import struct
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import Image, PointCloud2, PointField
from std_srvs.srv import Trigger

RED, BLUE, WHITE, GREY = (255, 0, 0), (0, 0, 255), (255, 255, 255), (90, 90, 90)
PLY_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('red', 'u1'), ('green', 'u1'), ('blue', 'u1'),
                      ('count', '<u4')])


def make_cloud(stamp, frame, points, fields='xyzrgb'):
    """PointCloud2 of (x, y, z, (r, g, b)) tuples, float32 x y z and PCL-packed rgb."""
    msg = PointCloud2()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    names = ['x', 'y', 'z', 'rgb'] if fields == 'xyzrgb' else ['a', 'b', 'c', 'rgb']
    msg.fields = [PointField(n, 4 * i, PointField.FLOAT32, 1) for i, n in enumerate(names)]
    msg.point_step, msg.height, msg.width = 16, 1, len(points)
    msg.row_step = 16 * len(points)
    data = b''
    for x, y, z, (r, g, b) in points:
        data += struct.pack('<fffI', x, y, z, (r << 16) | (g << 8) | b)
    msg.data, msg.is_dense = data, False
    return msg


def transform(stamp, parent, child, xyz):
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
    t.transform.rotation.w = 1.0
    return t


def read_ply(path):
    with open(path, 'rb') as f:
        while f.readline().strip() != b'end_header':
            pass
        return np.fromfile(f, dtype=PLY_DTYPE)


class TestCloudMapper(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_cloud_mapper')
        cls.save_dir = rospy.get_param('~save_dir')
        cls.logs, cls.clouds, cls.infos = [], [], []
        rospy.Subscriber('/rosout', Log, lambda m: cls.logs.append(m.msg))
        rospy.Subscriber('map/cloud', PointCloud2, cls.clouds.append)
        rospy.Subscriber('cloud_mapper/info', DiagnosticArray, cls.infos.append)
        cls.tf = tf2_ros.TransformBroadcaster()
        cls.static_tf = tf2_ros.StaticTransformBroadcaster()
        cls.static_tf.sendTransform(transform(rospy.Time(0), 'base_link', 'cam', (0.0, 0.0, 1.0)))
        grid = OccupancyGrid()
        grid.header.frame_id = 'map'
        grid.info.resolution, grid.info.width, grid.info.height = 0.25, 40, 40
        grid.info.origin.position.x = grid.info.origin.position.y = -5.0
        grid.info.origin.orientation.w = 1.0
        grid.data = [0] * 1600
        cls.grid_pub = rospy.Publisher('map/satellite', OccupancyGrid, queue_size=1, latch=True)
        cls.grid_pub.publish(grid)
        image = Image(height=40, width=40, encoding='bgr8', step=120, data=bytes([0, 100, 0] * 1600))
        cls.image_pub = rospy.Publisher('map/satellite_image', Image, queue_size=1, latch=True)
        cls.image_pub.publish(image)
        cls.cloud_pub = rospy.Publisher('stereo/points2', PointCloud2, queue_size=10)
        rospy.wait_for_service('cloud_mapper/save', timeout=30)
        deadline = time.time() + 10
        while cls.cloud_pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)  # the latched map reaches the node
        stamp = rospy.Time.now()
        cls.stamps = [stamp, stamp + rospy.Duration(0.1)]
        cls.tf.sendTransform(transform(cls.stamps[0], 'map', 'base_link', (1.0, 2.0, 0.0)))
        cls.tf.sendTransform(transform(cls.stamps[1], 'map', 'base_link', (2.0, 2.0, 0.0)))
        time.sleep(0.5)
        # Camera = base_link + 1 m up, no rotation: a point (x, y, z) is base (x, y, z + 1).
        cls.cloud_pub.publish(make_cloud(cls.stamps[0], 'cam', [
            (0.02, 0.02, -1.0, RED), (0.021, 0.021, 0.0, WHITE), (0.02, 0.03, 1.0, BLUE), (3.02, 0.02, -1.0, GREY)]))
        cls.cloud_pub.publish(make_cloud(cls.stamps[1], 'cam', [(-0.97, 0.01, -0.98, RED)]))
        cls.wait(lambda: cls.infos and cls.value(cls.infos[-1], 'frames') == '2')

    @staticmethod
    def wait(condition, timeout=10.0):
        deadline = time.time() + timeout
        while not condition() and time.time() < deadline:
            time.sleep(0.05)
        return condition()

    @staticmethod
    def value(info, key):
        return {kv.key: kv.value for kv in info.status[0].values}.get(key)

    def check_clusters(self, xyz, count):
        order = np.lexsort((xyz[:, 2], np.round(xyz[:, 0])))  # the first cell bottom up, then the far point
        xyz, count = xyz[order], count[order]
        self.assertEqual(len(xyz), 4, xyz)
        road, roof, canopy, far = xyz
        # x and y are kept to 1/256 of the 5 cm cell (0.2 mm)
        np.testing.assert_allclose(road, [1.025, 2.015, 0.01], atol=3e-4)
        np.testing.assert_allclose(roof, [1.021, 2.021, 1.0], atol=3e-4)
        np.testing.assert_allclose(canopy, [1.02, 2.03, 2.0], atol=3e-4)
        np.testing.assert_allclose(far, [4.02, 2.02, 0.0], atol=3e-4)
        self.assertEqual(list(count), [2, 1, 1, 1])

    @staticmethod
    def points_in(msg):
        """The sum of the clusters' point counts of a map/cloud (its last field, uint32)."""
        return sum(struct.unpack_from('<I', bytes(msg.data), i * msg.point_step + 16)[0] for i in range(msg.width))

    def test_1_map_cloud_is_in_map_and_merged(self):
        # The map/cloud after both frames: 4 clusters of 5 points. The one after the first frame
        # also has 4 clusters, and can still be the latest when cloud_mapper/info says 2 frames
        # (it failed so once under make test's load).
        self.assertTrue(self.wait(lambda: self.clouds and self.clouds[-1].width == 4
                                  and self.points_in(self.clouds[-1]) == 5),
                        [(c.width, self.points_in(c)) for c in self.clouds])
        msg = self.clouds[-1]
        self.assertEqual(msg.header.frame_id, 'map')
        self.assertEqual([f.name for f in msg.fields], ['x', 'y', 'z', 'rgb', 'count'])
        rows = [struct.unpack_from('<fffII', bytes(msg.data), i * msg.point_step) for i in range(msg.width)]
        xyz = np.array([r[:3] for r in rows])
        self.check_clusters(xyz, np.array([r[4] for r in rows]))
        info = self.infos[-1]
        self.assertEqual(self.value(info, 'clusters'), '4')
        self.assertEqual(self.value(info, 'cells'), '2')

    def test_2_save_writes_the_ply_and_overlay(self):
        r = rospy.ServiceProxy('cloud_mapper/save', Trigger)()
        self.assertTrue(r.success, r.message)
        points = read_ply(os.path.join(self.save_dir, 'cloud.ply'))
        self.check_clusters(np.c_[points['x'], points['y'], points['z']], points['count'])
        road = points[np.argmin(np.abs(points['z'] - 0.01))]
        self.assertEqual((road['red'], road['green'], road['blue']), RED)
        overlay = cv2.imread(os.path.join(self.save_dir, 'overlay.png'))
        meta = yaml.safe_load(open(os.path.join(self.save_dir, 'overlay.yaml')))
        x0, y0, res = meta['origin'][0], meta['origin'][1], meta['resolution']
        self.assertAlmostEqual(res, 0.05)

        def pixel(x, y):
            return tuple(int(v) for v in overlay[overlay.shape[0] - 1 - int((y - y0) / res), int((x - x0) / res)])
        self.assertEqual(pixel(1.022, 2.022), (0, 0, 255))   # BGR of the red road: the lowest z wins over the roof
        self.assertEqual(pixel(4.02, 2.02), (90, 90, 90))    # the far road point
        self.assertEqual(pixel(3.5, 0.0), (0, 100, 0))       # elsewhere the satellite's green
        self.assertTrue(os.path.isfile(os.path.join(self.save_dir, 'overlay.pgw')))
        self.assertGreater(os.path.getsize(os.path.join(self.save_dir, 'cloud_grid.ply')), 0)

    def test_3_bad_clouds_are_named_and_survived(self):
        stamp = self.stamps[1] + rospy.Duration(0.1)
        self.cloud_pub.publish(make_cloud(stamp, 'nowhere', [(0, 0, 0, RED)]))
        self.assertTrue(self.wait(lambda: any('no tf map <- nowhere' in m for m in self.logs)), self.logs[-5:])
        self.cloud_pub.publish(make_cloud(stamp, 'cam', [(0, 0, 0, RED)], fields='abc'))
        self.assertTrue(self.wait(lambda: any('has no float32 x, y and z fields' in m for m in self.logs)))
        self.tf.sendTransform(transform(stamp, 'map', 'base_link', (2.0, 2.0, 0.0)))
        time.sleep(0.3)
        nan = float('nan')
        self.cloud_pub.publish(make_cloud(stamp, 'cam', [(nan, 0, 0, RED), (0, float('inf'), 0, RED)]))
        self.assertTrue(self.wait(lambda: any('2 of 2 points are NaN' in m for m in self.logs)), self.logs[-5:])
        self.assertTrue(self.wait(lambda: self.value(self.infos[-1], 'invalid_points') == '2'))
        self.assertEqual(self.value(self.infos[-1], 'clusters'), '4')
        self.assertTrue(rospy.ServiceProxy('cloud_mapper/save', Trigger)().success)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'cloud_mapper_known_clouds', TestCloudMapper)
