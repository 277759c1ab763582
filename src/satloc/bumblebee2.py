"""The BumbleBee2 bring-up's helpers (scripts/bumblebee2_driver): is camera1394stereo there,
what to tell the user when it is not, and the per-camera calibration files it reads."""
import os
import subprocess

import yaml

DRIVER_PKG = 'camera1394stereo'
DRIVER_TYPE = 'camera1394stereo_node'
# What the rest of the chain reads from a driver (relative to the launch namespace).
EXPECTED_TOPICS = ('stereo/left/image_raw', 'stereo/right/image_raw',
                   'stereo/left/camera_info', 'stereo/right/camera_info')
CALIBRATION_KEYS = ('image_width', 'image_height', 'camera_name', 'distortion_model', 'camera_matrix',
                    'distortion_coefficients', 'rectification_matrix', 'projection_matrix')


class CalibrationError(ValueError):
    """A malformed calibration; the message names the file and the field."""


def driver_installed(rospack='rospack'):
    """True when `rospack find camera1394stereo` finds the driver package."""
    try:
        return subprocess.run([rospack, 'find', DRIVER_PKG], capture_output=True).returncode == 0
    except OSError:
        return False


def missing_driver_message(namespace='/'):
    """What to install, and what another driver must publish instead."""
    ns = namespace.rstrip('/') + '/'
    topics = '\n'.join('  %s%s' % (ns, t) for t in EXPECTED_TOPICS)
    return ('bumblebee2: the %s driver is not installed (Debian 12 does not package it).\n'
            'Build it from source into your catkin workspace (the srv/camera1394stereo repository,\n'
            'with libdc1394-dev), or start any stereo driver that publishes:\n%s\n'
            'with distorted images and their calibration; satloc rectifies them (image_proc).'
            % (DRIVER_PKG, topics))


def split_calibration(path, out_dir):
    """Writes the left and right sections of config/bumblebee2.yaml as two camera_info_manager
    files in out_dir; returns their file:// URLs (left, right)."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.safe_load(f) or {}
    except (OSError, yaml.YAMLError) as e:
        raise CalibrationError('%s: cannot read: %s' % (path, e)) from None
    urls = []
    for side in ('left', 'right'):
        cam = data.get(side) if isinstance(data, dict) else None
        if not isinstance(cam, dict):
            raise CalibrationError('%s: no "%s" calibration section' % (path, side))
        missing = [k for k in CALIBRATION_KEYS if k not in cam]
        if missing:
            raise CalibrationError('%s: %s misses %s' % (path, side, ', '.join(missing)))
        for key, size in (('camera_matrix', 9), ('projection_matrix', 12), ('rectification_matrix', 9)):
            values = (cam[key] or {}).get('data') if isinstance(cam[key], dict) else None
            if not isinstance(values, list) or len(values) != size:
                raise CalibrationError('%s: %s.%s.data must hold %d numbers' % (path, side, key, size))
        os.makedirs(out_dir, exist_ok=True)
        target = os.path.join(out_dir, 'bumblebee2_%s.yaml' % side)
        with open(target, 'w', encoding='utf-8') as f:
            yaml.safe_dump({k: cam[k] for k in CALIBRATION_KEYS}, f, default_flow_style=None)
        urls.append('file://' + os.path.abspath(target))
    return tuple(urls)


def baseline_m(right_projection):
    """The stereo baseline (m) from the right camera's 3x4 projection matrix (row-major)."""
    return -right_projection[3] / right_projection[0]
