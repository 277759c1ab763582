"""localize's ROS I/O: it plays a drive.bag's stereo frames into the chain that
launch/localize.launch brought up, in lockstep or at a rate, and collects what comes back.

A Playback keeps everything it has received, so that an interrupted run (Ctrl-C, SIGTERM)
still yields the trajectory and timing of the frames done so far (result()).
"""
import collections
import sys
import threading
import time

import numpy as np

from satloc.localize import (GROUND_TRUTH_TOPIC, LATENCY_TOPICS, MAP_LAYERS, STATIC_TOPICS, STEREO_TOPICS,
                             LocalizeError,
                             dropped_by_stage, frame_schedule, info_values, name, stream_frames)

INIT_SIGMA_XY_M = 5.0
INIT_SIGMA_YAW_RAD = 0.0873  # 5 deg
# Set by the localize tool's SIGINT / SIGTERM handler. The playback stops at its next wait (a
# well-defined point), never in the middle of a rospy call, so what it has is consistent.
stop_requested = threading.Event()


class StopRequested(Exception):
    """The run was asked to stop (Ctrl-C, SIGTERM)."""


# The chain's own links that lockstep waits on: each subscriber must be connected before the
# first frame goes out, as nothing is sent again.
CHAIN_TOPICS = ('stereo/points2', 'vo/odometry', 'topview/features')


def inbound_topics(bus_info):
    """The topics of the connected inbound links in a node's getBusInfo rows
    ([id, peer, direction, transport, topic, connected, ...], as roscpp and rospy give them)."""
    return {row[4] for row in bus_info if len(row) > 5 and row[2] == 'i' and row[5]}


def _linked_in(master, node, topic):
    """Whether `node` has a connected inbound link on `topic`; a node that cannot be asked
    (gone since it registered) does not hold the chain up."""
    import xmlrpc.client
    import rosgraph
    try:
        code, _, info = xmlrpc.client.ServerProxy(master.lookupNode(node)).getBusInfo('/localize')
    except (OSError, xmlrpc.client.Error, rosgraph.MasterException):
        return True
    return code != 1 or topic in inbound_topics(info)


def wait_for(condition, timeout_s, what):
    import rospy
    deadline = time.time() + timeout_s
    while not condition():
        if stop_requested.is_set():
            raise StopRequested()
        if rospy.is_shutdown():
            raise LocalizeError('ROS shut down while waiting for %s' % what)
        if time.time() > deadline:
            raise LocalizeError('no %s within %.0f s' % (what, timeout_s))
        time.sleep(0.002)


def _key(stamp):
    """A stamp as whole microseconds: pf_localizer's stamps go through a double."""
    return int(round(stamp.to_sec() * 1e6))


class _Inbox:
    """The messages of a topic by stamp key, with their wall time of arrival."""

    def __init__(self, topic, msg_type):
        import rospy
        self.got, self.arrived = {}, {}
        self.sub = rospy.Subscriber(name(topic), msg_type, self._on, queue_size=50)

    def _on(self, msg):
        k = _key(msg.header.stamp)
        self.got[k] = msg
        self.arrived.setdefault(k, time.time())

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


def bag_frames(bag_path, other=None):
    """The bag's complete stereo frames, streamed in bag order; its ground truth goes to other."""
    import rosbag
    topics = list(STEREO_TOPICS) + ([GROUND_TRUTH_TOPIC] if other else [])
    with rosbag.Bag(bag_path) as bag:
        yield from stream_frames(((t, m) for t, m, _ in bag.read_messages(topics=topics + ['/' + t for t in topics])),
                                 other)


def wait_for_map(timeout_s):
    """Waits for map_server's latched layers (raw, not decoded: they can be large)."""
    import rospy
    seen = set()
    subs = [rospy.Subscriber(name(t), rospy.AnyMsg, lambda m, t=t: seen.add(t), queue_size=1) for t in MAP_LAYERS]
    wait_for(lambda: len(seen) == len(MAP_LAYERS), timeout_s, 'map_server layers (%s)' % ', '.join(MAP_LAYERS))
    for sub in subs:
        sub.unregister()


def initial_pose_msg(pose, stamp):
    """initialpose in map at stamp: N((x, y, yaw), 5 m, 5 deg)."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    msg = PoseWithCovarianceStamped()
    msg.header.stamp, msg.header.frame_id = stamp, 'map'
    x, y, yaw = pose
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = np.sin(yaw / 2.0), np.cos(yaw / 2.0)
    cov = np.zeros(36)
    cov[0] = cov[7] = INIT_SIGMA_XY_M ** 2
    cov[35] = INIT_SIGMA_YAW_RAD ** 2
    msg.pose.covariance = cov.tolist()
    return msg


def save_trajectories(timeout_s=60.0):
    """Calls pf_localizer/save_trajectory; raises naming the reason when it fails."""
    import rospy
    from std_srvs.srv import Trigger
    service = name('pf_localizer/save_trajectory')
    try:
        rospy.wait_for_service(service, timeout_s)
        r = rospy.ServiceProxy(service, Trigger)()
    except (rospy.ROSException, rospy.ServiceException) as e:
        raise LocalizeError('%s: %s' % (service, e)) from None
    if not r.success:
        raise LocalizeError('%s failed: %s' % (service, r.message))


def save_map(timeout_s=60.0):
    """Calls cloud_mapper/save (OUT/cloud.ply, OUT/overlay.png) when cloud_mapper runs; raises
    naming the reason when the call fails."""
    import rospy
    from std_srvs.srv import Trigger
    service = name('cloud_mapper/save')
    try:
        rospy.wait_for_service(service, 2.0)
    except rospy.ROSException:
        return False  # started with mapper:=false
    try:
        r = rospy.ServiceProxy(service, Trigger)()
    except rospy.ServiceException as e:
        raise LocalizeError('%s: %s' % (service, e)) from None
    if not r.success:
        raise LocalizeError('%s failed: %s' % (service, r.message))
    return True


class _NoBar:
    def update(self, n):
        pass

    def set_postfix_str(self, text):
        pass

    def close(self):
        pass


def progress_bar(total, enabled):
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
        return tqdm(total=total, unit='frame', desc='localize', file=sys.stderr)
    except ImportError:
        return _NoBar()


class _PlayClock:
    """Drive seconds since the first frame, which set a frame's wall time at a rate. Each frame
    advances it by its step from the last; a step back in time (a bag loop, a jump back) or one
    of more than MAX_STEP_S plays one NOMINAL_STEP_S later, rather than never or much later."""
    MAX_STEP_S, NOMINAL_STEP_S = 5.0, 0.1

    def __init__(self):
        self.last = None
        self.drive_s = 0.0

    def advance(self, stamp_s):
        if self.last is not None:
            step = stamp_s - self.last
            self.drive_s += step if 0.0 <= step <= self.MAX_STEP_S else self.NOMINAL_STEP_S
        self.last = stamp_s
        return self.drive_s


def clock_time(last, next_s, rate, wall_s):
    """The drive time at wall time wall_s: last = (stamp s, wall s) of the last frame played (None:
    no frame yet, no time); then on at the rate (None: lockstep, held), up to the next frame's
    stamp next_s (None: not known yet, held); never back to an earlier next_s."""
    if last is None:
        return None
    stamp_s, played_s = last
    if rate is None or next_s is None or next_s <= stamp_s:
        return stamp_s
    return min(next_s, stamp_s + (wall_s - played_s) * rate)


class SimClock:
    """/clock for a chain under use_sim_time, as `rosbag play --clock` gives it: HZ times a second,
    the drive time, from the stamp of the last frame played on towards the next one's at the rate
    (in lockstep, the last frame's stamp). Nothing is published before the first frame, nor while
    paused (a player's pause: the nodes' time stands still)."""
    HZ = 100.0

    def __init__(self, rate):
        import rospy
        from rosgraph_msgs.msg import Clock
        self._msg = Clock
        self.pub = rospy.Publisher('/clock', Clock, queue_size=10)
        self.rate, self.paused = rate, False
        self._lock = threading.Lock()
        self._base = self._next = None  # (stamp s, wall s) of the last frame; the next frame's stamp s
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name='sim_clock', daemon=True)
        self._thread.start()

    def now_s(self):
        """The drive time to publish now, or None before the first frame."""
        with self._lock:
            return clock_time(self._base, self._next, self.rate, time.time())

    def upcoming(self, stamp_s):
        """The next frame is stamped stamp_s: the clock goes on towards it."""
        with self._lock:
            self._next = stamp_s

    def frame(self, stamp_s):
        """A frame stamped stamp_s is played now: the clock is at its stamp (unless paused)."""
        with self._lock:
            self._base, self._next = (stamp_s, time.time()), None
        self._publish()

    def _publish(self):
        import rospy
        t = self.now_s()
        if t is not None and not self.paused:
            self.pub.publish(self._msg(clock=rospy.Time.from_sec(t)))

    def _run(self):
        while not self._done.wait(1.0 / self.HZ):
            try:
                self._publish()
            except Exception:  # rospy shut down under the thread: nothing left to clock
                return

    def stop(self):
        self._done.set()
        self._thread.join(1.0)


class Playback:
    """Plays a bag into the chain. rate None = lockstep; R > 0 = real time times R. clock: publish
    /clock at the frames' stamps, for a chain started with use_sim_time."""

    def __init__(self, bag_path, ground_truth=None, rate=None, progress=True, frame_timeout_s=30.0, window=1,
                 fault=None, clock=False, duration_s=None):
        import rospy  # noqa: F401
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from nav_msgs.msg import Odometry, OccupancyGrid
        self.bag_path, self.ground_truth, self.rate = bag_path, ground_truth, rate
        self.progress, self.timeout_s = progress, frame_timeout_s
        # The first frame's answers may also wait on one-off work: pf_localizer builds its map
        # from the layers (tens of seconds for a 5 km world on a busy machine) before a global
        # start, the nodes allocate their buffers. connect() sets it to the map's timeout.
        self.first_timeout_s = frame_timeout_s
        # Lockstep: at most this many frames in the chain at once. 1 waits for every stage
        # before the next frame; 2 lets stereo_depth and visual_odometry start on a frame while
        # topview_builder and pf_localizer finish the one before, which keeps both cores busy.
        # Every node still gets every frame in order, so the run stays deterministic.
        if window < 1:
            raise LocalizeError('lockstep window %s: must be at least 1 frame' % window)
        self.window = window
        # Only the first duration_s of the drive (None: all of it); the frames after are not played.
        self.duration_s = duration_s
        self._in_flight = collections.deque()
        self.inbox = {'vo': _Inbox('vo/odometry', Odometry), 'vo_info': _Inbox('vo/info', DiagnosticArray),
                      'topview': _Inbox('topview/features', OccupancyGrid),
                      'pf': _Inbox('pf/pose', PoseWithCovarianceStamped),
                      'pf_info': _Inbox('pf/info', DiagnosticArray)}
        self.stamps, self.sent = [], []  # published frames and their wall times
        self.t0 = self.t_end = None
        self._keep = None
        # The fault suite (satloc.faults) rewrites the stream of frames: drops, duplicates,
        # corrupts or re-stamps them, adds messages on other topics, or acts (kills a node).
        self.fault = fault
        self.clock = clock  # a SimClock once connected
        self.paused_s = 0.0  # wall s that a paused player added to the rate's schedule

    def pause(self, seconds):
        """The player pauses for seconds (its /clock included), then goes on where it was."""
        if self.clock:
            self.clock.paused = True
        try:
            if stop_requested.wait(seconds):
                raise StopRequested()
        finally:
            self.paused_s += seconds
            if self.clock:
                self.clock.paused = False

    def connect(self, map_timeout_s=300.0):
        """Publishes the bag's /tf_static and waits for the chain's subscribers and the map."""
        import rospy
        import tf2_ros
        from sensor_msgs.msg import CameraInfo, Image
        static, self.count = read_static(self.bag_path)
        self._broadcaster = tf2_ros.StaticTransformBroadcaster()
        self._broadcaster.sendTransform(static)
        if self.clock:
            self.clock = SimClock(self.rate)
        from nav_msgs.msg import Odometry
        self.pubs = {t: rospy.Publisher(name(t), t.endswith('camera_info') and CameraInfo or Image, queue_size=4)
                     for t in STEREO_TOPICS}
        self.truth_pub = rospy.Publisher(name(GROUND_TRUTH_TOPIC), Odometry, queue_size=50)
        for topic, msg_type in (self.fault.topics.items() if self.fault else ()):
            self.pubs[topic] = rospy.Publisher(name(topic), msg_type, queue_size=4)
        wait_for(self._stereo_taken, 60.0, 'visual_odometry and stereo_depth subscribers on %s' % ', '.join(STEREO_TOPICS))
        # The links inside the chain too: a first frame sent before topview_builder had
        # subscribed stereo/points2 was lost, and lockstep then waited in vain for its top view.
        wait_for(self._chain_linked, 60.0, 'the chain\'s links (%s) and its outputs' % ', '.join(CHAIN_TOPICS))
        time.sleep(0.5)  # registered is not yet connected: let the TCP links come up
        wait_for_map(map_timeout_s)
        self.first_timeout_s = max(self.timeout_s, map_timeout_s)

    def _stereo_taken(self):
        """Both visual_odometry and stereo_depth take the stereo topics: as two nodes, each has its
        connection; as nodelets, their manager has one for both."""
        import rosgraph
        _, subscribers, _ = rosgraph.Master('/localize').getSystemState()
        subscribers = {topic: set(nodes) for topic, nodes in subscribers}
        nodes, manager = {name('visual_odometry'), name('stereo_depth')}, name('nodelet_manager')
        for topic, pub in self.pubs.items():
            takers = subscribers.get(name(topic), set())
            if not (nodes <= takers or manager in takers) or pub.get_num_connections() < len(takers & (nodes | {manager})):
                return False
        return True

    def _chain_linked(self):
        import rosgraph
        master = rosgraph.Master('/localize')
        _, subscribers, _ = master.getSystemState()
        subscribers = dict(subscribers)
        # As a nodelet, topview_builder's subscription is its manager's; it subscribes before it
        # advertises topview/features, which the inbox's connection below then vouches for.
        takers = {name('topview_builder'), name('nodelet_manager')}
        linked = bool(takers & set(subscribers.get(name('stereo/points2'), [])))
        if not (linked and all(box.sub.get_num_connections() >= 1 for box in self.inbox.values())):
            return False
        # Registered is not connected. On a loaded machine lockstep once waited in vain for the
        # second frame's pf/pose, and map -> odom never came: most likely pf_localizer was not yet
        # connected to topview/features when the first two top views went out.
        import rospy
        topics = [name(t) for t in CHAIN_TOPICS]
        return all(_linked_in(master, node, topic) for topic in topics for node in subscribers.get(topic, ())
                   if node != rospy.get_name())

    def _publish(self, frame, stamp):
        if self.clock:
            self.clock.frame(stamp.to_sec())
        for topic in STEREO_TOPICS:
            if topic in frame:  # a fault may leave one out
                self.pubs[topic].publish(frame[topic])
        for topic, msg in frame.items():
            if topic not in STEREO_TOPICS:
                self.pubs[topic].publish(msg)
        self.stamps.append(stamp)
        self.sent.append(time.time())

    def _initial_pose(self, stamp):
        import rospy
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from satloc.localize import start_pose
        pub = rospy.Publisher(name('initialpose'), PoseWithCovarianceStamped, queue_size=1, latch=True)
        wait_for(lambda: pub.get_num_connections() > 0, self.timeout_s, 'pf_localizer subscriber on initialpose')
        pub.publish(initial_pose_msg(start_pose(self.ground_truth, stamp.to_sec()), stamp))
        wait_for(lambda: self.inbox['pf'].has(stamp), self.first_timeout_s,
                 'pf/pose answering initialpose (pf_localizer)')
        self._keep = pub

    def _wait_stages(self, stamp):
        """Lockstep: waits for each stage in turn, naming the one that is silent (the first
        frame's for as long as the map may take, see first_timeout_s)."""
        t, box = stamp.to_sec(), self.inbox
        timeout_s = self.first_timeout_s if stamp == self.stamps[0] else self.timeout_s
        wait_for(lambda: box['vo'].has(stamp) and box['vo_info'].has(stamp), timeout_s,
                 'vo/odometry and vo/info (visual_odometry) for the frame at %.3f s' % t)
        wait_for(lambda: box['topview'].has(stamp), timeout_s,
                 'topview/features (stereo_depth -> topview_builder) for the frame at %.3f s' % t)
        wait_for(lambda: box['pf'].has(stamp), timeout_s, 'pf/pose (pf_localizer) for the frame at %.3f s' % t)

    def frames(self):
        """The bag's frames, as the fault (if any) rewrites them."""
        frames = bag_frames(self.bag_path, lambda topic, msg: self.truth_pub.publish(msg))
        return self.fault.stream(frames, self) if self.fault else frames

    def play(self):
        """Plays every frame; returns when the chain has answered (or given up on) the last."""
        bar = progress_bar(self.count, self.progress)
        play_clock = _PlayClock()
        try:
            for stamp, frame in self.frames():
                if stop_requested.is_set():
                    raise StopRequested()
                if self.t0 is None:
                    self.t0 = time.time()
                    if self.ground_truth:
                        self._initial_pose(stamp)
                if self.duration_s is not None and self.stamps and stamp.to_sec() - self.stamps[0].to_sec() > self.duration_s + 1e-6:
                    break
                drive_s = play_clock.advance(stamp.to_sec())
                if self.rate is not None and self.stamps:
                    # The clock starts at the first frame, once it is answered.
                    if self.clock:
                        self.clock.upcoming(stamp.to_sec())
                    delay = frame_schedule([0.0, drive_s], self.rate, self.sent[0] + self.paused_s)[1] - time.time()
                    if delay > 0 and stop_requested.wait(delay):
                        raise StopRequested()
                self._publish(frame, stamp)
                if self.rate is None:
                    self._in_flight.append(stamp)
                    while self._in_flight and (len(self._in_flight) >= self.window or len(self.stamps) == 1):
                        self._wait_stages(self._in_flight.popleft())
                elif len(self.stamps) == 1:
                    self._wait_stages(stamp)
                bar.update(1)
                if self.rate is not None:
                    bar.set_postfix_str('dropped %d' % self.dropped()['pf/pose'])
            if len(self.stamps) < 2:
                raise LocalizeError('%s: fewer than 2 complete stereo frames on %s'
                                    % (self.bag_path, ', '.join(STEREO_TOPICS)))
            self._drain()
        finally:
            self.t_end = time.time()
            bar.close()
            if self.clock:
                self.clock.stop()

    def _drain(self):
        """Waits for the last frame's outputs: all of them in lockstep; at a rate, until the
        pipeline has been quiet for a while (the frames it dropped never come)."""
        last = self.stamps[-1]
        if self.rate is None:
            while self._in_flight:
                self._wait_stages(self._in_flight.popleft())
            # pf/info may follow pf/pose: wait for the last frame's, so the timing counts every frame.
            wait_for(lambda: self.inbox['pf_info'].has(last), self.timeout_s,
                     'pf/info (pf_localizer) for the last frame at %.3f s' % last.to_sec())
            return
        quiet_s, deadline = 2.0, time.time() + self.timeout_s
        while time.time() < deadline and not self.inbox['pf_info'].has(last):
            newest = max(self.inbox['pf'].arrived.values(), default=0.0)
            if time.time() - max(newest, self.sent[-1]) > quiet_s:
                break
            time.sleep(0.01)

    def dropped(self):
        box = {'vo/odometry': self.inbox['vo'], 'topview/features': self.inbox['topview'], 'pf/pose': self.inbox['pf']}
        return dropped_by_stage(self.stamps, {t: box[t].has for t, _ in LATENCY_TOPICS})

    def result(self):
        """What came back so far: (odometry messages, lost stamps, {node: ms}, {topic: latency ms},
        drive duration s, wall s, {topic: dropped frames})."""
        box, stamps = self.inbox, self.stamps
        # Each stamp once, in time order: a fault (satloc.faults) may have sent a frame twice,
        # or out of order, and a TUM file's stamps must increase.
        done = sorted({_key(s): s for s in stamps if box['vo'].has(s)}.values(), key=lambda s: s.to_sec())
        values = [info_values(box['vo_info'].get(s)) for s in done if box['vo_info'].has(s)]
        lost = [s.to_sec() for s in done if box['vo_info'].has(s)
                and info_values(box['vo_info'].get(s)).get('lost') == 'true']
        pf_values = [info_values(box['pf_info'].get(s)) for s in stamps[1:] if box['pf_info'].has(s)]
        ms = {'visual_odometry': [float(v['ms']) for v in values[1:] if 'ms' in v],  # the first has no motion
              'pf_localizer': [float(v['ms']) for v in pf_values if 'ms' in v]}
        latency = {}
        for topic, key in LATENCY_TOPICS:
            arrived = box[key].arrived
            latency[topic] = [1e3 * (arrived[_key(s)] - t) for s, t in zip(stamps, self.sent) if _key(s) in arrived]
        drive_s = (stamps[-1] - stamps[0]).to_sec() if len(stamps) > 1 else 0.0
        wall_s = (self.t_end or time.time()) - (self.t0 or time.time())
        return [box['vo'].get(s) for s in done], lost, ms, latency, drive_s, wall_s, self.dropped()
