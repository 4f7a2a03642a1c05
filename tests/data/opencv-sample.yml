%YAML:1.0
---
calibration_time: "Wed 16 Dec 2026 05:17:11 PM UTC"
nr_of_frames: 25
image_width: 1008
image_height: 1018
board_width: 9
board_height: 6
square_size: 25.
fix_aspect_ratio: 1.
# flags:  +fix_aspectRatio +fix_principal_point +zero_tangent_dist
flags: 14
fisheye_model: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.4444444444444446e+02, 0., 5.0350000000000000e+02, 0.,
       9.4450000000000000e+02, 5.0850000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -8.0000000000000002e-02, 1.0000000000000000e-02,
       1.2000000000000000e-04, -3.0000000000000001e-05,
       2.0000000000000000e-03 ]
avg_reprojection_error: 2.1386459349437652e-01
per_view_reprojection_errors: !!opencv-matrix
   rows: 3
   cols: 1
   dt: f
   data: [ 2.05375820e-01, 2.27424026e-01, 2.08302885e-01 ]
# a set of 6-tuples (rotation vector + translation vector) for each view
extrinsic_parameters: !!opencv-matrix
   rows: 2
   cols: 6
   dt: d
   data: [ 3.1e+00, 1.0e-02, -2.0e-02, 1.0e-01, -2.0e-01, 1.0e+00,
       3.0e+00, 2.0e-02, 1.0e-02, -1.0e-01, 2.0e-01, 9.0e-01 ]
image_points: !!opencv-matrix
   rows: 1
   cols: 2
   dt: "2f"
   data: [ 1.0e+01, 2.0e+01, 3.0e+01, 4.0e+01 ]
