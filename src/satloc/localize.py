"""localize: the pipeline's nodes on a dataset, frame by frame (DESIGN §5).

It brings up the whole chain (launch/localize.launch: map_server, stereo_depth,
visual_odometry, topview_builder, pf_localizer) on its own master and plays the dataset's
drive.bag in lockstep: each stereo frame is published only after every stage has answered
the previous one (vo/odometry, topview/features, pf/pose), so the run is deterministic and
drops nothing. --init known sends initialpose from the first ground-truth pose (5 m, 5 deg);
--init global starts pf_localizer in global mode. At the end it calls
pf_localizer/save_trajectory (OUT/trajectory_pf_{online,smoothed}.tum) and writes
OUT/trajectory_vo.tum (base_link in odom at the image stamps), OUT/vo_lost.txt,
OUT/timing.json and OUT/run.json, then runs evaluate, which writes OUT/metrics.json.

The ROS-free parts (argument checks, frame grouping, file writers, timing) are plain
functions with pytests; run() does the ROS I/O.
"""
import json
import os
import socket
import subprocess
import sys
import time

import numpy as np

STEREO_TOPICS = ('stereo/left/image_rect', 'stereo/right/image_rect',
                 'stereo/left/camera_info', 'stereo/right/camera_info')
STATIC_TOPICS = ('/tf_static', 'tf_static')
NODES = ('map_server', 'stereo_depth', 'visual_odometry', 'topview_builder', 'pf_localizer')
MAP_LAYERS = ('map/road_likelihood', 'map/satellite_features_distance', 'map/road')
INIT_SIGMA_XY_M = 5.0
INIT_SIGMA_YAW_RAD = 0.0873  # 5 deg


class LocalizeError(ValueError):
    """A bad input or a failed stage; the message names the file, topic or option."""


def check_options(args):
    """Validates parsed options; raises LocalizeError naming the bad one."""
    bag = os.path.join(args.dataset, 'drive.bag')
    if not os.path.isdir(args.dataset):
        raise LocalizeError('--dataset %s: no such folder' % args.dataset)
    if not os.path.isfile(bag):
        raise LocalizeError('--dataset %s: has no drive.bag' % args.dataset)
    if args.rate is not None:
        raise LocalizeError('--rate: real-time playback is not implemented yet; use --lockstep')
    if not os.path.isfile(os.path.join(args.dataset, 'map', 'map.yaml')):
        raise LocalizeError('--dataset %s: has no map/map.yaml (the map bundle)' % args.dataset)
    if args.init == 'known' and not os.path.isfile(os.path.join(args.dataset, 'ground_truth.tum')):
        raise LocalizeError('--init known: %s has no ground_truth.tum for the start pose' % args.dataset)
    if args.rviz:
        raise LocalizeError('--rviz: the rviz bring-up is not implemented yet')
    if args.config is not None:
        read_overrides(args.config)


def read_overrides(path):
    """OVERRIDES.yaml: {node_name: {param: value}} for the nodes in NODES."""
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f)
    except OSError as e:
        raise LocalizeError('--config %s: cannot read: %s' % (path, e.strerror or e)) from None
    except yaml.YAMLError as e:
        raise LocalizeError('--config %s: not valid YAML: %s' % (path, e)) from None
    data = data or {}
    if not isinstance(data, dict):
        raise LocalizeError('--config %s: expected a mapping of node names to parameters' % path)
    for node, params in data.items():
        if node not in NODES:
            raise LocalizeError('--config %s: unknown node %r (known: %s)' % (path, node, ', '.join(NODES)))
        if not isinstance(params, dict):
            raise LocalizeError('--config %s: %s must map parameter names to values' % (path, node))
    return data


def stream_frames(messages):
    """Yields complete stereo frames (stamp, {topic: msg}) from (topic, msg) pairs as soon as each
    of STEREO_TOPICS has come for a stamp, so a long bag is never held in memory."""
    pending = {}
    for topic, msg in messages:
        name = topic.lstrip('/')
        if name in STEREO_TOPICS:
            frame = pending.setdefault(msg.header.stamp, {})
            frame[name] = msg
            if len(frame) == len(STEREO_TOPICS):
                yield msg.header.stamp, pending.pop(msg.header.stamp)


def group_frames(messages):
    """Complete stereo frames from (topic, msg) pairs: a list of (stamp, {topic: msg}) in
    stamp order, with each of STEREO_TOPICS once; incomplete stamps are dropped."""
    return sorted(stream_frames(messages), key=lambda f: f[0])


def tum_line(stamp_s, position, orientation):
    """One TUM line "t x y z qx qy qz qw"."""
    return '%.9f %s %s\n' % (stamp_s, ' '.join('%.6f' % v for v in position),
                             ' '.join('%.9f' % v for v in orientation))


def write_trajectory(path, odometry):
    """Writes nav_msgs/Odometry messages (in stamp order) as a TUM file."""
    with open(path, 'w', encoding='utf-8') as f:
        f.write('# base_link in odom (visual_odometry), t x y z qx qy qz qw\n')
        for m in odometry:
            p, q = m.pose.pose.position, m.pose.pose.orientation
            f.write(tum_line(m.header.stamp.to_sec(), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)))


def info_values(msg):
    """The key/value pairs of the first status of a diagnostic_msgs/DiagnosticArray."""
    return {kv.key: kv.value for kv in msg.status[0].values} if msg.status else {}


def timing_summary(wall_s, drive_s, node_ms):
    """timing.json: wall time, realtime factor, dropped frames (0 in lockstep) and the
    per-node median and 90th percentile of the per-frame ms they report."""
    nodes = {}
    for name, values in node_ms.items():
        v = np.asarray(values, dtype=float)
        nodes[name] = {'ms_median': float(np.median(v)) if len(v) else None,
                       'ms_p90': float(np.percentile(v, 90)) if len(v) else None, 'frames': int(len(v))}
    return {'wall_s': float(wall_s), 'realtime_factor': float(drive_s / wall_s) if wall_s > 0 else None,
            'dropped_frames': 0, 'nodes': nodes}


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def bundle_resolution(bundle):
    """The bundle's map.yaml resolution (m per pixel), which the top views must share."""
    import yaml
    path = os.path.join(bundle, 'map.yaml')
    try:
        with open(path, encoding='utf-8') as f:
            res = (yaml.safe_load(f) or {}).get('resolution')
    except (OSError, yaml.YAMLError, AttributeError) as e:
        raise LocalizeError('%s: cannot read: %s' % (path, e)) from None
    if not isinstance(res, (int, float)) or isinstance(res, bool) or not res > 0:
        raise LocalizeError('%s: resolution must be a positive number, not %r' % (path, res))
    return float(res)


def start_pose(ground_truth, stamp_s):
    """(x, y, yaw) of the ground-truth pose nearest to stamp_s, the known start."""
    from satloc.tum import read_tum
    gt = read_tum(ground_truth)
    k = int(np.argmin(np.abs(gt.stamps - stamp_s)))
    qx, qy, qz, qw = gt.quaternions[k]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return float(gt.positions[k, 0]), float(gt.positions[k, 1]), float(yaw)


def launch_xml(overrides, bundle='', out='', init='known', resolution=0.25):
    """The bring-up of the whole chain (launch/localize.launch), with the overrides as rosparams."""
    esc = lambda v: str(v).replace('&', '&amp;').replace('"', '&quot;')  # noqa: E731
    lines = ['<launch>', '  <include file="$(find satloc)/launch/localize.launch">']
    for key, value in (('map', os.path.abspath(bundle) if bundle else ''), ('resolution', repr(resolution)),
                       ('init', init), ('output_dir', os.path.abspath(out) if out else '')):
        lines.append('    <arg name="%s" value="%s"/>' % (key, esc(value)))
    lines.append('  </include>')
    for node, params in overrides.items():
        for key, value in params.items():
            text = json.dumps(value) if not isinstance(value, str) else value
            lines.append('  <param name="/%s/%s" value="%s" type="%s"/>' % (
                node, key, text.replace('"', '&quot;'),
                {bool: 'bool', int: 'int', float: 'double'}.get(type(value), 'str')))
    return '\n'.join(lines + ['</launch>', ''])


def _wait(condition, timeout_s, what):
    import rospy
    deadline = time.time() + timeout_s
    while not condition():
        if rospy.is_shutdown():
            raise LocalizeError('ROS shut down while waiting for %s' % what)
        if time.time() > deadline:
            raise LocalizeError('no %s within %.0f s' % (what, timeout_s))
        time.sleep(0.002)


def _key(stamp):
    """A stamp as whole microseconds: pf_localizer's stamps go through a double."""
    return int(round(stamp.to_sec() * 1e6))


class _Inbox:
    """The latest messages of a topic by stamp key."""

    def __init__(self, topic, msg_type):
        import rospy
        self.got = {}
        self.sub = rospy.Subscriber(topic, msg_type, self._on, queue_size=50)

    def _on(self, msg):
        self.got[_key(msg.header.stamp)] = msg

    def has(self, stamp):
        return _key(stamp) in self.got

    def get(self, stamp):
        return self.got[_key(stamp)]


def read_static(bag_path):
    """The bag's /tf_static transforms and its count of messages on the left image topic."""
    import rosbag
    with rosbag.Bag(bag_path) as bag:
        static = [tf for _, m, _ in bag.read_messages(topics=list(STATIC_TOPICS)) for tf in m.transforms]
        count = sum(bag.get_message_count(t) for t in (STEREO_TOPICS[0], '/' + STEREO_TOPICS[0]))
    if not static:
        raise LocalizeError('%s: no /tf_static (the base_link -> camera extrinsics)' % bag_path)
    if count < 2:
        raise LocalizeError('%s: fewer than 2 messages on %s' % (bag_path, STEREO_TOPICS[0]))
    return static, count


def bag_frames(bag_path):
    """The bag's complete stereo frames, streamed in bag order."""
    import rosbag
    with rosbag.Bag(bag_path) as bag:
        yield from stream_frames((t, m) for t, m, _ in bag.read_messages(
            topics=list(STEREO_TOPICS) + ['/' + t for t in STEREO_TOPICS]))


def wait_for_map(timeout_s):
    """Waits for map_server's latched layers (raw, not decoded: they can be large)."""
    import rospy
    seen = set()
    subs = [rospy.Subscriber(t, rospy.AnyMsg, lambda m, t=t: seen.add(t), queue_size=1) for t in MAP_LAYERS]
    _wait(lambda: len(seen) == len(MAP_LAYERS), timeout_s, 'map_server layers (%s)' % ', '.join(MAP_LAYERS))
    for sub in subs:
        sub.unregister()


def send_initial_pose(pose, stamp, pf_pose, timeout_s):
    """initialpose at the first frame's stamp, N(pose, 5 m, 5 deg); waits for pf_localizer's answer."""
    import rospy
    from geometry_msgs.msg import PoseWithCovarianceStamped
    pub = rospy.Publisher('initialpose', PoseWithCovarianceStamped, queue_size=1, latch=True)
    msg = PoseWithCovarianceStamped()
    msg.header.stamp, msg.header.frame_id = stamp, 'map'
    x, y, yaw = pose
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = np.sin(yaw / 2.0), np.cos(yaw / 2.0)
    cov = np.zeros(36)
    cov[0] = cov[7] = INIT_SIGMA_XY_M ** 2
    cov[35] = INIT_SIGMA_YAW_RAD ** 2
    msg.pose.covariance = cov.tolist()
    _wait(lambda: pub.get_num_connections() > 0, timeout_s, 'pf_localizer subscriber on initialpose')
    pub.publish(msg)
    _wait(lambda: pf_pose.has(stamp), timeout_s, 'pf/pose answering initialpose (pf_localizer)')
    return pub


def save_trajectories(timeout_s=60.0):
    """Calls pf_localizer/save_trajectory; raises naming the reason when it fails."""
    import rospy
    from std_srvs.srv import Trigger
    try:
        rospy.wait_for_service('pf_localizer/save_trajectory', timeout_s)
        r = rospy.ServiceProxy('pf_localizer/save_trajectory', Trigger)()
    except (rospy.ROSException, rospy.ServiceException) as e:
        raise LocalizeError('pf_localizer/save_trajectory: %s' % e) from None
    if not r.success:
        raise LocalizeError('pf_localizer/save_trajectory failed: %s' % r.message)


def _step(frame, stamp, pubs, inbox, timeout_s):
    """Publishes one frame and waits for each stage in turn, naming the one that is silent."""
    for topic in STEREO_TOPICS:
        pubs[topic].publish(frame[topic])
    t = stamp.to_sec()
    _wait(lambda: inbox['vo'].has(stamp) and inbox['vo_info'].has(stamp), timeout_s,
          'vo/odometry and vo/info (visual_odometry) for the frame at %.3f s' % t)
    _wait(lambda: inbox['topview'].has(stamp), timeout_s,
          'topview/features (stereo_depth -> topview_builder) for the frame at %.3f s' % t)
    _wait(lambda: inbox['pf'].has(stamp), timeout_s, 'pf/pose (pf_localizer) for the frame at %.3f s' % t)


def play_lockstep(bag_path, ground_truth=None, progress=True, frame_timeout_s=30.0, map_timeout_s=300.0):
    """Publishes the bag's frames one by one, each after every stage answered the previous one.
    ground_truth: TUM file whose pose at the first frame is sent as initialpose (--init known);
    None for global localization.
    Returns (odometry messages, lost stamps, {node: per-frame ms}, drive duration in s)."""
    import rospy
    import tf2_ros
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry, OccupancyGrid
    from sensor_msgs.msg import CameraInfo, Image
    inbox = {'vo': _Inbox('vo/odometry', Odometry), 'vo_info': _Inbox('vo/info', DiagnosticArray),
             'topview': _Inbox('topview/features', OccupancyGrid),
             'pf': _Inbox('pf/pose', PoseWithCovarianceStamped), 'pf_info': _Inbox('pf/info', DiagnosticArray)}
    static, count = read_static(bag_path)
    broadcaster = tf2_ros.StaticTransformBroadcaster()
    broadcaster.sendTransform(static)
    pubs = {t: rospy.Publisher(t, t.endswith('camera_info') and CameraInfo or Image, queue_size=4)
            for t in STEREO_TOPICS}
    _wait(lambda: all(p.get_num_connections() >= 2 for p in pubs.values()), 60.0,
          'visual_odometry and stereo_depth subscribers on %s' % ', '.join(STEREO_TOPICS))
    wait_for_map(map_timeout_s)
    keep, stamps, bar = None, [], _progress(count, progress)
    for stamp, frame in bag_frames(bag_path):
        if ground_truth and not stamps:
            keep = send_initial_pose(start_pose(ground_truth, stamp.to_sec()), stamp, inbox['pf'], frame_timeout_s)
        _step(frame, stamp, pubs, inbox, frame_timeout_s)
        stamps.append(stamp)
        bar.update(1)
    bar.close()
    del keep
    if len(stamps) < 2:
        raise LocalizeError('%s: fewer than 2 complete stereo frames on %s' % (bag_path, ', '.join(STEREO_TOPICS)))
    # pf/info may follow pf/pose: wait for the last frame's, so the timing counts every frame.
    _wait(lambda: inbox['pf_info'].has(stamps[-1]), frame_timeout_s,
          'pf/info (pf_localizer) for the last frame at %.3f s' % stamps[-1].to_sec())
    values = [info_values(inbox['vo_info'].get(s)) for s in stamps]
    lost = [s.to_sec() for s, v in zip(stamps, values) if v.get('lost') == 'true']
    pf_values = [info_values(inbox['pf_info'].get(s)) for s in stamps[1:] if inbox['pf_info'].has(s)]
    ms = {'visual_odometry': [float(v['ms']) for v in values[1:] if 'ms' in v],  # the first has no motion
          'pf_localizer': [float(v['ms']) for v in pf_values if 'ms' in v]}
    return [inbox['vo'].get(s) for s in stamps], lost, ms, (stamps[-1] - stamps[0]).to_sec()


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, enabled):
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
        return tqdm(total=total, unit='frame', desc='localize', file=sys.stderr)
    except ImportError:
        return _NoBar()


def bring_up(args, overrides, port):
    """Starts a master and the nodes with roslaunch; returns the process."""
    path = os.path.join(args.out, 'localize.launch')
    bundle = os.path.join(args.dataset, 'map')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(launch_xml(overrides, bundle, args.out, args.init, bundle_resolution(bundle)))
    log = open(os.path.join(args.out, 'nodes.log'), 'w', encoding='utf-8')
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    return subprocess.Popen(['roslaunch', '-p', str(port), path], stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def run(args, evaluate_cmd):
    """The whole run; returns the metrics dict. Raises LocalizeError on a failed stage."""
    check_options(args)
    overrides = read_overrides(args.config) if args.config else {}
    os.makedirs(args.out, exist_ok=True)
    bag = os.path.join(args.dataset, 'drive.bag')
    ground_truth = os.path.join(args.dataset, 'ground_truth.tum') if args.init == 'known' else None
    port = free_port()
    os.environ['ROS_MASTER_URI'] = 'http://127.0.0.1:%d' % port
    launch = bring_up(args, overrides, port)
    try:
        import rospy
        import rosgraph
        _wait_master(rosgraph, launch, 30.0)
        rospy.init_node('localize', anonymous=True, disable_signals=True)
        t0 = time.time()
        odometry, lost, ms, drive_s = play_lockstep(bag, ground_truth, not args.quiet)
        wall = time.time() - t0
        save_trajectories()
    finally:
        _stop(launch)
    write_outputs(args, odometry, lost, timing_summary(wall, drive_s, ms))
    return evaluate(args, evaluate_cmd)


def write_outputs(args, odometry, lost, timing):
    write_trajectory(os.path.join(args.out, 'trajectory_vo.tum'), odometry)
    with open(os.path.join(args.out, 'vo_lost.txt'), 'w', encoding='utf-8') as f:
        f.write('# stamps (s) of the frames visual_odometry flagged lost\n')
        f.writelines('%.9f\n' % s for s in lost)
    with open(os.path.join(args.out, 'timing.json'), 'w', encoding='utf-8') as f:
        json.dump(timing, f, indent=1)
    with open(os.path.join(args.out, 'run.json'), 'w', encoding='utf-8') as f:
        json.dump({'dataset': os.path.abspath(args.dataset), 'init': args.init, 'mode': 'lockstep',
                   'nodes': list(NODES), 'config': args.config}, f, indent=1)


def evaluate(args, evaluate_cmd):
    if not os.path.isfile(os.path.join(args.dataset, 'ground_truth.tum')):
        return None
    cmd = list(evaluate_cmd) + ['--dataset', args.dataset, '--results', args.out]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise LocalizeError('evaluate failed: %s' % (r.stderr.strip() or r.stdout.strip()))
    if not args.quiet:
        print(r.stdout.strip())
    with open(os.path.join(args.out, 'metrics.json'), encoding='utf-8') as f:
        return json.load(f)


def _wait_master(rosgraph, launch, timeout_s):
    deadline = time.time() + timeout_s
    while not rosgraph.is_master_online():
        if launch.poll() is not None:
            raise LocalizeError('roslaunch exited with %d (see nodes.log)' % launch.returncode)
        if time.time() > deadline:
            raise LocalizeError('no ROS master within %.0f s (see nodes.log)' % timeout_s)
        time.sleep(0.1)


def _stop(launch):
    import signal
    if launch.poll() is None:
        os.killpg(launch.pid, signal.SIGINT)
        try:
            launch.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
