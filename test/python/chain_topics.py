#!/usr/bin/python3
"""Watches every published topic of DESIGN §3 during a localize run and reports, for each, the
frame of its first message (and child frame where the message has one), as JSON on stdout.

  chain_topics.py NAMESPACE TIMEOUT_S     (ROS_MASTER_URI names the run's master)

It waits for the master, subscribes to each topic, keeps the first message's frames and then
unsubscribes (so that it costs the chain little), and watches /tf until both map -> odom and
odom -> base_link have come. It ends when everything has come, when the master goes away, or
after TIMEOUT_S. EXPECTED is what test_localize_chain.py checks the report against.
"""
import json
import sys
import time

# topic (relative to the namespace): (message type, frame_id it must carry; None = any, for
# diagnostic_msgs/DiagnosticArray, which has no frame).
LEFT_OPTICAL = 'stereo_left_optical'
EXPECTED = {
    'stereo/disparity': ('stereo_msgs/DisparityImage', LEFT_OPTICAL),
    'stereo/points2': ('sensor_msgs/PointCloud2', LEFT_OPTICAL),
    'vo/odometry': ('nav_msgs/Odometry', 'odom'),
    'vo/info': ('diagnostic_msgs/DiagnosticArray', None),
    'map/satellite': ('nav_msgs/OccupancyGrid', 'map'),
    'map/satellite_features': ('nav_msgs/OccupancyGrid', 'map'),
    'map/satellite_features_distance': ('nav_msgs/OccupancyGrid', 'map'),
    'map/road': ('nav_msgs/OccupancyGrid', 'map'),
    'map/road_likelihood': ('nav_msgs/OccupancyGrid', 'map'),
    'map/satellite_image': ('sensor_msgs/Image', 'map'),
    'map/geo_origin': ('sensor_msgs/NavSatFix', 'map'),
    'topview/grid': ('nav_msgs/OccupancyGrid', 'base_link'),
    'topview/features': ('nav_msgs/OccupancyGrid', 'base_link'),
    'topview/image': ('sensor_msgs/Image', 'base_link'),
    'pf/particles': ('geometry_msgs/PoseArray', 'map'),
    'pf/pose': ('geometry_msgs/PoseWithCovarianceStamped', 'map'),
    'pf/path': ('nav_msgs/Path', 'map'),
    'pf/fix': ('sensor_msgs/NavSatFix', 'map'),
    'pf/info': ('diagnostic_msgs/DiagnosticArray', None),
    'map/cloud': ('sensor_msgs/PointCloud2', 'map'),
    'map/overlay': ('sensor_msgs/Image', 'map'),
    'cloud_mapper/info': ('diagnostic_msgs/DiagnosticArray', None),
}
EXPECTED_CHILD = {'vo/odometry': 'base_link'}
# (parent, child) pairs that must come on /tf: pf_localizer's and visual_odometry's.
EXPECTED_TF = [('map', 'odom'), ('odom', 'base_link')]


def _type(name):
    import importlib
    package, message = name.split('/')
    return getattr(importlib.import_module(package + '.msg'), message)


def main(argv):
    import rosgraph
    namespace, timeout_s = argv[1].rstrip('/'), float(argv[2])
    deadline = time.time() + timeout_s
    while not rosgraph.is_master_online():
        if time.time() > deadline:
            print(json.dumps({'error': 'no master'}))
            return 1
        time.sleep(0.1)
    import rospy
    from tf2_msgs.msg import TFMessage
    rospy.init_node('chain_topics', anonymous=True, disable_signals=True)
    report = {'topics': {}, 'tf': {}}

    def on_message(msg, topic):
        if topic not in report['topics']:
            header = getattr(msg, 'header', None)
            report['topics'][topic] = {'frame_id': header.frame_id if header is not None else None,
                                       'child_frame_id': getattr(msg, 'child_frame_id', None)}

    def on_tf(msg):
        for t in msg.transforms:
            report['tf'].setdefault('%s -> %s' % (t.header.frame_id, t.child_frame_id), t.header.stamp.to_sec())

    subs = {topic: rospy.Subscriber('%s/%s' % (namespace, topic), _type(kind), on_message, topic, queue_size=1)
            for topic, (kind, _) in EXPECTED.items()}
    tf_sub = rospy.Subscriber('/tf', TFMessage, on_tf, queue_size=100)
    want_tf = ['%s -> %s' % pair for pair in EXPECTED_TF]
    while time.time() < deadline:
        for topic in [t for t in subs if t in report['topics']]:
            subs.pop(topic).unregister()
        if tf_sub is not None and all(k in report['tf'] for k in want_tf):
            tf_sub.unregister()
            tf_sub = None
        if not subs and tf_sub is None:
            break
        try:
            if not rosgraph.is_master_online():
                break
        except OSError:
            break
        time.sleep(0.2)
    report['missing'] = sorted(subs)
    print(json.dumps(report), flush=True)
    return 0


if __name__ == '__main__':
    import os
    # without its master, rospy's shutdown would try to unregister for a long while
    os._exit(main(sys.argv))
