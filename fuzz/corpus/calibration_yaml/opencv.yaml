%YAML:1.0
---
calibration_time: "Wed 08 Jun 2016 09:42:15 AM CEST"
nframes: 21
image_width: 500
image_height: 375
board_width: 9
board_height: 6
square_size: 2.5e-02
flags: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 4.0124716e+02, 0., 2.4951207e+02, 0., 4.0287513e+02,
       1.8703110e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -2.8031447e-01, 9.0345612e-02, 1.0027e-03, -4.9913e-04,
       -1.0211786e-02 ]
avg_reprojection_error: 2.3812e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 3
   cols: 1
   dt: f
   data: [ 2.1e-01, 2.5e-01,
       2.4e-01 ]
extrinsic_parameters: !!opencv-matrix
   rows: 1
   cols: 6
   dt: d
   data: [ -1.1e-01, 2.3e-01, 3.1e+00, 4.5e+00, 1.2e+00,
       2.7e+01 ]
