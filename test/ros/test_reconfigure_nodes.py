#!/usr/bin/python3
"""rostest: stereo_depth, topview_builder and visual_odometry change at run time through
dynamic_reconfigure, with a known effect on their outputs:
- stereo_depth max_depth 12 m: no point of stereo/points2 (left optical frame, z = depth) lies
  deeper; a max_depth below min_depth is refused and the server keeps the old value;
- topview_builder max_range_m 10 m, frames 1: no known cell of topview/grid lies more than 10 m
  ahead of base_link;
- visual_odometry min_inliers: the odometry restarts at the next pair (its twist covariance says
  "not available" once), and then goes on.
"""
import struct
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from dynamic_reconfigure.client import Client
from nav_msgs.msg import OccupancyGrid, Odometry
from sensor_msgs.msg import PointCloud2

SETTLE_S = 1.5  # after a change, outputs in flight may still be of the old parameters


def max_depth_of(cloud):
    """The largest z of a PointCloud2's float32 x, y, z points."""
    offset = {f.name: f.offset for f in cloud.fields}['z']
    data = np.frombuffer(cloud.data, dtype=np.uint8).reshape(-1, cloud.point_step)
    z = data[:, offset:offset + 4].copy().view(np.float32).ravel()
    z = z[np.isfinite(z)]
    return float(z.max()) if z.size else 0.0


def farthest_known_x(grid):
    """The largest x (m, in the grid's frame) of a known cell; the grid is axis-aligned."""
    cells = np.array(grid.data, dtype=np.int16).reshape(grid.info.height, grid.info.width)
    cols = np.nonzero((cells >= 0).any(axis=0))[0]
    if cols.size == 0:
        return None
    return grid.info.origin.position.x + (cols.max() + 1) * grid.info.resolution


class ReconfigureNodes(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_reconfigure_nodes')
        self.lock = threading.Lock()
        self.clouds, self.grids, self.odoms = [], [], []
        rospy.Subscriber('stereo/points2', PointCloud2, lambda m: self.keep(self.clouds, max_depth_of(m)), queue_size=5)
        rospy.Subscriber('topview/grid', OccupancyGrid, lambda m: self.keep(self.grids, farthest_known_x(m)),
                         queue_size=5)
        rospy.Subscriber('vo/odometry', Odometry, lambda m: self.keep(self.odoms, m.twist.covariance[0] == -1.0),
                         queue_size=20)

    def keep(self, where, value):
        with self.lock:
            where.append((time.time(), value))

    def since(self, where, t):
        with self.lock:
            return [v for (at, v) in where if at > t]

    def wait_for(self, where, t, count, timeout=60.0):
        deadline = time.time() + timeout
        while time.time() < deadline and len(self.since(where, t)) < count:
            time.sleep(0.1)
        values = self.since(where, t)
        self.assertGreaterEqual(len(values), count, 'too few messages after the change')
        return values

    def test_reconfigure(self):
        start = time.time()
        depths = self.wait_for(self.clouds, start, 5, timeout=120.0)
        self.assertGreater(max(depths), 15.0, 'ci_small sees deeper than 15 m with the default 40 m')
        ranges = [x for x in self.wait_for(self.grids, start, 5) if x is not None]
        self.assertGreater(max(ranges), 15.0)

        stereo = Client('stereo_depth', timeout=10.0)
        self.assertEqual(stereo.update_configuration({'max_depth': 12.0})['max_depth'], 12.0)
        changed = time.time() + SETTLE_S
        self.assertLessEqual(max(self.wait_for(self.clouds, changed, 5)), 12.0 + 1e-3)
        refused = stereo.update_configuration({'max_depth': 0.2})  # below min_depth 0.5
        self.assertEqual(refused['max_depth'], 12.0)

        topview = Client('topview_builder', timeout=10.0)
        topview.update_configuration({'max_range_m': 10.0, 'frames': 1})
        changed = time.time() + SETTLE_S
        ranges = [x for x in self.wait_for(self.grids, changed, 5) if x is not None]
        self.assertTrue(ranges)
        self.assertLessEqual(max(ranges), 10.0 + 0.5)  # a cell's far edge, rounded up

        odometry = Client('visual_odometry', timeout=10.0)
        before = time.time()
        self.assertEqual(sum(self.since(self.odoms, before - 3.0)), 0, 'no restart while nothing changes')
        odometry.update_configuration({'min_inliers': 13})
        restarts = self.wait_for(self.odoms, before, 10)
        self.assertEqual(sum(restarts), 1, 'the change restarts the odometry once')


if __name__ == '__main__':
    rostest.rosrun('satloc', 'reconfigure_nodes', ReconfigureNodes)
