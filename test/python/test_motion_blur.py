"""Tests of the motion blur from the exposure time (sensor.exposure_ms): known answers on
synthetic images (an edge seen on a plane while the camera moves sideways, the sky while
it turns), and the simulator's frames with and without it."""
import math
import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, 'src'))

from sim_marker import needs_sim  # noqa: E402

CAM = {'width': 320, 'height': 240, 'fx': 400.0, 'fy': 400.0, 'cx': 159.5, 'cy': 119.5}
LOW, HIGH = 40, 220


def _edge_image(column=160.0):
    """Grey LOW left of `column` (a pixel edge), HIGH from it on."""
    img = np.full((CAM['height'], CAM['width'], 3), LOW, np.uint8)
    img[:, int(column):] = HIGH
    return img


def _ramp(row):
    """(first, last) column of the values strictly between LOW and HIGH in a row profile,
    and the profile scaled to 0..1."""
    p = (row.astype(float) - LOW) / (HIGH - LOW)
    inside = np.nonzero((p > 0.01) & (p < 0.99))[0]
    return inside.min(), inside.max(), p


@needs_sim
@pytest.mark.parametrize('depth_m,speed', [(5.0, 10.0), (8.0, 20.0)])
def test_sideways_motion_spreads_an_edge_into_a_ramp_of_f_v_t_over_z(depth_m, speed):
    """A fronto-parallel plane at Z, the camera moving sideways at v for T = 5 ms: the edge
    becomes a linear ramp f v T / Z wide (4 and 5 px here), its slope 1 / width, centred on
    the edge; away from it the image is unchanged."""
    from satloc.sim import motion_blur
    T = 0.005
    width = CAM['fx'] * speed * T / depth_m
    depth = np.full((CAM['height'], CAM['width']), depth_m, np.float32)
    out = motion_blur.blur(_edge_image(), depth, CAM, [0, 0, 0], [speed * T, 0, 0])
    for r in (0, 60, 120, 239):
        first, last, p = _ramp(out[r, :, 0])
        # The ramp of a box of `width` px over the step, seen through the bilinear sampling:
        # its middle part has the slope 1 / width.
        middle = np.arange(int(math.ceil(160 - width / 2 + 1)), int(math.floor(160 + width / 2 - 1)) + 1)
        slope = np.polyfit(middle, p[middle], 1)[0] if len(middle) >= 2 else None
        print('Z %.0f m, v %.0f m/s: ramp %d..%d, slope %s (1 / %.2f px expected)' % (depth_m, speed, first, last,
                                                                                      slope, width))
        assert abs(np.interp(159.5, np.arange(CAM['width']), p) - 0.5) < 0.06   # centred on the edge
        assert 160 - width / 2 - 1.5 <= first and last <= 160 + width / 2 + 0.5
        assert (last - first + 1) >= width - 1
        assert abs(slope * width - 1.0) < 0.12
        assert np.all(out[r, :int(160 - width / 2 - 2)] == LOW) and np.all(out[r, int(160 + width / 2 + 2):] == HIGH)
    # Twice as far, half the ramp.
    far = motion_blur.blur(_edge_image(), 2 * depth, CAM, [0, 0, 0], [speed * T, 0, 0])
    a, b, _ = _ramp(far[120, :, 0])
    first, last, _ = _ramp(out[120, :, 0])
    assert abs((b - a) - (last - first) / 2) <= 1.5


@needs_sim
def test_no_motion_no_exposure_or_under_a_quarter_pixel_leaves_the_image_unchanged():
    from satloc.sim import motion_blur
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (CAM['height'], CAM['width'], 3), dtype=np.uint8)
    depth = rng.uniform(0, 30, (CAM['height'], CAM['width'])).astype(np.float32)
    assert np.array_equal(motion_blur.blur(img, depth, CAM, [0, 0, 0], [0, 0, 0]), img)
    pose = np.eye(4)
    moved = pose.copy()
    moved[:3, 3] = [0.1, 0.0, 1.5]
    rvec, tvec = motion_blur.exposure_motion(pose, moved, 0.1, 0.0)
    assert np.array_equal(motion_blur.blur(img, depth, CAM, rvec, tvec), img)
    # Under a quarter pixel of motion anywhere (a neighbour would get under 3 % of a
    # pixel): left as it is; a third of a pixel is blurred.
    plane = np.full_like(depth, 10.0)
    assert np.array_equal(motion_blur.blur(img, plane, CAM, [0, 0, 0], [0.24 * 10.0 / CAM['fx'], 0, 0]), img)
    assert not np.array_equal(motion_blur.blur(img, plane, CAM, [0, 0, 0], [0.34 * 10.0 / CAM['fx'], 0, 0]), img)


@needs_sim
def test_turning_blurs_the_sky_by_the_rotation_alone():
    """Depth 0 (sky) and a yaw of w over the exposure: the edge at the image centre moves
    from f tan(-w/2) to f tan(w/2), the same ramp at any depth (a rotation moves every
    point alike); a sideways translation moves no sky pixel."""
    from satloc.sim import motion_blur
    angle = math.radians(45.0) * 0.004   # 45 deg/s over 4 ms
    width = 2 * CAM['fx'] * math.tan(angle / 2)
    sky = np.zeros((CAM['height'], CAM['width']), np.float32)
    # A rotation about the camera's y axis (down): the image moves along x.
    out = motion_blur.blur(_edge_image(), sky, CAM, [0, angle, 0], [0, 0, 0])
    first, last, p = _ramp(out[120, :, 0])
    print('sky: ramp %d..%d, %.2f px expected' % (first, last, width))
    assert (last - first + 1) >= width - 1 and (last - first + 1) <= width + 2
    assert abs(np.interp(159.5, np.arange(CAM['width']), p) - 0.5) < 0.06
    near = motion_blur.blur(_edge_image(), np.full_like(sky, 5.0), CAM, [0, angle, 0], [0, 0, 0])
    assert np.abs(near.astype(int) - out.astype(int)).max() <= 1
    assert np.array_equal(motion_blur.blur(_edge_image(), sky, CAM, [0, 0, 0], [0.5, 0, 0]), _edge_image())


def test_exposure_motion_is_the_twist_between_poses_scaled_to_the_exposure():
    from satloc.sim import motion_blur
    a = np.eye(4)
    a[:3, 3] = [10.0, -3.0, 1.0]
    yaw = 0.2
    b = a.copy()
    b[:3, :3] = np.array([[math.cos(yaw), 0, math.sin(yaw)], [0, 1, 0], [-math.sin(yaw), 0, math.cos(yaw)]])
    b[:3, 3] = a[:3, 3] + [1.0, 0.0, 2.0]      # in a's frame (a has no rotation)
    rvec, tvec = motion_blur.exposure_motion(a, b, 0.1, 0.002)
    assert np.allclose(rvec, [0, yaw * 0.02, 0], atol=1e-12)
    assert np.allclose(tvec, [0.02, 0, 0.04], atol=1e-12)


@needs_sim
def test_simulated_frame_is_blurred_where_the_scene_moves_and_its_ground_truth_is_not():
    """A ci_small frame at speed with 0 and 8 ms: the same depth and labels (the ground
    truth of the mid-exposure instant); the near road, which moves several pixels in the
    image, loses its fine contrast; the sky far ahead hardly changes."""
    import cv2

    from satloc.sim.builder import World
    from satloc.sim.config import load_world
    from satloc.sim.simulate import render_pair
    world = load_world(preset='ci_small')
    w = World(world)
    w.exposure = np.ones(len(w.poses))
    k = int(np.argmax(w.speed))
    w.world['sensor']['exposure_ms'] = 0.0
    sharp, sharp_r, depth0, label0 = render_pair(w, k)
    w.world['sensor']['exposure_ms'] = 8.0
    blurred, blurred_r, depth, label = render_pair(w, k)
    assert np.array_equal(depth, depth0) and np.array_equal(label, label0)
    g0, g1 = (cv2.cvtColor(i, cv2.COLOR_RGB2GRAY).astype(float) for i in (sharp, blurred))
    h = g0.shape[0]
    near = (label0 == 1) & (np.arange(h)[:, None] > 0.85 * h)

    def detail(g):
        return np.abs(cv2.Laplacian(g, cv2.CV_64F))[near].mean()
    print('frame %d at %.1f m/s: near-road Laplacian %.2f sharp, %.2f blurred'
          % (k, w.speed[k], detail(g0), detail(g1)))
    assert detail(g1) < 0.8 * detail(g0)
    assert not np.array_equal(sharp_r, blurred_r)
