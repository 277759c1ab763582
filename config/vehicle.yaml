# vehicle: the static transforms of the car (DESIGN §2), published by scripts/vehicle_tf
# (launch/vehicle.launch). They must agree with the /tf_static of the bags you play: the
# simulator's BumbleBee2 preset writes exactly these (camera 1.7 m above base_link, pitch 0,
# baseline 0.12 m with the right camera to the left camera's right, i.e. -y).
#
# Each transform: parent frame, child frame, translation xyz (m, in the parent frame) and
# rotation rpy_deg [roll, pitch, yaw] (degrees, fixed axes x then y then z, as in
# tf2::Quaternion::setRPY). An optical frame (z forward, x right, y down) on a camera
# looking along base_link's x has rpy_deg [-90, 0, -90].
transforms:
  - parent: base_link
    child: stereo_left_optical
    xyz: [0.0, 0.0, 1.7]
    rpy_deg: [-90.0, 0.0, -90.0]
  - parent: base_link
    child: stereo_right_optical
    xyz: [0.0, -0.12, 1.7]
    rpy_deg: [-90.0, 0.0, -90.0]
