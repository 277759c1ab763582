# bumblebee2: a Point Grey BumbleBee2 (BB2-08S2, 1024x768, 0.12 m baseline) on IEEE 1394,
# read by the camera1394stereo driver (launch/bumblebee2.launch, scripts/bumblebee2_driver).
#
# driver: parameters given as they are to camera1394stereo_node (see its documentation).
driver:
  video_mode: format7_mode3      # 1024x768 per camera, both interlaced in one 16-bit image
  format7_color_coding: raw16
  stereo_method: Interlaced      # the BumbleBee2 sends the two images interlaced
  bayer_pattern: bggr            # colour sensor: image_raw is Bayer; image_proc debayers it
  bayer_method: ''               # '' = debayer downstream (image_proc), not in the driver
  frame_rate: 20.0               # Hz; satloc's presets are made at 10 Hz
  frame_id: stereo_left_optical  # frame of both images (the right camera's offset is in P)
  guid: ''                       # '' = the first camera on the bus
#
# left / right: an example calibration, in the format of camera_calibration's YAML
# (camera_info_manager). It is the simulator's BumbleBee2 preset: f = 817 px, principal point
# at the image centre, baseline 0.12 m, with a small radial distortion as a real lens has.
# Replace it with your camera's calibration (rosrun camera_calibration cameracalibrator.py
# --size 8x6 --square 0.108 right:=stereo/right/image_raw left:=stereo/left/image_raw ...).
# The right projection matrix's P[0,3] is -fx * baseline (m), as in sensor_msgs/CameraInfo.
left:
  image_width: 1024
  image_height: 768
  camera_name: bumblebee2_left
  distortion_model: plumb_bob
  camera_matrix: {rows: 3, cols: 3, data: [817.0, 0.0, 511.5, 0.0, 817.0, 383.5, 0.0, 0.0, 1.0]}
  distortion_coefficients: {rows: 1, cols: 5, data: [-0.35, 0.16, 0.0, 0.0, 0.0]}
  rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
  projection_matrix: {rows: 3, cols: 4, data: [817.0, 0.0, 511.5, 0.0, 0.0, 817.0, 383.5, 0.0, 0.0, 0.0, 1.0, 0.0]}
right:
  image_width: 1024
  image_height: 768
  camera_name: bumblebee2_right
  distortion_model: plumb_bob
  camera_matrix: {rows: 3, cols: 3, data: [817.0, 0.0, 511.5, 0.0, 817.0, 383.5, 0.0, 0.0, 1.0]}
  distortion_coefficients: {rows: 1, cols: 5, data: [-0.35, 0.16, 0.0, 0.0, 0.0]}
  rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
  projection_matrix: {rows: 3, cols: 4, data: [817.0, 0.0, 511.5, -98.04, 0.0, 817.0, 383.5, 0.0, 0.0, 0.0, 1.0, 0.0]}
