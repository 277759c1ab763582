#!/usr/bin/python3
"""rostest: map_server publishes the Vegas bundle's layers with OccupancyGrid conventions."""
import os
import subprocess
import tempfile
import unittest

import cv2
import numpy as np
import rospy
import rostest
import yaml
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger


def grid_image(msg):
    """OccupancyGrid data as an image: row 0 at the top (north), so grid rows are flipped."""
    return np.flipud(np.array(msg.data, dtype=np.int8).reshape(msg.info.height, msg.info.width))


class MapServerLayers(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node('test_map_server')
        cls.bundle = rospy.get_param('~bundle')
        with open(os.path.join(cls.bundle, 'map.yaml')) as f:
            cls.meta = yaml.safe_load(f)
        cls.satellite = cv2.imread(os.path.join(cls.bundle, cls.meta['satellite']), cv2.IMREAD_UNCHANGED)
        cls.road = cv2.imread(os.path.join(cls.bundle, cls.meta['road']), cv2.IMREAD_GRAYSCALE)
        cls.sat_msg = rospy.wait_for_message('map/satellite', OccupancyGrid, timeout=60)
        cls.road_msg = rospy.wait_for_message('map/road', OccupancyGrid, timeout=10)
        cls.image_msg = rospy.wait_for_message('map/satellite_image', Image, timeout=10)
        cls.layers = {name: rospy.wait_for_message('map/' + name, OccupancyGrid, timeout=10)
                      for name in ('satellite_features', 'satellite_features_distance', 'road_likelihood')}

    def check_metadata(self, msg):
        h, w = self.satellite.shape[:2]
        self.assertEqual(msg.header.frame_id, 'map')
        self.assertEqual((msg.info.width, msg.info.height), (w, h))
        self.assertAlmostEqual(msg.info.resolution, self.meta['resolution'], places=6)
        self.assertAlmostEqual(msg.info.origin.position.x, self.meta['origin'][0], places=6)
        self.assertAlmostEqual(msg.info.origin.position.y, self.meta['origin'][1], places=6)
        self.assertEqual(msg.info.origin.orientation.w, 1.0)
        self.assertEqual(len(msg.data), w * h)
        data = np.array(msg.data, dtype=np.int8)
        self.assertTrue(np.all((data >= -1) & (data <= 100)))

    def test_satellite_layer(self):
        self.check_metadata(self.sat_msg)
        layer = grid_image(self.sat_msg)
        bgr = self.satellite[:, :, :3]
        valid = self.satellite[:, :, 3] > 0 if self.satellite.shape[2] == 4 else np.ones(bgr.shape[:2], bool)
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(float)
        expected = np.round(grey * 100.0 / 255.0)
        diff = np.abs(layer[valid].astype(float) - expected[valid])
        self.assertLessEqual(diff.max(), 1.0)
        self.assertTrue(np.all(layer[~valid] == -1))
        self.assertGreater(valid.mean(), 0.9)

    def test_road_layer(self):
        self.check_metadata(self.road_msg)
        layer = grid_image(self.road_msg)
        is_road = self.road < 128
        self.assertGreater(is_road.sum(), 1000)
        np.testing.assert_array_equal(layer == 100, is_road)

    def test_feature_layers(self):
        for msg in self.layers.values():
            self.check_metadata(msg)
        features = grid_image(self.layers['satellite_features'])
        self.assertTrue(set(np.unique(features)) <= {-1, 0, 100})
        on = features == 100
        self.assertGreater(on.sum(), 500)  # Vegas has lane lines and crosswalks
        # Features lie on the road, within the region margin (1.5 m = 6 px) of the mask.
        road = (self.road < 128).astype(np.uint8)
        dist_px = cv2.distanceTransform(1 - road, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        self.assertLessEqual(dist_px[on].max(), 6.0 + 1.0)
        # The distance layer is 0 on the features and grows away from them.
        distance = grid_image(self.layers['satellite_features_distance'])
        self.assertTrue(np.all(distance[on] == 0))
        truth = cv2.distanceTransform((~on).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        dmax = rospy.get_param('/map_server/distance_max_m')
        expected = np.round(np.minimum(truth * self.meta['resolution'], dmax) * 100.0 / dmax)
        known = distance >= 0
        self.assertLessEqual(np.abs(distance[known] - expected[known]).max(), 1.0)
        likelihood = grid_image(self.layers['road_likelihood'])
        self.assertTrue(np.all(likelihood[self.road < 128] == 100))
        self.assertTrue(np.all(likelihood[dist_px > 40] < 5))  # 10 m off the road

    def test_previews(self):
        msg = rospy.wait_for_message('map/preview/satellite', OccupancyGrid, timeout=10)
        self.assertAlmostEqual(msg.info.resolution, 2 * self.meta['resolution'], places=6)
        h, w = self.satellite.shape[:2]
        self.assertEqual((msg.info.width, msg.info.height), (w // 2, h // 2))
        self.assertAlmostEqual(msg.info.origin.position.x, self.meta['origin'][0], places=6)
        self.assertAlmostEqual(msg.info.origin.position.y, self.meta['origin'][1], places=6)

    def test_satellite_image(self):
        msg = self.image_msg
        self.assertEqual(msg.header.frame_id, 'map')
        self.assertEqual(msg.encoding, 'bgr8')
        h, w = self.satellite.shape[:2]
        self.assertEqual((msg.width, msg.height), (w, h))
        image = np.frombuffer(msg.data, np.uint8).reshape(h, msg.step)[:, :w * 3].reshape(h, w, 3)
        np.testing.assert_array_equal(image, self.satellite[:, :, :3])

    def test_reload_service(self):
        rospy.wait_for_service('map_server/reload', timeout=10)
        reply = rospy.ServiceProxy('map_server/reload', Trigger)()
        self.assertTrue(reply.success, reply.message)

    def run_bad(self, bundle):
        """Starts a second map_server on a bad bundle; returns (exit code, output)."""
        proc = subprocess.run(['rosrun', 'satloc', 'map_server', '__name:=bad_map_server', '_map:=' + bundle],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60, text=True)
        return proc.returncode, proc.stdout

    def test_missing_bundle_is_a_clear_error(self):
        code, out = self.run_bad('/nonexistent/bundle')
        self.assertEqual(code, 1)
        self.assertIn('/nonexistent/bundle: no such file', out)
        self.assertNotIn('terminate called', out)

    def test_corrupt_bundle_is_a_clear_error(self):
        with tempfile.TemporaryDirectory() as tmp:
            with open(os.path.join(self.bundle, self.meta['satellite']), 'rb') as f:
                png = f.read()
            with open(os.path.join(tmp, 'satellite.png'), 'wb') as f:
                f.write(png[:len(png) // 3])
            with open(os.path.join(tmp, 'map.yaml'), 'w') as f:
                yaml.safe_dump(dict(self.meta, satellite='satellite.png', road=None), f)
            code, out = self.run_bad(tmp)
        self.assertEqual(code, 1)
        self.assertIn('satellite.png: corrupt or truncated', out)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'map_server_layers', MapServerLayers)
