#!/usr/bin/python3
"""rostest: pf_localizer's noise and weights change at run time through dynamic_reconfigure.

Known answers: pf/info first reports config/pf_localizer.yaml's values; after a reconfigure
the next frames report the new ones; and with no map and the VO factor off (all weights equal:
with vo_weight 1 resampling keeps the particles whose speed noise is small) and vo_gain_v = 1,
each frame adds independent along-track noise dt * sigma_v, so after n frames the particles'
x spread is sqrt(s0^2 + n (dt sigma_v)^2): the new sigma's, not the old one's. Each particle's
VO scale factor s (std dev sigma_vo_scale_init about 1, a negligible walk) also moves it by s d
after a distance d, which adds sigma_vo_scale_init^2 (d1^2 - d0^2) to the variance; but only
when s is spread from the start (vo_scale_start_sigma 0): otherwise s waits for a cloud within
vo_scale_start_sigma, and with no map the 5 m start cloud never gets there, so s stays 1.
"""
import math
import threading
import unittest

import rospy
import rostest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from dynamic_reconfigure.client import Client
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
import rospkg

SPEED = 10.0  # m/s, straight along x


class PfReconfigure(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_pf_localizer_reconfigure')
        self.cond = threading.Condition()
        self.info = {}
        self.spread = {}
        self.pub = rospy.Publisher('vo/odometry', Odometry, queue_size=50)
        rospy.Subscriber('pf/info', DiagnosticArray, self.on_info)
        rospy.Subscriber('pf/particles', PoseArray, self.on_particles)
        self.frame = 0
        path = rospkg.RosPack().get_path('satloc') + '/config/pf_localizer.yaml'
        with open(path, encoding='utf-8') as f:
            self.config = yaml.safe_load(f)

    def on_info(self, msg):
        with self.cond:
            values = {kv.key: kv.value for kv in msg.status[0].values}
            self.info[round(msg.header.stamp.to_sec(), 3)] = values
            self.cond.notify_all()

    def on_particles(self, msg):
        xs = [p.position.x for p in msg.poses]
        mean = sum(xs) / len(xs)
        with self.cond:
            self.spread[round(msg.header.stamp.to_sec(), 3)] = math.sqrt(sum((x - mean) ** 2 for x in xs) / len(xs))

    def step(self):
        """Publishes the next VO frame and waits for its pf/info."""
        self.frame += 1
        t = 100.0 + 0.1 * self.frame
        msg = Odometry()
        msg.header.stamp = rospy.Time.from_sec(t)
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        msg.pose.pose.position.x = SPEED * 0.1 * self.frame
        msg.pose.pose.orientation.w = 1.0
        self.pub.publish(msg)
        key = round(t, 3)
        with self.cond:
            self.assertTrue(self.cond.wait_for(lambda: key in self.info, 10.0), 'no pf/info for frame %d' % self.frame)
            return self.info[key], key

    def test_reconfigure_changes_the_filter(self):
        deadline = rospy.Time.now() + rospy.Duration(10.0)
        while self.pub.get_num_connections() == 0 and rospy.Time.now() < deadline:
            rospy.sleep(0.05)
        self.frame = 0
        for _ in range(6):
            info, key = self.step()
        self.assertAlmostEqual(float(info['sigma_v_mps']), self.config['sigma_v_mps'], places=5)
        self.assertAlmostEqual(float(info['s_I']), self.config['s_I'], places=5)
        rospy.sleep(0.3)
        before = self.spread.get(key)
        self.assertIsNotNone(before, 'no pf/particles for frame %d' % self.frame)

        client = Client('pf_localizer', timeout=10.0)
        applied = client.update_configuration({'sigma_v_mps': 8.0, 'vo_gain_v': 1.0, 'chamfer_weight': 0.0,
                                               'vo_weight': 0.0})
        self.assertAlmostEqual(applied['sigma_v_mps'], 8.0)
        frames = 20
        for _ in range(frames):
            info, key = self.step()
        self.assertAlmostEqual(float(info['sigma_v_mps']), 8.0, places=5)
        self.assertAlmostEqual(float(info['chamfer_weight']), 0.0, places=5)
        self.assertEqual(info.get('resampled'), 'false')
        rospy.sleep(0.3)
        d0, d1 = SPEED * 0.1 * (self.frame - frames), SPEED * 0.1 * self.frame
        spread_from_start = self.config.get('vo_scale_start_sigma', 0.0) <= 0.0
        scale = self.config.get('sigma_vo_scale_init', 0.0) ** 2 * (d1 ** 2 - d0 ** 2) if spread_from_start else 0.0
        expected = math.sqrt(before ** 2 + frames * (0.1 * 8.0) ** 2 + scale)
        old = math.sqrt(before ** 2 + frames * (0.1 * self.config['sigma_v_mps']) ** 2 + scale)
        self.assertGreater(expected - old, 0.5)
        self.assertAlmostEqual(self.spread[key], expected, delta=0.1 * expected)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'pf_localizer_reconfigure', PfReconfigure)
