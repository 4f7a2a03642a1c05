%YAML:1.0
---
calibration_time: "Wed 16 Dec 2026 05:17:11 PM UTC"
image_width: 1008
image_height: 1018
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.4444444444444446e+02, 0., 5.0350000000000000e+02, 0.,
       9.4444444444444446e+02, 5.0850000000000000e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -8.0000000000000002e-02, 1.0000000000000000e-02, 0., 0.,
       0. ]
avg_reprojection_error: 2.1386459349437652e-01
