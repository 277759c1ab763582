#!/usr/bin/python3
"""Extracts the simulator frames that have ground-truth disparity into the folder layout of
satloc_bench_stereo --sim: <id>.pfm, <id>_label.png, <id>_left.png and <id>_right.png.

    stereo_sim_frames.py --dataset DATASET --out FRAMES_DIR

DATASET/gt_disparity/NNNNNN.pfm belongs to frame NNNNNN, the NNNNNN-th (from 0) message of
stereo/left/image_rect and of stereo/right/image_rect in DATASET/drive.bag."""
import argparse
import glob
import os
import shutil
import sys

import numpy as np

PROG = 'stereo_sim_frames'


def image_array(msg):
    """A sensor_msgs/Image as a BGR or grey uint8 array (mono8, rgb8, bgr8)."""
    channels = {'mono8': 1, 'rgb8': 3, 'bgr8': 3}.get(msg.encoding)
    if channels is None:
        raise ValueError('unsupported encoding %r' % msg.encoding)
    a = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)[:, :msg.width * channels]
    a = a.reshape(msg.height, msg.width, channels)
    if msg.encoding == 'rgb8':
        a = a[:, :, ::-1]
    return np.ascontiguousarray(a if channels == 3 else a[:, :, 0])


def extract(dataset, out):
    import cv2
    import rosbag
    gt_dir = os.path.join(dataset, 'gt_disparity')
    wanted = {int(os.path.splitext(os.path.basename(p))[0]): p
              for p in glob.glob(os.path.join(gt_dir, '*.pfm'))}
    if not wanted:
        raise ValueError('no ground-truth disparity (*.pfm) in %s' % gt_dir)
    bag_path = os.path.join(dataset, 'drive.bag')
    if not os.path.isfile(bag_path):
        raise ValueError('no drive.bag in %s' % dataset)
    os.makedirs(out, exist_ok=True)
    counts = {'stereo/left/image_rect': 0, 'stereo/right/image_rect': 0}
    written = 0
    with rosbag.Bag(bag_path) as bag:
        for topic, msg, _ in bag.read_messages(topics=list(counts)):
            index = counts[topic]
            counts[topic] += 1
            if index not in wanted:
                continue
            side = 'left' if 'left' in topic else 'right'
            cv2.imwrite(os.path.join(out, '%06d_%s.png' % (index, side)), image_array(msg))
            written += 1
    for index, pfm in wanted.items():
        shutil.copy(pfm, os.path.join(out, '%06d.pfm' % index))
        label = os.path.join(gt_dir, '%06d_label.png' % index)
        if os.path.isfile(label):
            shutil.copy(label, os.path.join(out, '%06d_label.png' % index))
    if written != 2 * len(wanted):
        raise ValueError('%s has images for %d of the %d ground-truth frames' %
                         (bag_path, written // 2, len(wanted)))
    return len(wanted)


def main(argv=None):
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--dataset', required=True, help='a simulated dataset folder (DESIGN §4)')
    parser.add_argument('--out', required=True, help='the frames folder to write')
    args = parser.parse_args(argv)
    try:
        n = extract(args.dataset, args.out)
    except (ValueError, OSError) as e:
        print('%s: error: %s' % (PROG, e), file=sys.stderr)
        return 2
    except Exception as e:  # rosbag's own errors (a truncated or foreign file)
        print('%s: error: cannot read %s: %s' % (PROG, args.dataset, e), file=sys.stderr)
        return 2
    print('%s: %d frames -> %s' % (PROG, n, args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
