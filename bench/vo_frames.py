#!/usr/bin/python3
"""Extracts a dataset's rectified grey pairs for satloc_vo_replay (offline VO checks).

    vo_frames.py --dataset DATASET --out FRAMES_DIR [--every N] [--max-frames M]

Writes FRAMES_DIR/NNNNNN_left.png and NNNNNN_right.png (grey), FRAMES_DIR/frames.txt
("index stamp" per complete pair, in time order), FRAMES_DIR/camera.yaml (fx, fy, cx, cy,
baseline from the right camera_info P, and base_T_camera from /tf_static as 16 numbers,
row-major) and, when the dataset has one, FRAMES_DIR/ground_truth_camera.tum: the left
optical frame in map at the pair stamps."""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'src'))

PROG = 'vo_frames'
LEFT, RIGHT = 'stereo/left/image_rect', 'stereo/right/image_rect'
RINFO = 'stereo/right/camera_info'


def grey(msg):
    """A sensor_msgs/Image (mono8, rgb8, bgr8) as a grey uint8 array."""
    import cv2
    channels = {'mono8': 1, 'rgb8': 3, 'bgr8': 3}.get(msg.encoding)
    if channels is None:
        raise ValueError('unsupported encoding %r' % msg.encoding)
    a = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)[:, :msg.width * channels]
    if channels == 1:
        return np.ascontiguousarray(a)
    a = a.reshape(msg.height, msg.width, 3)
    return cv2.cvtColor(a, cv2.COLOR_RGB2GRAY if msg.encoding == 'rgb8' else cv2.COLOR_BGR2GRAY)


def transform_matrix(t):
    from satloc.tum import quaternion_to_matrix
    T = np.eye(4)
    q = t.rotation
    T[:3, :3] = quaternion_to_matrix([q.x, q.y, q.z, q.w])[0]
    T[:3, 3] = [t.translation.x, t.translation.y, t.translation.z]
    return T


def base_T_camera(static, base, camera):
    """Chains /tf_static from base down to camera (a tree walk over child -> parent)."""
    parent = {tf.child_frame_id.lstrip('/'): tf for tf in static}
    T = np.eye(4)
    frame = camera
    while frame != base:
        if frame not in parent:
            raise ValueError('/tf_static has no chain %s -> %s' % (base, camera))
        tf = parent[frame]
        T = transform_matrix(tf.transform) @ T
        frame = tf.header.frame_id.lstrip('/')
    return T


def write_gt(dataset, out, stamps, bTc):
    from satloc.tum import matrix_to_quaternion, quaternion_to_matrix
    path = os.path.join(dataset, 'ground_truth.tum')
    if not os.path.isfile(path):
        return
    rows = np.loadtxt(path, comments='#')
    with open(os.path.join(out, 'ground_truth_camera.tum'), 'w') as f:
        for s in stamps:
            i = int(np.argmin(np.abs(rows[:, 0] - s)))
            T = np.eye(4)
            T[:3, :3] = quaternion_to_matrix(rows[i, 4:8])[0]
            T[:3, 3] = rows[i, 1:4]
            C = T @ bTc
            q = matrix_to_quaternion(C[:3, :3][None])[0]
            f.write('%.6f %s %s\n' % (s, ' '.join('%.6f' % x for x in C[:3, 3]), ' '.join('%.9f' % x for x in q)))


def extract(dataset, out, every, max_frames=None):
    import cv2
    import rosbag
    bag_path = os.path.join(dataset, 'drive.bag')
    if not os.path.isfile(bag_path):
        raise ValueError('no drive.bag in %s' % dataset)
    os.makedirs(out, exist_ok=True)
    pending, stamps, info, static, camera_frame = {}, [], None, [], None
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages(topics=[LEFT, RIGHT, RINFO, '/tf_static', 'tf_static']):
            if 'tf_static' in topic:
                static.extend(msg.transforms)
                continue
            if topic == RINFO:
                info = msg
                continue
            s = msg.header.stamp.to_sec()
            if topic == LEFT:
                camera_frame = msg.header.frame_id.lstrip('/')
            pending.setdefault(s, {})[topic] = msg
            if len(pending[s]) == 2:
                pair = pending.pop(s)
                if max_frames is not None and len(stamps) >= max_frames:
                    continue
                index = len(stamps)
                stamps.append(s)
                if index % every == 0:
                    cv2.imwrite(os.path.join(out, '%06d_left.png' % index), grey(pair[LEFT]))
                    cv2.imwrite(os.path.join(out, '%06d_right.png' % index), grey(pair[RIGHT]))
    if info is None or not stamps:
        raise ValueError('%s has no %s or no complete %s/%s pair' % (bag_path, RINFO, LEFT, RIGHT))
    bTc = base_T_camera(static, 'base_link', camera_frame)
    with open(os.path.join(out, 'frames.txt'), 'w') as f:
        for i, s in enumerate(stamps):
            if i % every == 0:
                f.write('%d %.6f\n' % (i, s))
    P = info.P
    with open(os.path.join(out, 'camera.yaml'), 'w') as f:
        f.write('fx: %.9g\nfy: %.9g\ncx: %.9g\ncy: %.9g\nbaseline: %.9g\n' %
                (P[0], P[5], P[2], P[6], -P[3] / P[0]))
        f.write('base_T_camera: [%s]\n' % ', '.join('%.9g' % x for x in bTc.ravel()))
    write_gt(dataset, out, [s for i, s in enumerate(stamps) if i % every == 0], bTc)
    return len(stamps[::every])


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--dataset', required=True, help='a dataset folder (DESIGN §4)')
    parser.add_argument('--out', required=True, help='the frames folder to write')
    parser.add_argument('--every', type=int, default=1, help='keep every N-th pair (default 1)')
    parser.add_argument('--max-frames', type=int, default=None, help='stop after M pairs')
    args = parser.parse_args(argv)
    try:
        n = extract(args.dataset, args.out, max(1, args.every), args.max_frames)
    except (ValueError, OSError) as e:
        print('%s: error: %s' % (PROG, e), file=sys.stderr)
        return 2
    print('%s: %d pairs -> %s' % (PROG, n, args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
