"""localize: the pipeline's nodes on a dataset, frame by frame (DESIGN §5).

This first form (issue 6) brings up the nodes that exist, today visual_odometry, on a
dataset's drive.bag played in lockstep: each stereo frame is published only after the
last stage has answered the previous one, so the run is deterministic and drops nothing.
It records OUT/trajectory_vo.tum (base_link in odom at the image stamps), OUT/vo_lost.txt,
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
NODES = ('visual_odometry',)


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
    if args.init != 'known':
        raise LocalizeError('--init %s: only "known" exists until the particle filter does' % args.init)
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


def group_frames(messages):
    """Complete stereo frames from (topic, msg) pairs: a list of (stamp, {topic: msg}) in
    stamp order, with each of STEREO_TOPICS once; incomplete stamps are dropped."""
    frames = {}
    for topic, msg in messages:
        name = topic.lstrip('/')
        if name in STEREO_TOPICS:
            frames.setdefault(msg.header.stamp, {})[name] = msg
    return [(s, f) for s, f in sorted(frames.items()) if len(f) == len(STEREO_TOPICS)]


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


def launch_xml(overrides):
    """The bring-up of the nodes that exist, with the overrides as rosparams."""
    lines = ['<launch>', '  <include file="$(find satloc)/launch/visual_odometry.launch"/>']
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


def play_lockstep(bag_path, progress=True, frame_timeout_s=30.0):
    """Publishes the bag's frames one by one, each after the VO answered the previous one.
    Returns (odometry messages, lost stamps, per-frame ms, drive duration in s)."""
    import rosbag
    import rospy
    import tf2_ros
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    got = {}
    info = {}
    rospy.Subscriber('vo/odometry', Odometry, lambda m: got.__setitem__(m.header.stamp, m), queue_size=50)
    rospy.Subscriber('vo/info', DiagnosticArray, lambda m: info.__setitem__(m.header.stamp, m), queue_size=50)
    with rosbag.Bag(bag_path) as bag:
        static = [tf for _, m, _ in bag.read_messages(topics=list(STATIC_TOPICS)) for tf in m.transforms]
        frames = group_frames((t, m) for t, m, _ in bag.read_messages(
            topics=list(STEREO_TOPICS) + ['/' + t for t in STEREO_TOPICS]))
    if not static:
        raise LocalizeError('%s: no /tf_static (the base_link -> camera extrinsics)' % bag_path)
    if len(frames) < 2:
        raise LocalizeError('%s: fewer than 2 complete stereo frames on %s' % (bag_path, ', '.join(STEREO_TOPICS)))
    broadcaster = tf2_ros.StaticTransformBroadcaster()
    broadcaster.sendTransform(static)
    pubs = {t: rospy.Publisher(t, type(frames[0][1][t]), queue_size=4) for t in STEREO_TOPICS}
    _wait(lambda: all(p.get_num_connections() > 0 for p in pubs.values()), 60.0,
          'visual_odometry subscriber on %s' % ', '.join(STEREO_TOPICS))
    bar = _progress(len(frames), progress)
    for stamp, frame in frames:
        for topic in STEREO_TOPICS:
            pubs[topic].publish(frame[topic])
        _wait(lambda: stamp in got and stamp in info, frame_timeout_s,
              'vo/odometry and vo/info for the frame at %.3f s' % stamp.to_sec())
        bar.update(1)
    bar.close()
    stamps = [s for s, _ in frames]
    values = [info_values(info[s]) for s in stamps]
    lost = [s.to_sec() for s, v in zip(stamps, values) if v.get('lost') == 'true']
    ms = [float(v['ms']) for v in values[1:] if 'ms' in v]  # the first frame has no motion
    return [got[s] for s in stamps], lost, ms, (stamps[-1] - stamps[0]).to_sec()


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


def bring_up(out, overrides, port):
    """Starts a master and the nodes with roslaunch; returns the process."""
    path = os.path.join(out, 'localize.launch')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(launch_xml(overrides))
    log = open(os.path.join(out, 'nodes.log'), 'w', encoding='utf-8')
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    return subprocess.Popen(['roslaunch', '-p', str(port), path], stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def run(args, evaluate_cmd):
    """The whole run; returns the metrics dict. Raises LocalizeError on a failed stage."""
    check_options(args)
    overrides = read_overrides(args.config) if args.config else {}
    os.makedirs(args.out, exist_ok=True)
    port = free_port()
    os.environ['ROS_MASTER_URI'] = 'http://127.0.0.1:%d' % port
    launch = bring_up(args.out, overrides, port)
    try:
        import rospy
        import rosgraph
        _wait_master(rosgraph, launch, 30.0)
        rospy.init_node('localize', anonymous=True, disable_signals=True)
        t0 = time.time()
        odometry, lost, ms, drive_s = play_lockstep(os.path.join(args.dataset, 'drive.bag'), not args.quiet)
        wall = time.time() - t0
    finally:
        _stop(launch)
    write_trajectory(os.path.join(args.out, 'trajectory_vo.tum'), odometry)
    with open(os.path.join(args.out, 'vo_lost.txt'), 'w', encoding='utf-8') as f:
        f.write('# stamps (s) of the frames visual_odometry flagged lost\n')
        f.writelines('%.9f\n' % s for s in lost)
    with open(os.path.join(args.out, 'timing.json'), 'w', encoding='utf-8') as f:
        json.dump(timing_summary(wall, drive_s, {'visual_odometry': ms}), f, indent=1)
    with open(os.path.join(args.out, 'run.json'), 'w', encoding='utf-8') as f:
        json.dump({'dataset': os.path.abspath(args.dataset), 'init': args.init, 'mode': 'lockstep',
                   'nodes': list(NODES), 'config': args.config}, f, indent=1)
    return evaluate(args, evaluate_cmd)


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
