#!/usr/bin/python3
"""rostest: a global start whose first frame comes before the map starts at that frame.

On a large map pf_localizer can still be building its map when the first frame comes; its
global start then waits. Once the layers are in, it must start at the frame it waited on and
publish that frame's pose (a lockstep player waits for it: on a 5 km drawn world the run
failed with "no pf/pose for the frame at ..." while the node waited), then go on frame by
frame. The drive is ci_small, fed as in test_pf_localizer.py (drifted VO, top views cut from
the map's own satellite features); map_server's layers come on held/* and the test hands
them to pf_localizer only after the first frame.
"""
import os
import sys
import threading
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Log

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
from test_pf_localizer import PfLocalizerCiSmall, TopViewCutter, drifted_odometry, read_gt  # noqa: E402

LAYERS = ('road_likelihood', 'satellite_features_distance', 'road')
NODE = '/pf_localizer'


class PfLocalizerGlobalWait(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_pf_localizer_global_wait')
        self.cond = threading.Condition()
        self.poses, self.logs = {}, []
        rospy.Subscriber('pf/pose', PoseWithCovarianceStamped, self.on_pose)
        rospy.Subscriber('/rosout', Log, self.on_log)

    def on_pose(self, msg):
        with self.cond:
            self.poses[round(msg.header.stamp.to_sec(), 3)] = msg
            self.cond.notify_all()

    def on_log(self, msg):
        if msg.name == NODE:
            with self.cond:
                self.logs.append(msg.msg)
                self.cond.notify_all()

    def wait(self, condition, timeout):
        with self.cond:
            return self.cond.wait_for(condition, timeout)

    def logged(self, text):
        return any(text in m for m in self.logs)

    def test_first_frame_before_the_map(self):
        stamps, gt = read_gt(os.path.join(rospy.get_param('~dataset'), 'ground_truth.tum'))
        held = {name: rospy.wait_for_message('held/' + name, OccupancyGrid, timeout=120) for name in LAYERS}
        cutter = TopViewCutter(rospy.wait_for_message('map/satellite_features', OccupancyGrid, timeout=120))
        odom = drifted_odometry(stamps, gt)
        odom_pub = rospy.Publisher('vo/odometry', Odometry, queue_size=10)
        feat_pub = rospy.Publisher('topview/features', OccupancyGrid, queue_size=10)
        layer_pubs = {name: rospy.Publisher('map/' + name, OccupancyGrid, queue_size=1, latch=True)
                      for name in LAYERS}
        deadline = time.monotonic() + 30
        while min(p.get_num_connections() for p in (odom_pub, feat_pub)) == 0:
            self.assertLess(time.monotonic(), deadline, 'pf_localizer did not subscribe')
            time.sleep(0.1)

        def frame(i):
            t = rospy.Time.from_sec(stamps[i])
            feat_pub.publish(cutter.cut(gt[i], t))
            odom_pub.publish(PfLocalizerCiSmall.odometry(odom[i], t))

        frame(0)
        self.assertTrue(self.wait(lambda: self.logged('global localization waits for the map'), 20),
                        'pf_localizer did not say that its global start waits for the map')
        with self.cond:
            self.assertEqual(self.poses, {}, 'a pose before the map was in')
        for name in LAYERS:
            layer_pubs[name].publish(held[name])
        first = round(stamps[0], 3)
        self.assertTrue(self.wait(lambda: first in self.poses, 60),
                        'no pf/pose for the frame the global start waited on, once the map was in')
        self.assertTrue(self.wait(lambda: self.logged('global localization with'), 5),
                        'the waited frame\'s pose is not from a global start')
        for i in range(1, 6):
            frame(i)
            key = round(stamps[i], 3)
            self.assertTrue(self.wait(lambda: key in self.poses, 20), 'no pf/pose for frame %d' % i)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'pf_localizer_global_wait', PfLocalizerGlobalWait)
