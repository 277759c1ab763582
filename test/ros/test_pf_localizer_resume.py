#!/usr/bin/python3
"""rostest: pf_localizer survives kill -9 with respawn, resuming from its saved pose (issue 11).

The drive is ci_small, fed as in test_pf_localizer.py: VO is the ground truth with a 3 % scale
error and a 0.5 deg/s yaw drift, top views are the map's satellite features cut around the
true pose. The filter starts from an initialpose (not latched, so a respawned node cannot get
it again). Mid-drive the test kills pf_localizer with SIGKILL and goes on publishing frames at
10 Hz, as a running VO would; roslaunch respawns the node.
1. ~resume true: the new node must say it resumed, publish poses again without any
   initialpose, and be within 3 m of the truth 6 s later.
2. ~resume false (set on the parameter server before the second kill): the new node must
   publish no pose and say it waits for an initialpose; after one, it tracks again (final
   error < 3 m).
"""
import math
import os
import signal
import sys
import threading
import time
import unittest
import xmlrpc.client

import rosgraph
import rosnode
import rospy
import rostest
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Log

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
from test_pf_localizer import (PfLocalizerCiSmall, TopViewCutter, drifted_odometry,  # noqa: E402
                               read_gt)

NODE = '/pf_localizer'
FIRST_KILL = 50       # frame after which the first SIGKILL comes (5 s into the drive)
SECOND_KILL = 110     # ... and the second one
RATE_HZ = 10.0        # frames published while the node is down or waiting


class PfLocalizerResume(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_pf_localizer_resume')
        self.cond = threading.Condition()
        self.poses = {}
        self.logs = []
        rospy.Subscriber('pf/pose', PoseWithCovarianceStamped, self.on_pose)
        rospy.Subscriber('/rosout', Log, self.on_log)

    def on_pose(self, msg):
        with self.cond:
            self.poses[round(msg.header.stamp.to_sec(), 3)] = msg.pose.pose

    def on_log(self, msg):
        if msg.name == NODE:
            with self.cond:
                self.logs.append(msg.msg)

    def pose_at(self, stamp, timeout):
        key = round(stamp, 3)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.cond:
                if key in self.poses:
                    return self.poses[key]
            time.sleep(0.005)
        return None

    def logged(self, text):
        with self.cond:
            return [m for m in self.logs if text in m]

    @staticmethod
    def pid():
        """The pid of the running pf_localizer (None while there is none)."""
        try:
            uri = rosnode.get_api_uri(rosgraph.Master('/test_pf_localizer_resume'), NODE, skip_cache=True)
            if not uri:
                return None
            code, _, pid = xmlrpc.client.ServerProxy(uri).getPid('/test_pf_localizer_resume')
            return pid if code == 1 else None
        except (OSError, xmlrpc.client.Error):
            return None

    def test_kill_and_respawn(self):
        dataset = rospy.get_param('~dataset')
        self.stamps, self.gt = read_gt(os.path.join(dataset, 'ground_truth.tum'))
        self.assertGreater(len(self.stamps), SECOND_KILL + 60, 'ci_small is shorter than this test needs')
        self.cutter = TopViewCutter(rospy.wait_for_message('map/satellite_features', OccupancyGrid, timeout=120))
        self.odom = drifted_odometry(self.stamps, self.gt)
        self.odom_pub = rospy.Publisher('vo/odometry', Odometry, queue_size=300)
        self.feat_pub = rospy.Publisher('topview/features', OccupancyGrid, queue_size=300)
        self.init_pub = rospy.Publisher('initialpose', PoseWithCovarianceStamped, queue_size=1)
        deadline = time.monotonic() + 30
        while min(p.get_num_connections() for p in (self.odom_pub, self.feat_pub, self.init_pub)) == 0:
            self.assertLess(time.monotonic(), deadline, 'pf_localizer did not subscribe')
            time.sleep(0.1)
        PfLocalizerCiSmall.publish_init(None, self.init_pub, self.stamps[0], self.gt[0])
        self.assertIsNotNone(self.pose_at(self.stamps[0], 20), 'no pf/pose after the initialpose')
        self.play_lockstep(1, FIRST_KILL + 1)
        self.check_saved(FIRST_KILL)

        # 1. Killed with ~resume on: back without an initialpose.
        k, i = self.kill_and_play(FIRST_KILL + 1)
        time.sleep(0.5)  # rosout comes by its own connection
        resumed = self.logged('resumed from the pose saved at')
        self.assertTrue(resumed, 'the respawned node did not say it resumed')
        rospy.loginfo('respawned, first pose at frame %d: %s', k, resumed[0])
        first = self.error(k, self.pose_at(self.stamps[k], 1.0))
        self.assertLess(first, 10.0, 'the resumed start is %.1f m off' % first)
        last = self.play_lockstep(i, SECOND_KILL + 1)
        error = self.error(SECOND_KILL, last)
        rospy.loginfo('resume: error %.2f m at the first resumed frame, %.2f m at frame %d', first, error, SECOND_KILL)
        self.assertLess(error, 3.0)

        # 2. Killed with ~resume off: it waits for an initialpose, as before.
        rospy.set_param(NODE + '/resume', False)
        _, i = self.kill_and_play(SECOND_KILL + 1, expect_poses=False)
        with self.cond:
            after = [s for s in self.poses if s > self.stamps[SECOND_KILL] + 1e-3]
        self.assertEqual(after, [], 'a pose without resume and without an initialpose')
        PfLocalizerCiSmall.publish_init(None, self.init_pub, self.stamps[i - 1], self.gt[i - 1])
        last = self.play_lockstep(i, len(self.stamps))
        error = self.error(len(self.stamps) - 1, last)
        rospy.loginfo('after an initialpose: final error %.2f m', error)
        self.assertLess(error, 3.0)

    def frame(self, i):
        t = rospy.Time.from_sec(self.stamps[i])
        self.feat_pub.publish(self.cutter.cut(self.gt[i], t))
        self.odom_pub.publish(PfLocalizerCiSmall.odometry(self.odom[i], t))

    def play_lockstep(self, begin, end):
        pose = None
        for i in range(begin, end):
            self.frame(i)
            pose = self.pose_at(self.stamps[i], 20.0)
            self.assertIsNotNone(pose, 'no pf/pose for frame %d' % i)
        return pose

    def kill_and_play(self, begin, expect_poses=True):
        """SIGKILL the node, then publish frames at RATE_HZ from `begin` until the respawned
        node has published a pose (expect_poses) or has said it waits for an initialpose and
        1 s more has passed. Returns (the frame of the first pose or None, the next frame)."""
        old = self.pid()
        self.assertIsNotNone(old, 'no pid for %s' % NODE)
        waiting_before = len(self.logged('waiting for initialpose'))
        os.kill(old, signal.SIGKILL)
        respawned_at = None
        for i in range(begin, len(self.stamps)):
            self.frame(i)
            time.sleep(1.0 / RATE_HZ)
            if respawned_at is None:
                pid = self.pid()
                if pid is not None and pid != old:
                    respawned_at = i
            if expect_poses:
                with self.cond:
                    got = [k for k in range(begin, i + 1) if round(self.stamps[k], 3) in self.poses]
                if got:
                    return got[0], i + 1
            elif (respawned_at is not None and i - respawned_at >= RATE_HZ
                  and len(self.logged('waiting for initialpose')) > waiting_before):
                return None, i + 1
        self.fail('the respawned pf_localizer did not %s before the drive ended'
                  % ('publish a pose' if expect_poses else 'say it waits for an initialpose'))
        return None, None

    def error(self, i, pose):
        return math.hypot(pose.position.x - self.gt[i][0], pose.position.y - self.gt[i][1])

    def check_saved(self, i):
        """~saved_pose and the file hold the same estimate of a recent frame. The node saves
        after it publishes a frame's pose, so the two are read until they agree."""
        path = os.path.join(rospy.get_param('~output_dir'), 'pf_saved_pose.yaml')
        deadline = time.monotonic() + 5.0
        while True:
            saved = rospy.get_param(NODE + '/saved_pose')
            with open(path, encoding='utf-8') as f:
                record = yaml.safe_load(f)
            if abs(record['stamp'] - saved['stamp']) < 1e-3 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        self.assertAlmostEqual(record['stamp'], saved['stamp'], places=3)
        self.assertAlmostEqual(record['x'], saved['x'], places=6)
        self.assertGreaterEqual(saved['stamp'], self.stamps[i] - 0.5 - 1e-6)
        self.assertLessEqual(saved['stamp'], self.stamps[i] + 1e-6)
        self.assertLess(math.hypot(saved['x'] - self.gt[i][0], saved['y'] - self.gt[i][1]), 5.0)
        self.assertEqual(len(saved['covariance']), 9)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'pf_localizer_resume', PfLocalizerResume)
