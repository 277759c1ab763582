"""localize: the pipeline's nodes on a dataset, frame by frame (DESIGN §5).

It brings up the whole chain (launch/localize.launch: map_server, stereo_depth,
visual_odometry, topview_builder, pf_localizer, all under the namespace /satloc) on its own
master and plays the dataset's drive.bag in one of two modes:
- lockstep: each stereo frame is published only after every stage has answered the previous
  one (vo/odometry, topview/features, pf/pose), so the run is deterministic and drops nothing;
- rate R: each frame at its bag time divided by R on the wall clock, without waiting; a frame
  that gets no pf/pose is dropped, and timing.json counts them (and which stage lost them).
--init known sends initialpose from the first ground-truth pose (5 m, 5 deg); --init global
starts pf_localizer in global mode. At the end, or on Ctrl-C / SIGTERM with what was done so
far, it calls pf_localizer/save_trajectory (OUT/trajectory_pf_{online,smoothed}.tum) and
writes OUT/trajectory_vo.tum (base_link in odom at the image stamps), OUT/vo_lost.txt,
OUT/timing.json and OUT/run.json (each written atomically), then runs evaluate, which writes
OUT/metrics.json.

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

from satloc.tum import atomic_write_text

STEREO_TOPICS = ('stereo/left/image_rect', 'stereo/right/image_rect',
                 'stereo/left/camera_info', 'stereo/right/camera_info')
STATIC_TOPICS = ('/tf_static', 'tf_static')
GROUND_TRUTH_TOPIC = 'ground_truth/odom'  # republished as it is, for rviz
NODES = ('map_server', 'stereo_depth', 'visual_odometry', 'topview_builder', 'pf_localizer', 'cloud_mapper')
# pf_localizer's inputs (--record-pf-inputs), as bench/pf_replay.py reads them, and their recorder.
PF_INPUTS_BAG = 'pf_inputs.bag'
PF_INPUT_TOPICS = ('vo/odometry', 'topview/features', 'map/road_likelihood', 'map/satellite_features_distance',
                   'map/road', 'map/satellite_features')
RECORDER = 'pf_inputs_recorder'
# Lockstep waits for the transforms a stage needs instead of giving up after the live
# defaults (0.1-0.2 s): on a loaded machine visual_odometry's odom -> base_link can come later
# than the cloud of the same frame, and a top view built without it would make the run depend
# on timing. --config overrides these too.
LOCKSTEP_PARAMS = {'topview_builder': {'tf_timeout': 30.0}, 'cloud_mapper': {'tf_timeout': 30.0}}
NAMESPACE = '/satloc'  # of the nodes and topics that localize.launch brings up
# The outputs whose arrival after a frame is published gives each stage's latency.
LATENCY_TOPICS = (('vo/odometry', 'vo'), ('topview/features', 'topview'), ('pf/pose', 'pf'))
MAP_LAYERS = ('map/road_likelihood', 'map/satellite_features_distance', 'map/road')


class LocalizeError(ValueError):
    """A bad input or a failed stage; the message names the file, topic or option."""


def check_options(args):
    """Validates parsed options; raises LocalizeError naming the bad one."""
    bag = os.path.join(args.dataset, 'drive.bag')
    if not os.path.isdir(args.dataset):
        raise LocalizeError('--dataset %s: no such folder' % args.dataset)
    if not os.path.isfile(bag):
        raise LocalizeError('--dataset %s: has no drive.bag' % args.dataset)
    if getattr(args, 'window', 1) < 1:
        raise LocalizeError('--window %s: must be at least 1 frame' % args.window)
    duration = getattr(args, 'duration', None)
    if duration is not None and not (duration > 0 and np.isfinite(duration)):
        raise LocalizeError('--duration %s: must be a positive number of seconds of the drive' % duration)
    if args.rate is not None and not (args.rate > 0 and np.isfinite(args.rate)):
        raise LocalizeError('--rate %s: must be a positive number (1 = real time)' % args.rate)
    if not os.path.isfile(os.path.join(args.dataset, 'map', 'map.yaml')):
        raise LocalizeError('--dataset %s: has no map/map.yaml (the map bundle)' % args.dataset)
    if args.init == 'known' and not os.path.isfile(os.path.join(args.dataset, 'ground_truth.tum')):
        raise LocalizeError('--init known: %s has no ground_truth.tum for the start pose' % args.dataset)
    if args.rviz and not os.environ.get('DISPLAY'):
        raise LocalizeError('--rviz: no X display (DISPLAY is not set); run under a desktop or xvfb-run')
    if args.config is not None:
        read_overrides(args.config)


def merge_overrides(base, overrides):
    """{node: {param: value}} of base, with overrides' values winning."""
    merged = {node: dict(params) for node, params in base.items()}
    for node, params in overrides.items():
        merged.setdefault(node, {}).update(params)
    return merged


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


def stream_frames(messages, other=None):
    """Yields complete stereo frames (stamp, {topic: msg}) from (topic, msg) pairs as soon as each
    of STEREO_TOPICS has come for a stamp, so a long bag is never held in memory. The other
    messages go to other(topic, msg) when it is given."""
    pending = {}
    for topic, msg in messages:
        name = topic.lstrip('/')
        if name not in STEREO_TOPICS and other is not None:
            other(name, msg)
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
    """Writes nav_msgs/Odometry messages (in stamp order) as a TUM file, atomically."""
    atomic_write_text(path, trajectory_text(odometry))


def info_values(msg):
    """The key/value pairs of the first status of a diagnostic_msgs/DiagnosticArray."""
    return {kv.key: kv.value for kv in msg.status[0].values} if msg.status else {}


def _stats(values):
    v = np.asarray(values, dtype=float)
    return {'ms_median': float(np.median(v)) if len(v) else None,
            'ms_p95': float(np.percentile(v, 95)) if len(v) else None, 'frames': int(len(v))}


def timing_summary(wall_s, drive_s, node_ms, latency_ms=None, frames=None, dropped=None):
    """timing.json: wall time, realtime factor (drive duration over wall time), dropped frames,
    the per-node median and 95th percentile of the per-frame ms the nodes report themselves, and
    the latency (ms from publishing a frame to each stage's output for it).
    dropped: {stage: frames published that got no output from it}; the frames without pf/pose
    are the dropped_frames (0 in lockstep, which waits for every stage)."""
    dropped = dict(dropped or {})
    return {'wall_s': float(wall_s), 'realtime_factor': float(drive_s / wall_s) if wall_s > 0 else None,
            'frames': frames, 'dropped_frames': int(dropped.get('pf/pose', 0)), 'dropped_by_stage': dropped,
            'nodes': {name: _stats(values) for name, values in node_ms.items()},
            'latency': {topic: _stats(values) for topic, values in (latency_ms or {}).items()}}


def frame_schedule(stamps_s, rate, start_wall_s):
    """The wall time at which --rate R publishes each frame: the bag's time line, R times faster."""
    s = np.asarray(stamps_s, dtype=float)
    return start_wall_s + (s - s[0]) / rate


def dropped_by_stage(stamps, answered):
    """{topic: how many of the published stamps never got an output on it}; answered maps each
    topic of LATENCY_TOPICS to a predicate on a stamp."""
    return {topic: sum(1 for s in stamps if not answered[topic](s)) for topic, _ in LATENCY_TOPICS}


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


def first_stamp(ground_truth):
    """The stamp (s) of a TUM file's first pose."""
    from satloc.tum import read_tum
    return float(read_tum(ground_truth).stamps[0])


def start_pose(ground_truth, stamp_s):
    """(x, y, yaw) of the ground-truth pose nearest to stamp_s, the known start."""
    from satloc.tum import read_tum
    gt = read_tum(ground_truth)
    k = int(np.argmin(np.abs(gt.stamps - stamp_s)))
    qx, qy, qz, qw = gt.quaternions[k]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return float(gt.positions[k, 0]), float(gt.positions[k, 1]), float(yaw)


def launch_xml(overrides, bundle='', out='', init='known', resolution=0.25, rviz=False, nodelets=True,
               respawn=False, use_sim_time=False, mapper=True, record=''):
    """The bring-up of the whole chain (launch/localize.launch) under NAMESPACE, with the overrides
    as rosparams. localize plays the frames and the bag's own /tf_static itself, without a clock
    unless use_sim_time (then it publishes /clock, as rosbag play --clock does). record: a bag
    path for pf_localizer's inputs (launch/localize.launch's record_pf_inputs), '' for none."""
    esc = lambda v: str(v).replace('&', '&amp;').replace('"', '&quot;')  # noqa: E731
    lines = ['<launch>', '  <include file="$(find satloc)/launch/localize.launch">']
    for key, value in (('map', os.path.abspath(bundle) if bundle else ''), ('resolution', repr(resolution)),
                       ('init', init), ('output_dir', os.path.abspath(out) if out else ''),
                       ('ns', NAMESPACE.strip('/')), ('use_sim_time', 'true' if use_sim_time else 'false'), ('static_tf', 'false'),
                       ('rviz', 'true' if rviz else 'false'), ('nodelets', 'true' if nodelets else 'false'),
                       ('respawn', 'true' if respawn else 'false'), ('mapper', 'true' if mapper else 'false'),
                       ('record_pf_inputs', os.path.abspath(record) if record else '')):
        lines.append('    <arg name="%s" value="%s"/>' % (key, esc(value)))
    lines.append('  </include>')
    for node, params in overrides.items():
        for key, value in params.items():
            text = json.dumps(value) if not isinstance(value, str) else value
            lines.append('  <param name="%s/%s/%s" value="%s" type="%s"/>' % (
                NAMESPACE, node, key, text.replace('"', '&quot;'),
                {bool: 'bool', int: 'int', float: 'double'}.get(type(value), 'str')))
    return '\n'.join(lines + ['</launch>', ''])


def name(relative):
    """A topic or service of the chain, in NAMESPACE."""
    return NAMESPACE + '/' + relative


def bring_up(args, overrides, port):
    """Starts a master and the nodes with roslaunch; returns the process."""
    path = os.path.join(args.out, 'localize.launch')
    bundle = getattr(args, 'map', None) or os.path.join(args.dataset, 'map')  # the fault suite's broken maps
    atomic_write_text(path, launch_xml(overrides, bundle, args.out, args.init, bundle_resolution(bundle), args.rviz,
                                       getattr(args, 'nodelets', True), getattr(args, 'respawn', False),
                                       getattr(args, 'use_sim_time', False), getattr(args, 'mapper', True),
                                       pf_inputs_path(args)))
    log = open(os.path.join(args.out, 'nodes.log'), 'w', encoding='utf-8')
    env = dict(os.environ, ROS_MASTER_URI='http://127.0.0.1:%d' % port)
    return subprocess.Popen(['roslaunch', '-p', str(port), path], stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def pf_inputs_path(args):
    """OUT/pf_inputs.bag with --record-pf-inputs, else ''."""
    return os.path.join(args.out, PF_INPUTS_BAG) if getattr(args, 'record_pf_inputs', False) else ''


def wait_recorder(rosgraph, launch, timeout_s):
    """Waits until the recorder of pf_localizer's inputs listens to all of them, so that it misses
    no frame of the drive."""
    master = rosgraph.Master('/localize')
    deadline = time.time() + timeout_s
    topics = [name(t) for t in PF_INPUT_TOPICS]
    while True:
        subscribers = {t: nodes for t, nodes in master.getSystemState()[1]}
        missing = [t for t in topics if name(RECORDER) not in subscribers.get(t, [])]
        if not missing:
            return
        if launch.poll() is not None:
            raise LocalizeError('roslaunch exited with %d (see nodes.log)' % launch.returncode)
        if time.time() > deadline:
            raise LocalizeError('the recorder of the pf inputs did not subscribe to %s within %.0f s (see nodes.log)'
                                % (', '.join(missing), timeout_s))
        time.sleep(0.1)


def check_recording(path, frames):
    """The recorded pf inputs are closed and hold every played frame's vo/odometry; returns a
    problem to report, or None."""
    if os.path.isfile(path + '.active') or not os.path.isfile(path):
        return '%s was not closed (no %s): the recorder did not stop cleanly' % (path + '.active', path)
    import rosbag
    try:
        with rosbag.Bag(path) as bag:
            # rosbag record keeps the relative names localize.launch gives it
            counts = {t: bag.get_message_count(t) for t in PF_INPUT_TOPICS}
    except (rosbag.ROSBagException, OSError, ValueError) as e:
        return '%s: %s' % (path, e)
    if counts['vo/odometry'] < frames:
        return '%s holds %d vo/odometry messages for %d frames played' % (path, counts['vo/odometry'], frames)
    if not counts['map/road_likelihood'] or not (counts['map/satellite_features_distance'] or
                                                 counts['map/satellite_features']):
        return '%s misses map layers (%s): bench/pf_replay.py cannot replay it' % (
            path, ', '.join('%s %d' % (t, counts[t]) for t in PF_INPUT_TOPICS if t.startswith('map/')))
    return None


class Interrupted(Exception):
    """Ctrl-C or SIGTERM during a run; the partial results are written before it propagates."""


def run(args, evaluate_cmd, fault=None):
    """The whole run; returns the metrics dict. Raises LocalizeError on a failed stage, and
    Interrupted (after writing the partial results) on Ctrl-C or SIGTERM. fault (satloc.faults)
    rewrites the frames as they are played, and gets the Playback before it connects."""
    check_options(args)
    overrides = read_overrides(args.config) if args.config else {}
    if args.rate is None:
        overrides = merge_overrides(LOCKSTEP_PARAMS, overrides)
    os.makedirs(args.out, exist_ok=True)
    bag = os.path.join(args.dataset, 'drive.bag')
    ground_truth = os.path.join(args.dataset, 'ground_truth.tum') if args.init == 'known' else None
    # SATLOC_LOCALIZE_PORT fixes the master's port, to look at a run from outside (rostopic, tests).
    port = int(os.environ.get('SATLOC_LOCALIZE_PORT') or free_port())
    os.environ['ROS_MASTER_URI'] = 'http://127.0.0.1:%d' % port
    from satloc import playback as pb
    launch = bring_up(args, overrides, port)
    playback, interrupted = None, False
    from satloc.node_cpu import CpuMeter
    cpu = CpuMeter(NAMESPACE)
    try:
        import rospy
        import rosgraph
        _wait_master(rosgraph, launch, 30.0)
        rospy.init_node('localize', anonymous=True, disable_signals=True)
        playback = pb.Playback(bag, ground_truth, args.rate, not args.quiet, window=getattr(args, 'window', 1),
                               fault=fault, clock=getattr(args, 'use_sim_time', False),
                               duration_s=getattr(args, 'duration', None))
        if fault is not None:
            fault.playback = playback
        playback.connect(getattr(args, 'map_timeout_s', 300.0))
        if pf_inputs_path(args):
            wait_recorder(rosgraph, launch, 30.0)
        cpu.start()
        try:
            playback.play()
        except pb.StopRequested:
            interrupted = True
        finally:
            cpu.stop()
        if len(playback.stamps) >= 1:
            pb.save_trajectories()
            try:
                pb.save_map()
            except LocalizeError as e:  # the trajectories are written: keep going
                print('localize: the map was not saved: %s' % e, file=sys.stderr)
    except (KeyboardInterrupt, pb.StopRequested):
        interrupted = True
    finally:
        _stop(launch)
    if playback is None or not playback.stamps:
        if interrupted:
            raise Interrupted('interrupted before the first frame: nothing written')
        raise LocalizeError('%s: no frame was played' % bag)
    odometry, lost, ms, latency, drive_s, wall_s, dropped = playback.result()
    timing = timing_summary(wall_s, drive_s, ms, latency, len(playback.stamps), dropped)
    timing['cpu'] = cpu.summary(len(playback.stamps))
    if pf_inputs_path(args):
        problem = check_recording(pf_inputs_path(args), len(playback.stamps))
        if problem:
            print('localize: %s' % problem, file=sys.stderr)
    write_outputs(args, odometry, lost, timing, interrupted, len(playback.stamps), playback.count)
    metrics = evaluate(args, evaluate_cmd)
    if interrupted:
        raise Interrupted('interrupted after %d of %d frames: partial results in %s'
                          % (len(playback.stamps), playback.count, args.out))
    return metrics


def trajectory_text(odometry):
    return '# base_link in odom (visual_odometry), t x y z qx qy qz qw\n' + ''.join(
        tum_line(m.header.stamp.to_sec(), (m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z),
                 (m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
                  m.pose.pose.orientation.w)) for m in odometry)


def write_outputs(args, odometry, lost, timing, interrupted=False, frames_played=None, frames_in_bag=None):
    """The files of a run, each written atomically (a reader never sees half a file)."""
    out = args.out
    write_trajectory(os.path.join(out, 'trajectory_vo.tum'), odometry)
    atomic_write_text(os.path.join(out, 'vo_lost.txt'), '# stamps (s) of the frames visual_odometry flagged lost\n'
                      + ''.join('%.9f\n' % s for s in lost))
    atomic_write_text(os.path.join(out, 'timing.json'), json.dumps(timing, indent=1))
    mode = 'lockstep' if args.rate is None else 'rate'
    atomic_write_text(os.path.join(out, 'run.json'), json.dumps(
        {'dataset': os.path.abspath(args.dataset), 'init': args.init, 'mode': mode, 'rate': args.rate,
         'window': getattr(args, 'window', 1) if args.rate is None else None,
         'duration_s': getattr(args, 'duration', None),
         'nodelets': bool(getattr(args, 'nodelets', True)),
         'nodes': [n for n in NODES if n != 'cloud_mapper' or getattr(args, 'mapper', True)], 'config': args.config, 'interrupted': bool(interrupted),
         'frames_played': frames_played, 'frames_in_bag': frames_in_bag}, indent=1))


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
