image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [503.2119, 0.0, 321.0457, 0.0, 505.8830, 238.7725, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.283408, 0.0739591, 0.00019359, 1.76187e-05, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [403.6, 0, 325.0, 0, 0, 446.9, 239.2, 0, 0, 0, 1, 0]
