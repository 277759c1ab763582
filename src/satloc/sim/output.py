"""Writes the dataset folder of DESIGN §4: drive.bag, ground_truth.tum, gt_disparity/."""
import math
import os

import cv2
import numpy as np

EPOCH = 1.6e9   # stamps start here (s), so that every drive has the same time base
LABELS = {0: 'other', 1: 'road', 2: 'moving object', 3: 'sky (no ground truth)'}


def rotation_to_quaternion(R):
    """(x, y, z, w) of a rotation matrix (Shepperd's method, robust for all angles)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        return ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    q[3] = (R[k, j] - R[j, k]) / s
    return tuple(q)


class BagWriter:
    """The drive's bag, written without a ROS master. Its chunks are not compressed by default:
    rendered images barely compress, and decompressing them would cost every reader of the bag
    (the localize player, rosbag play) CPU at each frame."""

    def __init__(self, path, camera, base_T_left, base_T_right, frames=('base_link', 'stereo_left_optical',
                                                                          'stereo_right_optical'),
                 distortion=None, compression='none'):
        import rosbag
        self.bag = rosbag.Bag(path, 'w', compression=compression)
        self.camera = camera
        # With a distortion (--raw), images go to image_raw with the distorted calibration.
        self.distortion = list(distortion) if distortion is not None else None
        self.kind = 'image_raw' if distortion is not None else 'image_rect'
        self.base, self.left, self.right = frames
        self._tf_static(base_T_left, base_T_right)

    @staticmethod
    def _time(t):
        import rospy
        return rospy.Time.from_sec(EPOCH + t)

    def _transform(self, T, parent, child, t):
        from geometry_msgs.msg import TransformStamped
        m = TransformStamped()
        m.header.stamp = self._time(t)
        m.header.frame_id, m.child_frame_id = parent, child
        m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = T[:3, 3]
        q = rotation_to_quaternion(T[:3, :3])
        m.transform.rotation.x, m.transform.rotation.y, m.transform.rotation.z, m.transform.rotation.w = q
        return m

    def _tf_static(self, base_T_left, base_T_right):
        from tf2_msgs.msg import TFMessage
        msg = TFMessage([self._transform(base_T_left, self.base, self.left, 0.0),
                         self._transform(base_T_right, self.base, self.right, 0.0)])
        self.bag.write('/tf_static', msg, self._time(0.0))

    def _camera_info(self, t, frame, tx):
        from sensor_msgs.msg import CameraInfo
        c = self.camera
        m = CameraInfo()
        m.header.stamp, m.header.frame_id = self._time(t), frame
        m.width, m.height = c['width'], c['height']
        m.distortion_model = 'plumb_bob'
        m.D = self.distortion if self.distortion is not None else [0.0] * 5
        m.K = [c['fx'], 0.0, c['cx'], 0.0, c['fy'], c['cy'], 0.0, 0.0, 1.0]
        m.R = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        m.P = [c['fx'], 0.0, c['cx'], tx, 0.0, c['fy'], c['cy'], 0.0, 0.0, 0.0, 1.0, 0.0]
        return m

    def _image(self, t, frame, rgb):
        from sensor_msgs.msg import Image
        m = Image()
        m.header.stamp, m.header.frame_id = self._time(t), frame
        m.height, m.width = rgb.shape[:2]
        m.encoding, m.is_bigendian, m.step = 'rgb8', 0, 3 * rgb.shape[1]
        m.data = np.ascontiguousarray(rgb).tobytes()
        return m

    def write_frame(self, t, left, right):
        stamp = self._time(t)
        self.bag.write('stereo/left/' + self.kind, self._image(t, self.left, left), stamp)
        self.bag.write('stereo/right/' + self.kind, self._image(t, self.right, right), stamp)
        self.bag.write('stereo/left/camera_info', self._camera_info(t, self.left, 0.0), stamp)
        self.bag.write('stereo/right/camera_info',
                       self._camera_info(t, self.right, -self.camera['fx'] * self.camera['baseline_m']), stamp)

    def write_odometry(self, t, T, v_body, w_body):
        from nav_msgs.msg import Odometry
        m = Odometry()
        m.header.stamp, m.header.frame_id, m.child_frame_id = self._time(t), 'map', self.base
        p = m.pose.pose
        p.position.x, p.position.y, p.position.z = T[:3, 3]
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = rotation_to_quaternion(T[:3, :3])
        m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z = v_body
        m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z = w_body
        self.bag.write('ground_truth/odom', m, m.header.stamp)

    def write_fix(self, t, lat, lon, alt, sigma):
        from sensor_msgs.msg import NavSatFix, NavSatStatus
        m = NavSatFix()
        m.header.stamp, m.header.frame_id = self._time(t), 'gps'
        m.status.status, m.status.service = NavSatStatus.STATUS_FIX, NavSatStatus.SERVICE_GPS
        m.latitude, m.longitude, m.altitude = lat, lon, alt
        m.position_covariance = [sigma ** 2, 0, 0, 0, sigma ** 2, 0, 0, 0, (2 * sigma) ** 2]
        m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        self.bag.write('gps/fix', m, m.header.stamp)

    def close(self):
        self.bag.close()


def tum_line(t, T):
    q = rotation_to_quaternion(T[:3, :3])
    return '%.6f %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n' % ((EPOCH + t,) + tuple(T[:3, 3]) + q)


def write_gt_disparity(folder, index, depth, label, fx, baseline):
    """NNNNNN.pfm (disparity of the left image, px; 0 where there is no surface) and
    NNNNNN_label.png (values of LABELS) for frame `index`."""
    if not os.path.isdir(folder):
        os.makedirs(folder)
        import yaml
        with open(os.path.join(folder, 'labels.yaml'), 'w') as f:
            yaml.safe_dump({'disparity': 'NNNNNN.pfm: left-image disparity in px (fx * B / Z), 0 = no surface; '
                                         'NNNNNN is the frame index in the bag',
                            'labels': {int(k): v for k, v in LABELS.items()}}, f, sort_keys=False)
    from satloc.sim.pfm import write_pfm
    disparity = np.where(depth > 0, fx * baseline / np.maximum(depth, 1e-6), 0.0).astype(np.float32)
    write_pfm(os.path.join(folder, '%06d.pfm' % index), disparity)
    cv2.imwrite(os.path.join(folder, '%06d_label.png' % index), label)


class Distorter:
    """Makes image_raw from a render with margins: for each raw pixel, the rectified
    position that OpenCV's undistortion (what stereo_image_proc applies) maps it to.

    The render is `margin` wider on each side than the rectified image, so that the
    distorted image's corners, which see more than the rectified view, have content.
    """

    def __init__(self, camera, distortion, margin=0.15):
        w, h = camera['width'], camera['height']
        self.mx, self.my = int(round(margin * w)), int(round(margin * h))
        self.big = dict(camera, width=w + 2 * self.mx, height=h + 2 * self.my,
                        cx=camera['cx'] + self.mx, cy=camera['cy'] + self.my)
        K = np.array([[camera['fx'], 0, camera['cx']], [0, camera['fy'], camera['cy']], [0, 0, 1.0]])
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pts = np.stack([u.ravel(), v.ravel()], 1).reshape(-1, 1, 2)
        rect = cv2.undistortPoints(pts, K, np.asarray(distortion, float), R=np.eye(3), P=K).reshape(h, w, 2)
        self.map_x = (rect[:, :, 0] + self.mx).astype(np.float32)
        self.map_y = (rect[:, :, 1] + self.my).astype(np.float32)

    def crop(self, image):
        """The rectified image (the centre of the render)."""
        h, w = image.shape[0] - 2 * self.my, image.shape[1] - 2 * self.mx
        return image[self.my:self.my + h, self.mx:self.mx + w]

    def distort(self, rgb):
        return cv2.remap(rgb, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
