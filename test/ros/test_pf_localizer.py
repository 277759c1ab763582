#!/usr/bin/python3
"""rostest: pf_localizer on the ci_small map with drifted VO and exact top views.

The answer is known by construction: vo/odometry is the ground truth with a 3 % scale error
and a 0.5 deg/s yaw drift; topview/features are the map's own satellite features (as
map_server serves them) cut around the true pose; initialpose is the true start with
5 m / 5 deg sigma. The final pf/pose must be within 3 m of the truth, where the drifted VO
alone is worse. One frame gets an empty features grid and one a malformed grid first: the
node must say so and go on. The empty grid comes as an extra frame after the run, more
than the node's 5 s message throttle after any other message, so that its message is the
one checked. Then global_localization re-initializes with 50000 particles, and the drive is
played again with gps/fix at the true position: the fixes must pin the filter down within
10 frames.
"""
import glob
import json
import math
import os
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import NavSatFix
from std_srvs.srv import Empty, Trigger

SCALE = 1.03                       # VO distance scale error
YAW_DRIFT = math.radians(0.5)      # VO yaw drift (rad/s)
WINDOW = (1.0, 21.0, -8.0, 8.0)    # top view extent in base_link: x from, x to, y from, y to (m)
MALFORMED_FRAME = 120


def read_gt(path):
    rows = np.loadtxt(path, comments='#')
    qx, qy, qz, qw = rows[:, 4], rows[:, 5], rows[:, 6], rows[:, 7]
    yaw = np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return rows[:, 0], np.column_stack([rows[:, 1], rows[:, 2], yaw])


def compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def relative(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, math.atan2(math.sin(b[2] - a[2]), math.cos(b[2] - a[2]))])


def drifted_odometry(stamps, gt):
    """odom -> base_link poses: each true step's distance scaled, its yaw change drifted."""
    odom = [np.zeros(3)]
    for i in range(1, len(gt)):
        d = relative(gt[i - 1], gt[i])
        dist = math.copysign(math.hypot(d[0], d[1]), d[0]) * SCALE
        dyaw = d[2] + YAW_DRIFT * (stamps[i] - stamps[i - 1])
        odom.append(compose(odom[-1], [dist, 0.0, dyaw]))
    return odom


def yaw_quaternion(msg_q, yaw):
    msg_q.z, msg_q.w = math.sin(yaw / 2), math.cos(yaw / 2)


class TopViewCutter:
    """Top views from the served satellite features (cells of value 100) around a pose."""

    def __init__(self, grid):
        self.res = grid.info.resolution
        self.origin = (grid.info.origin.position.x, grid.info.origin.position.y)
        self.cells = np.array(grid.data, dtype=np.int8).reshape(grid.info.height, grid.info.width)
        x0, x1, y0, y1 = WINDOW
        self.shape = (int(round((y1 - y0) / self.res)), int(round((x1 - x0) / self.res)))
        rows, cols = np.mgrid[0:self.shape[0], 0:self.shape[1]]
        self.bx = x0 + (cols + 0.5) * self.res
        self.by = y0 + (rows + 0.5) * self.res

    def cut(self, pose, stamp):
        c, s = math.cos(pose[2]), math.sin(pose[2])
        mx = pose[0] + c * self.bx - s * self.by
        my = pose[1] + s * self.bx + c * self.by
        col = np.floor((mx - self.origin[0]) / self.res).astype(int)
        row = np.floor((my - self.origin[1]) / self.res).astype(int)
        inside = (col >= 0) & (row >= 0) & (col < self.cells.shape[1]) & (row < self.cells.shape[0])
        view = np.zeros(self.shape, dtype=np.int8)
        view[inside] = np.where(self.cells[row[inside], col[inside]] == 100, 100, 0)
        return self.message(view, stamp)

    def message(self, view, stamp):
        msg = OccupancyGrid()
        msg.header.stamp, msg.header.frame_id = stamp, 'base_link'
        msg.info.resolution = self.res
        msg.info.height, msg.info.width = view.shape
        msg.info.origin.position.x, msg.info.origin.position.y = WINDOW[0], WINDOW[2]
        msg.info.origin.orientation.w = 1.0
        msg.data = view.ravel().tolist()
        return msg


class PfLocalizerCiSmall(unittest.TestCase):
    def setUp(self):
        rospy.init_node('test_pf_localizer')
        self.cond = threading.Condition()
        self.poses = {}
        self.logs = []
        rospy.Subscriber('pf/pose', PoseWithCovarianceStamped, self.on_pose)
        rospy.Subscriber('/rosout', Log, self.on_log)
        self.last = {}
        self.frame_ms = []
        rospy.Subscriber('pf/info', DiagnosticArray, self.on_info)
        rospy.Subscriber('pf/fix', NavSatFix, lambda m: self.last.update(fix=m))
        self.aggregated = []
        rospy.Subscriber('/diagnostics', DiagnosticArray, self.aggregated.append)
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)

    def on_pose(self, msg):
        with self.cond:
            self.poses[round(msg.header.stamp.to_sec(), 3)] = msg.pose.pose
            self.last['pose'] = msg
            self.cond.notify_all()

    def on_info(self, msg):
        with self.cond:
            self.last['info'] = msg
            values = {kv.key: kv.value for kv in msg.status[0].values}
            self.frame_ms.append(float(values['ms']))

    def on_log(self, msg):
        if msg.name.endswith('pf_localizer'):
            with self.cond:
                self.logs.append(msg.msg)

    def wait_pose(self, stamp, timeout=20.0):
        key = round(stamp, 3)
        with self.cond:
            self.assertTrue(self.cond.wait_for(lambda: key in self.poses, timeout),
                            'no pf/pose for the frame at %.3f' % stamp)
            return self.poses[key]

    def test_drift_corrected(self):
        dataset = rospy.get_param('~dataset')
        stamps, gt = read_gt(os.path.join(dataset, 'ground_truth.tum'))
        features = rospy.wait_for_message('map/satellite_features', OccupancyGrid, timeout=120)
        cutter = TopViewCutter(features)
        self.assertGreater(int(np.count_nonzero(cutter.cells == 100)), 100, 'the ci_small map has no features')
        odom_pub = rospy.Publisher('vo/odometry', Odometry, queue_size=300)
        feat_pub = rospy.Publisher('topview/features', OccupancyGrid, queue_size=300)
        init_pub = rospy.Publisher('initialpose', PoseWithCovarianceStamped, queue_size=1, latch=True)
        deadline = rospy.Time.now() + rospy.Duration(30)
        while min(p.get_num_connections() for p in (odom_pub, feat_pub, init_pub)) == 0:
            self.assertLess(rospy.Time.now(), deadline, 'pf_localizer did not subscribe')
            rospy.sleep(0.1)
        self.publish_init(init_pub, stamps[0], gt[0])
        self.wait_pose(stamps[0])
        odom = drifted_odometry(stamps, gt)
        with_features = 0
        for i, stamp in enumerate(stamps):
            t = rospy.Time.from_sec(stamp)
            view = cutter.cut(gt[i], t)
            with_features += sum(1 for v in view.data if v == 100) >= 20
            if i == MALFORMED_FRAME:
                bad = cutter.cut(gt[i], t)
                bad.data = bad.data[:-5]
                feat_pub.publish(bad)
            feat_pub.publish(view)
            odom_pub.publish(self.odometry(odom[i], t))
            if i > 0:
                last = self.wait_pose(stamp)
        rospy.loginfo('%d of %d top views have 20 feature cells or more', with_features, len(stamps))
        self.assertGreater(with_features, len(stamps) // 4, 'too few top views with features to test the chamfer')
        pf_error = math.hypot(last.position.x - gt[-1][0], last.position.y - gt[-1][1])
        vo_end = compose(gt[0], odom[-1])
        vo_error = math.hypot(vo_end[0] - gt[-1][0], vo_end[1] - gt[-1][1])
        rospy.loginfo('final error: pf %.2f m, drifted VO alone %.2f m', pf_error, vo_error)
        self.write_result(stamps, gt, pf_error, vo_error)
        self.assertLess(pf_error, 3.0)
        self.assertGreater(vo_error, 3.0)
        self.assertGreater(vo_error, 2.0 * pf_error)
        self.check_outputs(stamps[-1], last, odom[-1], len(stamps) - 1)
        self.check_saved(len(stamps))
        self.check_bad_input(feat_pub, odom_pub, cutter, stamps, odom)
        self.check_global(len(stamps))
        self.check_gps_after_global(feat_pub, odom_pub, cutter, stamps, gt, odom)

    def write_result(self, stamps, gt, pf_error, vo_error):
        path = rospy.get_param('~result_json', '')
        if not path:
            return
        with self.cond:
            errors = [math.hypot(p.position.x - g[0], p.position.y - g[1])
                      for p, g in ((self.poses.get(round(s, 3)), g) for s, g in zip(stamps, gt)) if p]
            ms = [m for m in self.frame_ms[1:] if m > 0]
        result = {'frames': len(errors), 'pf_final_error_m': pf_error, 'vo_final_error_m': vo_error,
                  'pf_rmse_m': float(np.sqrt(np.mean(np.square(errors)))), 'pf_max_error_m': float(max(errors)),
                  'ms_per_frame_median': float(np.median(ms)), 'params': {
                      'seed': rospy.get_param('/pf_localizer/seed'),
                      'chamfer_weight': rospy.get_param('/pf_localizer/chamfer_weight')}}
        with open(path, 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=1)

    def check_outputs(self, stamp, pose, odom_pose, frames):
        """tf map -> odom, pf/info and pf/fix of the last frame agree with its pf/pose."""
        t = rospy.Time.from_sec(stamp)
        # Future-dated by transform_tolerance (0.1 s, config/pf_localizer.yaml), as amcl does.
        tf = self.tf_buffer.lookup_transform('map', 'odom', t + rospy.Duration(0.1), rospy.Duration(5.0)).transform
        yaw = 2 * math.atan2(tf.rotation.z, tf.rotation.w)
        base = compose([tf.translation.x, tf.translation.y, yaw], odom_pose)
        self.assertAlmostEqual(base[0], pose.position.x, delta=1e-3)
        self.assertAlmostEqual(base[1], pose.position.y, delta=1e-3)
        rospy.sleep(0.5)
        values = {kv.key: kv.value for kv in self.last['info'].status[0].values}
        self.assertEqual(values['particles'], '2000')
        self.assertEqual(values['converged'], 'true')
        self.assertEqual(values['frames'], str(frames))
        # The protection radii (converged on ci_small: a few metres at most), and the pose's
        # covariance widened to carry radius95 as its 95 % circle.
        r95, r99 = float(values['radius95_m']), float(values['radius99_m'])
        self.assertTrue(0.5 <= r95 <= r99 < 5.0, (r95, r99))
        c = np.array(self.last['pose'].pose.covariance).reshape(6, 6)[:2, :2]
        self.assertGreaterEqual(math.sqrt(max(np.linalg.eigvalsh(c))) * math.sqrt(-2 * math.log(0.05)), r95 - 1e-3)
        # Its status on /diagnostics too, under the node's name.
        ours = [st for m in self.aggregated for st in m.status if st.name.endswith('pf_localizer')]
        self.assertTrue(ours and ours[-1].hardware_id == 'satloc', len(self.aggregated))
        fix = self.last['fix']
        self.assertEqual(fix.header.stamp, t)
        # ci_small's geo_origin is 40.52 N, 74.46 W; near it, WGS84's radii of curvature turn
        # degrees into metres east and north (to a few cm over this map).
        e2, phi = 6.69437999014e-3, math.radians(40.52)
        n_radius = 6378137.0 / math.sqrt(1 - e2 * math.sin(phi) ** 2)
        m_radius = n_radius * (1 - e2) / (1 - e2 * math.sin(phi) ** 2)
        east = math.radians(fix.longitude + 74.46) * n_radius * math.cos(phi)
        north = math.radians(fix.latitude - 40.52) * m_radius
        self.assertAlmostEqual(east, pose.position.x, delta=0.2)
        self.assertAlmostEqual(north, pose.position.y, delta=0.2)

    def check_bad_input(self, feat_pub, odom_pub, cutter, stamps, odom):
        rospy.sleep(5.5)  # past the node's message throttle
        stamp = stamps[-1] + (stamps[-1] - stamps[-2])
        t = rospy.Time.from_sec(stamp)
        feat_pub.publish(cutter.message(np.zeros(cutter.shape, dtype=np.int8), t))
        step = relative(odom[-2], odom[-1])
        extra = compose(odom[-1], step)
        odom_pub.publish(self.odometry(extra, t))
        self.wait_pose(stamp)  # still running, and the frame went through
        # A 1 s gap in VO: reported, and the frame still goes through.
        gap_stamp = stamp + 1.0
        t = rospy.Time.from_sec(gap_stamp)
        feat_pub.publish(cutter.message(np.zeros(cutter.shape, dtype=np.int8), t))
        odom_pub.publish(self.odometry(compose(extra, 10 * step), t))
        before = self.wait_pose(gap_stamp)
        # A 3 s gap over which the odometry shows the car at rest, as a respawned
        # visual_odometry's does when its restart message was lost: the step is unobserved
        # (over ~max_vo_step), so the particles go on at their own speeds, not stop.
        speed = math.hypot(*relative(odom[-2], odom[-1])[:2]) / SCALE / (stamps[-1] - stamps[-2])
        rest_stamp = gap_stamp + 3.0
        t = rospy.Time.from_sec(rest_stamp)
        feat_pub.publish(cutter.message(np.zeros(cutter.shape, dtype=np.int8), t))
        odom_pub.publish(self.odometry(compose(extra, 10 * step), t))
        after = self.wait_pose(rest_stamp)
        moved = math.hypot(after.position.x - before.position.x, after.position.y - before.position.y)
        rospy.loginfo('over the gap at rest: moved %.1f m at %.1f m/s', moved, speed)
        self.assertGreater(moved, 0.85 * 3.0 * speed, 'the filter took the odometry at rest over a gap for a stop')
        rospy.sleep(1.0)  # rosout is relayed by a separate connection
        with self.cond:
            logs = list(self.logs)
        self.assertTrue(any('no feature cells' in m and '%.3f' % stamp in m for m in logs),
                        'no message about the empty top view at %.3f' % stamp)
        rows, cols = cutter.shape
        malformed = '%d cells for %dx%d' % (rows * cols - 5, cols, rows)
        self.assertTrue(any(malformed in m for m in logs), 'no message about the malformed top view')
        self.assertTrue(any('gap of 1.00 s' in m for m in logs), 'no message about the gap in vo/odometry')
        self.assertTrue(any('unobserved (a gap of 3.00 s, over ~max_vo_step' in m for m in logs),
                        'no message about the unobserved step over the gap')

    def check_global(self, frames):
        """global_localization re-initializes with the global particle count, and keeps the
        trajectories so far in trajectory_pf_*.before_<stamp>.tum (at least the drive's frames)."""
        rospy.wait_for_service('global_localization', timeout=10)
        called = time.time() - 1.0
        rospy.ServiceProxy('global_localization', Empty)()
        deadline = rospy.Time.now() + rospy.Duration(10)
        while rospy.Time.now() < deadline:
            with self.cond:
                values = {kv.key: kv.value for kv in self.last['info'].status[0].values}
            if values['particles'] == '50000':
                break
            rospy.sleep(0.05)
        else:
            self.fail('global_localization did not re-initialize with 50000 particles')
        kept = [p for p in glob.glob(os.path.join(rospy.get_param('~output_dir'), 'trajectory_pf_online.before_*.tum'))
                if os.path.getmtime(p) >= called]
        self.assertEqual(len(kept), 1, 'the trajectory before global_localization was not kept')
        self.assertGreaterEqual(len(np.loadtxt(kept[0], comments='#')), frames, kept[0])

    def check_gps_after_global(self, feat_pub, odom_pub, cutter, stamps, gt, odom):
        """After global_localization, the drive again (30 s later, the same drifted VO and top
        views) with gps/fix at the true position (2 m sigma): the filter must find the car."""
        gps_pub = rospy.Publisher('gps/fix', NavSatFix, queue_size=300)
        deadline = rospy.Time.now() + rospy.Duration(10)
        while gps_pub.get_num_connections() == 0:
            self.assertLess(rospy.Time.now(), deadline, 'pf_localizer did not subscribe gps/fix')
            rospy.sleep(0.1)
        offset, start = 30.0, compose(odom[-1], [100.0, 0.0, 0.0])
        frames = range(0, len(stamps), 2)  # 5 Hz, to keep the 50000-particle frames short
        errors = []
        for i in frames:
            t = rospy.Time.from_sec(stamps[i] + offset)
            gps_pub.publish(self.fix(gt[i], t, 2.0))
            feat_pub.publish(cutter.cut(gt[i], t))
            odom_pub.publish(self.odometry(compose(start, relative(odom[0], odom[i])), t))
            pose = self.wait_pose(stamps[i] + offset, timeout=60.0)
            errors.append(math.hypot(pose.position.x - gt[i][0], pose.position.y - gt[i][1]))
        rospy.loginfo('global localization with GPS: errors of the first frames %s m, final %.2f m',
                      ' '.join('%.1f' % e for e in errors[:20]), errors[-1])
        # Without GPS the filter also finds the car here, but only after 18 frames (its error
        # at frame 10 is 144 m with gps_weight 0); the GPS factor pins it within the
        # mode tracker's 5-frame switching hysteresis.
        self.assertLess(errors[9], 3.0, 'the GPS fixes did not pin the filter down within 10 frames')
        self.assertLess(errors[-1], 3.0)

    @staticmethod
    def fix(pose, t, sigma):
        """A NavSatFix at map (x, y) about ci_small's geo origin (as check_outputs)."""
        e2, phi = 6.69437999014e-3, math.radians(40.52)
        n_radius = 6378137.0 / math.sqrt(1 - e2 * math.sin(phi) ** 2)
        m_radius = n_radius * (1 - e2) / (1 - e2 * math.sin(phi) ** 2)
        msg = NavSatFix()
        msg.header.stamp, msg.header.frame_id = t, 'gps'
        msg.status.status = 0
        msg.latitude = 40.52 + math.degrees(pose[1] / m_radius)
        msg.longitude = -74.46 + math.degrees(pose[0] / (n_radius * math.cos(phi)))
        msg.position_covariance = [sigma ** 2, 0, 0, 0, sigma ** 2, 0, 0, 0, 4 * sigma ** 2]
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        return msg

    def publish_init(self, pub, stamp, pose):
        msg = PoseWithCovarianceStamped()
        msg.header.stamp, msg.header.frame_id = rospy.Time.from_sec(stamp), 'map'
        msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
        yaw_quaternion(msg.pose.pose.orientation, pose[2])
        cov = [0.0] * 36
        cov[0] = cov[7] = 5.0 ** 2
        cov[35] = math.radians(5.0) ** 2
        msg.pose.covariance = cov
        pub.publish(msg)

    @staticmethod
    def odometry(pose, t):
        msg = Odometry()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = t, 'odom', 'base_link'
        msg.pose.pose.position.x, msg.pose.pose.position.y = pose[0], pose[1]
        yaw_quaternion(msg.pose.pose.orientation, pose[2])
        return msg

    def check_saved(self, frames):
        out = rospy.get_param('~output_dir')
        rospy.wait_for_service('pf_localizer/save_trajectory', timeout=10)
        reply = rospy.ServiceProxy('pf_localizer/save_trajectory', Trigger)()
        self.assertTrue(reply.success, reply.message)
        for name in ('trajectory_pf_online.tum', 'trajectory_pf_smoothed.tum'):
            rows = np.loadtxt(os.path.join(out, name), comments='#')
            self.assertEqual(rows.shape, (frames, 8), name)


if __name__ == '__main__':
    rostest.rosrun('satloc', 'pf_localizer_ci_small', PfLocalizerCiSmall)
