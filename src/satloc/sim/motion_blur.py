"""Motion blur of the camera images from the shutter time (sensor.exposure_ms).

A pixel integrates the scene over the exposure while the camera moves. The image is
rendered at the frame's pose, which is the instant at the middle of the exposure: the
ground truth of the frame (its pose, depth, labels and disparity) stays unblurred and
belongs to that instant. The camera's motion over the exposure is the twist between the
poses of the frame and of the next one (the previous one for the last frame), scaled to
the exposure time. The renderer's motion_blur (satloc/sim/motion_blur.h) moves the point
seen at each pixel by that motion, from its exact depth (the sky, depth 0, is infinitely
far: rotation only), and averages the image at evenly spaced instants along the path.

Approximations: constant velocity over the exposure; each pixel's path in the image is a
straight line sampled from the mid-exposure image (what the pixel's point passes over, not
what hides it at other instants); the moving cars' own motion is ignored (they blur as if
they stood); the sensor noise, added by the renderer before the blur, is averaged along
the blur too.
"""
import cv2
import numpy as np

from satloc.sim import native

MAX_SAMPLES = 9   # instants of the exposure averaged at most (about one per pixel of motion)


def exposure_motion(pose_a, pose_b, dt, exposure_s):
    """(rotation vector, translation) of a camera over an exposure of `exposure_s` seconds,
    in its own optical frame, from its map poses `pose_a` and `pose_b` (4 x 4) `dt`
    seconds apart: the twist between the two poses, scaled to the exposure."""
    rel = np.linalg.inv(pose_a) @ pose_b
    rvec, _ = cv2.Rodrigues(rel[:3, :3])
    scale = exposure_s / dt if dt > 0 else 0.0
    return rvec.ravel() * scale, rel[:3, 3] * scale


def blur(image, depth, camera, rotation, translation, max_samples=MAX_SAMPLES):
    """`image` (H x W x 3 or H x W uint8) blurred by the camera's motion (rotation vector,
    translation) over the exposure, in the optical frame at mid-exposure; `depth` in metres
    along the optical axis (0: sky)."""
    return native.load().motion_blur(image, depth, camera, np.asarray(rotation, float),
                                     np.asarray(translation, float), int(max_samples))


def frame_motion(w, k, exposure_s):
    """[(rotation vector, translation)] of the left and right cameras over the exposure of
    frame k of World `w`, from the poses of frames k and k + 1 (k - 1 and k for the last)."""
    a, b = (k, k + 1) if k + 1 < len(w.poses) else (max(k - 1, 0), k)
    dt = float(w.times[b] - w.times[a])
    pa, pb = w.camera_poses(a), w.camera_poses(b)
    return [exposure_motion(pa[i], pb[i], dt, exposure_s) for i in range(2)]


def blur_pair(w, k, camera, left, right, left_depth, right_depth, exposure_s):
    """The left and right images of frame k of World `w` blurred by the cameras' motion over
    an exposure of `exposure_s` seconds."""
    (lr, lt), (rr, rt) = frame_motion(w, k, exposure_s)
    return blur(left, left_depth, camera, lr, lt), blur(right, right_depth, camera, rr, rt)
