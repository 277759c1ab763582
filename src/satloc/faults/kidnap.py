"""Kidnapping (issue 11, part 3): a drive in which the car jumps, and how fast the filter finds
it again.

  python3 -m satloc.faults.kidnap make --dataset DATASET --out KIDNAPPED --cut 10 --resume 40
  python3 -m satloc.faults.kidnap evaluate --dataset KIDNAPPED --results OUT

`make` splices a dataset: its frames [cut, resume) (seconds from the first frame) are left out
and the later ones are re-stamped to follow on at once, so the drive goes on at the same clock
while the car is suddenly (resume - cut) s of road further on, as a teleport in the simulator
would put it. Every stamped message of drive.bag (stereo images, camera_info,
ground_truth/odom) and ground_truth.tum are spliced alike; /tf_static is kept; map/ is a link
to the source's. The stamps are patched in the serialized messages (their header comes first),
so the images are never decoded.

`evaluate` reads OUT/trajectory_pf_online.tum against the spliced ground truth and reports
the time from the jump until the error stays below 5 m (DESIGN §4's convergence criterion);
it exits 1 unless that is within --limit (60 s, issue 11).
"""
import argparse
import json
import math
import os
import struct
import sys

import numpy as np

from satloc.tum import TumError, atomic_write_text, read_tum

# Message types whose serialized form starts with a std_msgs/Header (seq, stamp.secs, stamp.nsecs).
STAMPED_TYPES = ('sensor_msgs/Image', 'sensor_msgs/CameraInfo', 'nav_msgs/Odometry', 'sensor_msgs/NavSatFix',
                 'sensor_msgs/PointCloud2', 'geometry_msgs/PoseWithCovarianceStamped')
STATIC_TOPICS = ('/tf_static', 'tf_static')
RECOVERED_M = 5.0   # DESIGN §4: converged once the error stays below this
RECOVERY_LIMIT_S = 60.0  # issue 11: the filter must converge again within 60 s of the jump
SPLICE_FILE = 'kidnap.json'


class KidnapError(ValueError):
    """A bad input; the message names the file, topic or option."""


def _ns(stamp_s):
    """A TUM stamp (6 decimals) as integer nanoseconds."""
    return int(round(stamp_s * 1e6)) * 1000


def _header_ns(data):
    _, secs, nsecs = struct.unpack_from('<III', data, 0)
    return secs * 1_000_000_000 + nsecs


def _with_header_ns(data, ns):
    out = bytearray(data)
    struct.pack_into('<II', out, 4, ns // 1_000_000_000, ns % 1_000_000_000)
    return bytes(out)


def splice_plan(stamps, cut_s, resume_s):
    """(k1, k2, shift_ns): frames [0, k1) and [k2, N) are kept and frame k2 takes frame k1's stamp."""
    if not 0.0 < cut_s < resume_s:
        raise KidnapError('need 0 < --cut (%g s) < --resume (%g s)' % (cut_s, resume_s))
    t0 = stamps[0]
    k1 = int(np.searchsorted(stamps, t0 + cut_s - 1e-6))
    k2 = int(np.searchsorted(stamps, t0 + resume_s - 1e-6))
    if k2 >= len(stamps) - 1 or k1 >= k2:
        raise KidnapError('--resume %g s is at or beyond the end of the drive (%.1f s)' % (resume_s, stamps[-1] - t0))
    return k1, k2, _ns(stamps[k2]) - _ns(stamps[k1])


def make_kidnapped(dataset, out, cut_s, resume_s, compression='lz4', progress=None):
    """Writes the spliced dataset into `out` (see the module doc); returns its summary dict,
    also written to out/kidnap.json."""
    import rosbag  # noqa: WPS433 (ROS only where a bag is written)
    import rospy
    gt_path, bag_path = os.path.join(dataset, 'ground_truth.tum'), os.path.join(dataset, 'drive.bag')
    for path in (gt_path, bag_path, os.path.join(dataset, 'map')):
        if not os.path.exists(path):
            raise KidnapError('%s: missing (a dataset needs drive.bag, ground_truth.tum and map/)' % path)
    try:
        gt = read_tum(gt_path)
    except TumError as e:
        raise KidnapError(str(e)) from None
    k1, k2, shift = splice_plan(gt.stamps, cut_s, resume_s)
    cut_ns, resume_ns = _ns(gt.stamps[k1]), _ns(gt.stamps[k2])
    os.makedirs(out, exist_ok=True)
    counts = {}
    tmp = os.path.join(out, '.drive.bag.partial')
    try:
        with rosbag.Bag(bag_path) as src, rosbag.Bag(tmp, 'w', compression=compression) as dst:
            for topic, msg, t in src.read_messages(raw=True):
                datatype, data = msg[0], msg[1]
                if topic in STATIC_TOPICS:
                    dst.write(topic, msg, t, raw=True)
                    continue
                if datatype not in STAMPED_TYPES:
                    raise KidnapError('%s: topic %s has type %s, which this splice cannot re-stamp'
                                      % (bag_path, topic, datatype))
                ns = _header_ns(data)
                if ns >= resume_ns:
                    msg = (datatype, _with_header_ns(data, ns - shift)) + tuple(msg[2:])
                    t = rospy.Time(nsecs=t.to_nsec() - shift)
                elif ns >= cut_ns:
                    continue
                dst.write(topic, msg, t, raw=True)
                counts[topic] = counts.get(topic, 0) + 1
                if progress:
                    progress(topic)
        os.replace(tmp, os.path.join(out, 'drive.bag'))
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    keep = np.r_[0:k1, k2:len(gt.stamps)]
    stamps = np.where(keep < k1, gt.stamps[keep], gt.stamps[keep] - shift * 1e-9)
    lines = ['# %s spliced by satloc.faults.kidnap: frames %d-%d left out, the rest %.3f s earlier\n'
             % (os.path.abspath(dataset), k1, k2 - 1, shift * 1e-9)]
    for t, p, q in zip(stamps, gt.positions[keep], gt.quaternions[keep]):
        lines.append('%.6f %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n' % ((t,) + tuple(p) + tuple(q)))
    atomic_write_text(os.path.join(out, 'ground_truth.tum'), ''.join(lines))
    link = os.path.join(out, 'map')
    if os.path.islink(link):
        os.unlink(link)
    if not os.path.exists(link):
        os.symlink(os.path.realpath(os.path.join(dataset, 'map')), link)
    summary = {
        'source': os.path.abspath(dataset), 'cut_s': cut_s, 'resume_s': resume_s,
        'frames_kept': int(len(keep)), 'frames_dropped': int(k2 - k1),
        'jump_stamp': float(gt.stamps[k1]),  # the stamp at which the car is somewhere else
        'jump_m': float(np.linalg.norm(gt.positions[k2, :2] - gt.positions[k1, :2])),
        'drive_after_jump_s': float(gt.stamps[-1] - gt.stamps[k2]),
        'messages': counts,
    }
    atomic_write_text(os.path.join(out, SPLICE_FILE), json.dumps(summary, indent=1) + '\n')
    return summary


def _yaws(q):
    qx, qy, qz, qw = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def recovery(trajectory_tum, ground_truth_tum, jump_stamp, threshold_m=RECOVERED_M):
    """How the estimate fared around the jump at `jump_stamp`: the error (no alignment, poses
    associated by stamp within 1 ms) and `recovered_after_s`, the time from the jump until the
    error stays below threshold_m to the end (None if it never does)."""
    try:
        est, gt = read_tum(trajectory_tum), read_tum(ground_truth_tum)
    except TumError as e:
        raise KidnapError(str(e)) from None
    idx = np.clip(np.searchsorted(gt.stamps, est.stamps), 1, len(gt.stamps) - 1)
    idx = np.where(np.abs(gt.stamps[idx - 1] - est.stamps) < np.abs(gt.stamps[idx] - est.stamps), idx - 1, idx)
    ok = np.abs(gt.stamps[idx] - est.stamps) < 1e-3
    if ok.sum() < 2:
        raise KidnapError('%s: no pose shares a stamp with %s' % (trajectory_tum, ground_truth_tum))
    stamps, err = est.stamps[ok], np.linalg.norm(est.positions[ok, :2] - gt.positions[idx[ok], :2], axis=1)
    dyaw = _yaws(est.quaternions[ok]) - _yaws(gt.quaternions[idx[ok]])
    heading = np.degrees(np.abs(np.arctan2(np.sin(dyaw), np.cos(dyaw))))
    before, after = stamps < jump_stamp - 1e-6, stamps >= jump_stamp - 1e-6
    if not after.any():
        raise KidnapError('%s ends before the jump at %.3f' % (trajectory_tum, jump_stamp))
    bad = np.nonzero(after & (err >= threshold_m))[0]
    if len(bad) == 0:
        recovered = 0.0
    elif bad[-1] == len(err) - 1:
        recovered = None
    else:
        recovered = float(stamps[bad[-1] + 1] - jump_stamp)
    settled = after & (stamps >= jump_stamp + (recovered if recovered is not None else math.inf))
    return {
        'recovered_after_s': recovered,
        'threshold_m': threshold_m,
        'max_error_before_jump_m': float(err[before].max()) if before.any() else None,
        'max_error_after_jump_m': float(err[after].max()),
        'max_error_after_recovery_m': float(err[settled].max()) if settled.any() else None,
        'heading_max_after_recovery_deg': float(heading[settled].max()) if settled.any() else None,
        'final_error_m': float(err[-1]),
        'frames': int(len(err)),
        'drive_after_jump_s': float(stamps[-1] - jump_stamp),
    }


def evaluate(dataset, results, threshold_m=RECOVERED_M):
    """recovery() of results/trajectory_pf_online.tum on a dataset made by make_kidnapped."""
    try:
        with open(os.path.join(dataset, SPLICE_FILE), encoding='utf-8') as f:
            jump = float(json.load(f)['jump_stamp'])
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise KidnapError('%s: not a kidnapped dataset (%s unreadable: %s)'
                          % (dataset, SPLICE_FILE, e)) from None
    return recovery(os.path.join(results, 'trajectory_pf_online.tum'), os.path.join(dataset, 'ground_truth.tum'),
                    jump, threshold_m)


def passed(result, limit_s=RECOVERY_LIMIT_S):
    """(ok, message): issue 11's criterion, back under 5 m for good within limit_s of the jump."""
    t = result['recovered_after_s']
    if t is None:
        return False, 'not recovered: the error is %.1f m at the end' % result['final_error_m']
    if t > limit_s:
        return False, 'recovered after %.1f s, more than %.0f s' % (t, limit_s)
    return True, 'recovered after %.1f s (then at most %.2f m off)' % (t, result['max_error_after_recovery_m'])


def main(argv=None):
    parser = argparse.ArgumentParser(prog='kidnap', description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    make = sub.add_parser('make', help='splice a dataset into a kidnapped one')
    make.add_argument('--dataset', required=True)
    make.add_argument('--out', required=True)
    make.add_argument('--cut', type=float, required=True, help='s from the start: the jump happens here')
    make.add_argument('--resume', type=float, required=True, help='s from the start: where the car lands')
    ev = sub.add_parser('evaluate', help='time to recover from the jump')
    ev.add_argument('--dataset', required=True)
    ev.add_argument('--results', required=True)
    ev.add_argument('--threshold', type=float, default=RECOVERED_M)
    ev.add_argument('--limit', type=float, default=RECOVERY_LIMIT_S,
                    help='exit 1 unless recovered within this many s of the jump')
    args = parser.parse_args(argv)
    try:
        if args.command == 'make':
            result = make_kidnapped(args.dataset, args.out, args.cut, args.resume)
        else:
            result = evaluate(args.dataset, args.results, args.threshold)
    except KidnapError as e:
        print('kidnap: %s' % e, file=sys.stderr)
        return 2
    print(json.dumps(result, indent=1))
    if args.command == 'evaluate':
        ok, message = passed(result, args.limit)
        print('kidnap: %s' % message, file=sys.stderr)
        return 0 if ok else 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
