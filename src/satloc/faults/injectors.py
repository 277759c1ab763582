"""The faults themselves: each rewrites the stream of stereo frames that localize plays into a
running chain (satloc.playback.Playback.frames), or acts on the chain while it plays.

A frame is (stamp, {topic: msg}) with the four STEREO_TOPICS; an injector may drop a frame,
repeat it, re-stamp it, corrupt its messages, add messages on other topics (declared in
`topics`), or do something at a frame (kill a node). It records the ground-truth stamp of
every frame it re-stamps (truth_stamp), so that the outcome is measured against the truth.
ROS message types are imported where they are used: the catalogue itself imports without ROS.
"""
import copy
import os
import signal

import numpy as np

LEFT, RIGHT = 'stereo/left/image_rect', 'stereo/right/image_rect'
LEFT_INFO, RIGHT_INFO = 'stereo/left/camera_info', 'stereo/right/camera_info'


def _key(stamp_s):
    return int(round(stamp_s * 1e6))


class Injector:
    """Plays the frames as they are, in frames [first, last) calls at(); subclasses rewrite."""
    topics = {}

    def __init__(self, first=60, last=None):
        self.first, self.last = first, (first + 1 if last is None else last)
        self.truth_stamp = {}  # published stamp key -> ground-truth stamp (s), for re-stamped frames
        self.playback = None
        self.events = []  # (frame index, what was done), for the report

    def stream(self, frames, playback):
        for i, (stamp, frame) in enumerate(frames):
            if self.first <= i < self.last:
                yield from self.at(i, stamp, frame)
            else:
                yield stamp, frame

    def at(self, i, stamp, frame):
        yield stamp, frame

    def restamped(self, stamp, frame, new_stamp, topics=None):
        """A deep copy of frame with the headers of topics (all) at new_stamp."""
        out = {t: copy.deepcopy(m) for t, m in frame.items()}
        for t in topics or list(out):
            out[t].header.stamp = new_stamp
        self.truth_stamp[_key(new_stamp.to_sec())] = stamp.to_sec()
        return new_stamp, out


class Drop(Injector):
    """Frames [first, last) never come (a USB hiccup, a driver restart)."""

    def at(self, i, stamp, frame):
        return iter(())


class Duplicate(Injector):
    """Each frame of the window comes twice, with the same stamp."""

    def at(self, i, stamp, frame):
        yield stamp, frame
        yield stamp, {t: copy.deepcopy(m) for t, m in frame.items()}


class Freeze(Injector):
    """The camera freezes: the frames of the window carry the images of the frame before, with
    their own (new) stamps."""

    def stream(self, frames, playback):
        held = None
        for i, (stamp, frame) in enumerate(frames):
            if i == self.first - 1:
                held = frame
            if self.first <= i < self.last and held is not None:
                frozen = {t: copy.deepcopy(m) for t, m in held.items()}
                for m in frozen.values():
                    m.header.stamp = stamp
                yield stamp, frozen
            else:
                yield stamp, frame


class Reorder(Injector):
    """Pairs of frames of the window come swapped: stamps go back by one period."""

    def stream(self, frames, playback):
        pending = None
        for i, (stamp, frame) in enumerate(frames):
            if self.first <= i < self.last and (i - self.first) % 2 == 0:
                pending = (stamp, frame)
                continue
            yield stamp, frame
            if pending is not None:
                yield pending
                pending = None


class Desync(Injector):
    """The right camera's stamps lag the left ones by offset_s (a trigger fault)."""

    def __init__(self, offset_s=0.03, **kw):
        super().__init__(**kw)
        self.offset_s = offset_s

    def at(self, i, stamp, frame):
        import rospy
        out = {t: copy.deepcopy(m) for t, m in frame.items()}
        for t in (RIGHT, RIGHT_INFO):
            out[t].header.stamp = stamp + rospy.Duration.from_sec(self.offset_s)
        yield stamp, out


def _pixels(msg):
    """An 8-bit Image's pixels as (h, w, channels) uint8."""
    channels = 1 if msg.encoding == 'mono8' else 3
    rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
    return rows[:, :msg.width * channels].reshape(msg.height, msg.width, channels)


def _set_pixels(msg, pixels, encoding=None):
    msg.encoding = encoding or msg.encoding
    msg.height, msg.width = pixels.shape[:2]
    msg.step = pixels.shape[1] * pixels.dtype.itemsize * (pixels.shape[2] if pixels.ndim == 3 else 1)
    msg.data = np.ascontiguousarray(pixels).tobytes()


def _rewrite_images(frame, rewrite):
    """A copy of frame whose two images went through rewrite(msg, pixels) (in place on msg)."""
    out = dict(frame)
    for t in (LEFT, RIGHT):
        m = out[t] = copy.deepcopy(frame[t])
        rewrite(m, _pixels(m))
    return out


class Encoding(Injector):
    """Both images of the window in another encoding: 16UC1 (a depth camera's), bgra8, or
    garbage (a valid header over too few bytes of noise)."""

    def __init__(self, kind, **kw):
        super().__init__(**kw)
        self.kind = kind

    def at(self, i, stamp, frame):
        import cv2

        def rewrite(m, px):
            if self.kind == '16UC1':
                grey = px[..., 0] if px.shape[2] == 1 else cv2.cvtColor(px, cv2.COLOR_BGR2GRAY)
                _set_pixels(m, grey.astype(np.uint16) * 256, '16UC1')
            elif self.kind == 'bgra8':
                _set_pixels(m, cv2.cvtColor(px, cv2.COLOR_BGR2BGRA), 'bgra8')
            else:
                m.data = np.random.default_rng(i).integers(0, 256, len(m.data) // 3, np.uint8).tobytes()
        yield stamp, _rewrite_images(frame, rewrite)


class Resize(Injector):
    """The right image of the window at 3/4 of the size that its camera_info gives."""

    def at(self, i, stamp, frame):
        import cv2
        out = dict(frame)
        m = out[RIGHT] = copy.deepcopy(frame[RIGHT])
        px = _pixels(m)
        _set_pixels(m, cv2.resize(px, (m.width * 3 // 4, m.height * 3 // 4), interpolation=cv2.INTER_AREA))
        yield stamp, out


class CameraInfo(Injector):
    """Both camera_info of the window all zero, or with NaN in K and P and a zero size."""

    def __init__(self, kind, **kw):
        super().__init__(**kw)
        self.kind = kind

    def at(self, i, stamp, frame):
        out = dict(frame)
        for t in (LEFT_INFO, RIGHT_INFO):
            m = out[t] = copy.deepcopy(frame[t])
            if self.kind == 'zero':
                m.K, m.P, m.R, m.D = [0.0] * 9, [0.0] * 12, [0.0] * 9, []
            else:
                m.K, m.P = [float('nan')] * 9, [float('nan')] * 12
                m.width = m.height = 0
        yield stamp, out


class Photometric(Injector):
    """Both images of the window black (a tunnel), saturated (glare), or blurred (defocus, rain:
    a Gaussian of sigma 4 px)."""

    def __init__(self, kind, **kw):
        super().__init__(**kw)
        self.kind = kind

    def at(self, i, stamp, frame):
        import cv2

        def rewrite(m, px):
            if self.kind == 'black':
                px = np.zeros_like(px)
            elif self.kind == 'saturated':
                px = np.full_like(px, 255)
            else:
                px = cv2.GaussianBlur(px, (0, 0), 4.0).reshape(px.shape)
            _set_pixels(m, px)
        yield stamp, _rewrite_images(frame, rewrite)


def _cloud(stamp, frame_id, kind):
    """A PointCloud2 of x, y, z float32 in frame_id: NaN and Inf points, or no point at all."""
    from sensor_msgs import point_cloud2
    from std_msgs.msg import Header
    header = Header(stamp=stamp, frame_id=frame_id)
    if kind == 'empty':
        return point_cloud2.create_cloud_xyz32(header, [])
    bad = [(float('nan'), 0.0, 5.0), (float('inf'), 1.0, 5.0), (0.0, float('-inf'), 5.0), (0.0, 0.0, float('nan'))]
    return point_cloud2.create_cloud_xyz32(header, bad * 500)


class BadCloud(Injector):
    """Between the frames of the window, stereo/points2 also carries a bad cloud: NaN and Inf
    points, or an empty cloud, half a period after the frame's stamp."""

    def __init__(self, kind, **kw):
        super().__init__(**kw)
        self.kind = kind
        from sensor_msgs.msg import PointCloud2
        self.topics = {'stereo/points2': PointCloud2}

    def at(self, i, stamp, frame):
        import rospy
        out = dict(frame)
        out['stereo/points2'] = _cloud(stamp + rospy.Duration.from_sec(0.05), frame[LEFT].header.frame_id, self.kind)
        yield stamp, out


class Loop(Injector):
    """The bag plays to its end, then again from the start: time jumps back by the drive's
    length (rosbag play --loop), and the car is back at the start. As a user does after a
    loop, the playback sends initialpose again (from the ground truth of the first frame)."""

    def stream(self, frames, playback):
        from satloc.playback import bag_frames
        first = None
        for stamp, frame in frames:
            first = first or stamp
            yield stamp, frame
        self.end_index = len(playback.stamps)
        self.events.append((self.end_index, 'the bag starts again: time jumps back'))
        if playback.ground_truth and first is not None:
            import time
            playback._initial_pose(first)
            time.sleep(0.5)  # let pf_localizer take it before the first frame of the loop
        yield from bag_frames(playback.bag_path)


class JumpBack(Injector):
    """From frame first on, every stamp is jump_s earlier (a clock set back)."""

    def __init__(self, jump_s=10.0, **kw):
        super().__init__(**kw)
        self.jump_s = jump_s

    def stream(self, frames, playback):
        import rospy
        shift = rospy.Duration.from_sec(-self.jump_s)
        for i, (stamp, frame) in enumerate(frames):
            yield (self.restamped(stamp, frame, stamp + shift) if i >= self.first else (stamp, frame))


class ClockPause(Injector):
    """Under use_sim_time, the player's /clock stops for pause_s at frame first. With frames
    (a player paused: rosbag play's space bar), the frames stop too and go on where they were;
    without (a clock that stalls while the camera runs), the frames keep coming, stamped ahead of
    the nodes' time, for the frames [first, last), and the clock then jumps to them."""

    def __init__(self, pause_s=8.0, frames=True, **kw):
        super().__init__(**kw)
        self.pause_s, self.frames = pause_s, frames

    def stream(self, frames, playback):
        for i, (stamp, frame) in enumerate(frames):
            if i == self.first and self.frames:
                self.events.append((i, 'player paused for %.0f s' % self.pause_s))
                playback.pause(self.pause_s)
            elif i == self.first:
                self.events.append((i, '/clock stalls; the frames go on'))
                playback.clock.paused = True
            elif i == self.last and not self.frames:
                self.events.append((i, '/clock goes on'))
                playback.clock.paused = False
            yield stamp, frame


def node_pid(node):
    """The process id of a node of the chain (by its XML-RPC getPid), or None."""
    import xmlrpc.client
    import rosgraph
    from satloc.localize import name
    try:
        uri = rosgraph.Master('/faults').lookupNode(name(node))
        code, _, pid = xmlrpc.client.ServerProxy(uri).getPid('/faults')
        return pid if code == 1 else None
    except Exception:  # noqa: BLE001: no such node, or it is just dying
        return None


class Kill(Injector):
    """At frame first, kill -9 of a node's process (with respawn, roslaunch starts it again)."""

    def __init__(self, node, **kw):
        super().__init__(**kw)
        self.node = node
        self.pids = {}

    def at(self, i, stamp, frame):
        from satloc.localize import NODES
        self.pids = {n: node_pid(n) for n in NODES + ('nodelet_manager',)}
        pid = self.pids.get(self.node)
        if pid is None:
            self.events.append((i, 'no process for %s' % self.node))
        else:
            os.kill(pid, signal.SIGKILL)
            self.events.append((i, 'kill -9 %s (pid %d)' % (self.node, pid)))
        yield stamp, frame


def _bomb_png(side=60000):
    """A PNG that claims side x side grey pixels (3.6 GB at 60000) in a few hundred bytes."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff)
    header = struct.pack('>IIBBBBB', side, side, 8, 0, 0, 0, 0)
    return (b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', header) + chunk(b'IDAT', zlib.compress(b'\0' * (side + 1) * 64))
            + chunk(b'IEND', b''))


def break_bundle(folder, kind):
    """Breaks the map bundle in folder (a copy) as kind says; returns what it did."""
    import yaml
    with open(os.path.join(folder, 'map.yaml'), encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    satellite = os.path.join(folder, doc['satellite'])
    if kind == 'missing':
        os.remove(satellite)
    elif kind == 'truncated':
        data = open(satellite, 'rb').read()
        open(satellite, 'wb').write(data[:len(data) // 3])
    elif kind == 'corrupt':
        size = os.path.getsize(satellite)
        open(satellite, 'wb').write(np.random.default_rng(0).integers(0, 256, size, np.uint8).tobytes())
    elif kind == 'bomb':
        open(satellite, 'wb').write(_bomb_png())
    elif kind == 'wrong_type':
        text = open(os.path.join(folder, 'map.yaml'), encoding='utf-8').read()
        text = '\n'.join('resolution: a quarter of a metre' if line.startswith('resolution:') else line
                         for line in text.splitlines()) + '\n'
        open(os.path.join(folder, 'map.yaml'), 'w', encoding='utf-8').write(text)
    else:
        raise ValueError('unknown map fault %r' % kind)
    return '%s: %s' % (kind, os.path.basename(satellite) if kind != 'wrong_type' else 'map.yaml resolution')


def copy_bundle(dataset, out):
    import shutil
    folder = os.path.join(out, 'map')
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(os.path.join(dataset, 'map'), folder)
    return folder


class MapFault(Injector):
    """The map bundle breaks. at 'start': map_server starts on the broken bundle, which it must
    refuse by name (and localize then names the missing layers). at 'reload': the bundle breaks
    under a running chain at frame first, and map_server/reload must keep the previous map."""

    def __init__(self, kind, at='reload', **kw):
        super().__init__(**kw)
        self.kind, self.when = kind, at
        self.folder = None

    def prepare(self, dataset, out):
        """The bundle that the run uses (a copy, broken now when at == 'start')."""
        self.folder = copy_bundle(dataset, out)
        if self.when == 'start':
            self.events.append((None, break_bundle(self.folder, self.kind)))
        return self.folder

    def at(self, i, stamp, frame):
        if self.when == 'reload' and i == self.first:
            import rospy
            from std_srvs.srv import Trigger
            from satloc.localize import name
            self.events.append((i, break_bundle(self.folder, self.kind)))
            try:
                reply = rospy.ServiceProxy(name('map_server/reload'), Trigger)()
                self.events.append((i, 'reload: %s %s' % (reply.success, reply.message)))
            except (rospy.ServiceException, rospy.ROSException) as e:
                self.events.append((i, 'reload: %s' % e))
        yield stamp, frame


class LeaveMap(Injector):
    """The map bundle covers only the west part of the drive (x below cut_x): the car drives
    off it. The bundle is cropped from the dataset's (satellite, road, origin kept consistent)."""

    def __init__(self, keep=0.6, **kw):
        super().__init__(first=0, last=0, **kw)
        self.keep = keep

    def prepare(self, dataset, out):
        from satloc.mapbundle import load_bundle, write_bundle
        b = load_bundle(os.path.join(dataset, 'map'))
        cols = int(b.satellite.shape[1] * self.keep)
        folder = os.path.join(out, 'map')
        write_bundle(folder, b.satellite[:, :cols], b.resolution, b.origin, b.geo_origin,
                     road=None if b.road is None else b.road[:, :cols])
        self.events.append((None, 'map cropped to its west %.0f %% (%d of %d columns)'
                            % (100 * self.keep, cols, b.satellite.shape[1])))
        return folder


class Kidnap(Injector):
    """The car is kidnapped: the dataset is spliced (satloc.faults.kidnap) so that at cut_s it
    jumps to where it is at resume_s. The spliced drive is made once, beside the source drive
    (DATA/<drive>_kidnapped); the window ends at the jump."""

    def __init__(self, cut_s, resume_s):
        super().__init__(first=0, last=-1)  # the window ends at the jump, which stream() marks
        self.cut_s, self.resume_s = cut_s, resume_s
        self.jump_stamp = None

    def prepare_dataset(self, dataset):
        import json
        from satloc.faults import kidnap
        folder = os.path.abspath(dataset).rstrip('/') + '_kidnapped'
        summary_path = os.path.join(folder, kidnap.SPLICE_FILE)
        if not os.path.isfile(summary_path):  # made once, through a side folder
            import shutil
            partial = folder + '.partial'
            shutil.rmtree(partial, ignore_errors=True)
            os.makedirs(partial)
            kidnap.make_kidnapped(dataset, partial, self.cut_s, self.resume_s)
            shutil.rmtree(folder, ignore_errors=True)
            os.rename(partial, folder)  # its map/ is an absolute symlink to the source's
        with open(summary_path, encoding='utf-8') as f:
            summary = json.load(f)
        self.jump_stamp = summary['jump_stamp']
        self.events.append((None, 'the car jumps %.0f m at %.3f' % (summary['jump_m'], self.jump_stamp)))
        return folder

    def evaluate(self, dataset, out):
        """satloc.faults.kidnap's figure: seconds from the jump until the error stays under 5 m."""
        from satloc.faults import kidnap
        try:
            return {'recovered_after_s': kidnap.evaluate(dataset, out)['recovered_after_s']}
        except (kidnap.KidnapError, OSError, ValueError) as e:
            return {'recovered_after_s': None, 'evaluate_error': str(e)}

    def stream(self, frames, playback):
        for stamp, frame in frames:
            if self.end_index is None and stamp.to_sec() >= self.jump_stamp - 1e-6:
                self.end_index = len(playback.stamps)
            yield stamp, frame


class Foreign(Injector):
    """Faults that hit the estimate (issue 13): the frames of the window carry the images of the
    frames `offset` later, with their own stamps, as from another part of the drive. One frame
    is a false step of offset frame periods' travel; a longer window is a false stretch that
    VO follows, between a false step in and one out."""

    def __init__(self, offset, **kw):
        super().__init__(**kw)
        self.offset = offset

    def stream(self, frames, playback):
        import collections
        source, ahead, i = iter(frames), collections.deque(), 0
        while True:
            wanted = self.offset + 1 if self.first <= i < self.last else 1
            while len(ahead) < wanted:
                nxt = next(source, None)
                if nxt is None:
                    break
                ahead.append(nxt)
            if not ahead:
                return
            stamp, frame = ahead.popleft()
            if i == self.last and playback is not None:
                # The frames were read ahead, so the runner's count of them ends the window early.
                self.end_index = len(playback.stamps)
            if self.first <= i < self.last and len(ahead) >= self.offset:
                shown = {t: copy.deepcopy(m) for t, m in ahead[self.offset - 1][1].items()}
                for m in shown.values():
                    m.header.stamp = stamp
                self.events.append((i, 'the images of frame %d' % (i + self.offset)))
                frame = shown
            yield stamp, frame
            i += 1


class ShiftedSatellite(Injector):
    """The satellite image is misregistered: shifted by (east, north) metres against the road
    layer and the map frame (the edge filled with the image's mean)."""

    def __init__(self, east_m=5.0, north_m=0.0, **kw):
        super().__init__(first=0, last=0, **kw)
        self.east_m, self.north_m = east_m, north_m

    def prepare(self, dataset, out):
        from satloc.mapbundle import load_bundle, write_bundle
        b = load_bundle(os.path.join(dataset, 'map'))
        du, dv = int(round(self.east_m / b.resolution)), int(round(-self.north_m / b.resolution))
        shifted = np.empty_like(b.satellite)
        shifted[...] = b.satellite.reshape(-1, 3).mean(axis=0).astype(np.uint8)
        h, w = b.satellite.shape[:2]
        src = b.satellite[max(0, -dv):h - max(0, dv), max(0, -du):w - max(0, du)]
        shifted[max(0, dv):max(0, dv) + src.shape[0], max(0, du):max(0, du) + src.shape[1]] = src
        folder = os.path.join(out, 'map')
        write_bundle(folder, shifted, b.resolution, b.origin, b.geo_origin, road=b.road)
        self.events.append((None, 'satellite shifted %.1f m east, %.1f m north (%d, %d px)'
                            % (self.east_m, self.north_m, du, -dv)))
        return folder


class RoadMissing(Injector):
    """The road map lacks the road driven: road cells within radius_m of the ground truth
    between the fractions start and end of the drive are cleared."""

    def __init__(self, start=0.3, end=0.6, radius_m=8.0, **kw):
        super().__init__(first=0, last=0, **kw)
        self.start, self.end, self.radius_m = start, end, radius_m

    def prepare(self, dataset, out):
        from satloc.mapbundle import load_bundle, write_bundle
        from satloc.tum import read_tum
        b = load_bundle(os.path.join(dataset, 'map'))
        if b.road is None:
            raise ValueError('%s has no road layer to take a road from' % os.path.join(dataset, 'map'))
        gt = read_tum(os.path.join(dataset, 'ground_truth.tum'))
        n = len(gt.stamps)
        xy = gt.positions[int(self.start * n):int(self.end * n), :2]
        u, v = b.map_to_pixel(xy[:, 0], xy[:, 1])
        road = b.road.copy()
        r = int(np.ceil(self.radius_m / b.resolution))
        vv, uu = np.mgrid[-r:r + 1, -r:r + 1]
        disc = vv ** 2 + uu ** 2 <= r * r
        cleared = 0
        for cu, cv in zip(np.round(u).astype(int), np.round(v).astype(int)):
            rows, cols = cv + vv[disc], cu + uu[disc]
            ok = (rows >= 0) & (rows < b.height) & (cols >= 0) & (cols < b.width)
            cleared += int(road[rows[ok], cols[ok]].sum())
            road[rows[ok], cols[ok]] = False
        folder = os.path.join(out, 'map')
        write_bundle(folder, b.satellite, b.resolution, b.origin, b.geo_origin, road=road)
        self.events.append((None, 'road cleared within %.0f m of the drive from %.0f to %.0f %% (%d cells)'
                            % (self.radius_m, 100 * self.start, 100 * self.end, cleared)))
        return folder
