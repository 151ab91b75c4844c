%YAML:1.0
---
# The device of the reference paper (Table 1): Logitech C905 tracking camera at 640×480,
# Kopin 0.26 in LCoS microdisplay at 430×240. Keys and units: see README.md here.
# The paper gives no lens distortion, so the coefficients are zero.
# T_eye_cam maps tracking-camera coordinates into eye coordinates (mm). Table 1 prints
# off-diagonal rotation entries of about 1e-17 (-8.6736e-019, 2.6020e-018, -1.1652e-017,
# 1.1926e-017); they are written here as exactly 0, i.e. R = I, as the paper's text does.
# `date` is when these values were transcribed from the paper, not when it was measured.
# The paper names its camera and display models, not a unit or a device path, so the ids
# are the models'. It reports no residuals for its calibration.
schema_version: 1
method: "paper-table-1"
date: "2026-12-14"
camera_id: "logitech-c905"
display_id: "kopin-lcos-430x240"
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 520.7812, -0.1944, 330.9274,
           0., 520.6107, 237.5057,
           0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
image_width: 640
image_height: 480
T_eye_cam: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 1., 0., 0., -121.241,
           0., 1., 0., 2.0144,
           0., 0., 1., -20.8211,
           0., 0., 0., 1. ]
scale_factor: 4.71428
display_width: 430
display_height: 240
