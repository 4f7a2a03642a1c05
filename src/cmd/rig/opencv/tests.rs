//! Calibration files in the exact form `cv::FileStorage` writes them
//! (written by hand after OpenCV's documented format and the layout of the
//! calibration sample's `out_camera_data.yml`), and broken ones.

use super::*;

/// The calibration sample's output layout (OpenCV 4, YAML).
pub const SAMPLE_YAML: &str = r#"%YAML:1.0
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
"#;

/// The same calibration as OpenCV 4 writes it in JSON.
pub const SAMPLE_JSON: &str = r#"{
    "calibration_time": "Wed 16 Dec 2026 05:17:11 PM UTC",
    "nr_of_frames": 25,
    "image_width": 1008,
    "image_height": 1018,
    "flags": 14,
    "camera_matrix": {
        "type_id": "opencv-matrix",
        "rows": 3,
        "cols": 3,
        "dt": "d",
        "data": [ 9.4444444444444446e+02, 0.0, 5.0350000000000000e+02, 0.0,
            9.4450000000000000e+02, 5.0850000000000000e+02, 0.0, 0.0, 1.0 ]
    },
    "distortion_coefficients": {
        "type_id": "opencv-matrix",
        "rows": 1,
        "cols": 5,
        "dt": "d",
        "data": [ -8.0000000000000002e-02, 1.0000000000000000e-02,
            1.2000000000000000e-04, -3.0000000000000001e-05,
            2.0000000000000000e-03 ]
    },
    "avg_reprojection_error": 2.1386459349437652e-01,
    "per_view_reprojection_errors": [ 2.05375820e-01, 2.27424026e-01 ]
}
"#;

fn expected() -> Calibration {
    Calibration {
        width_px: 1008,
        height_px: 1018,
        fx_px: "9.4444444444444446e+02".parse::<f64>().unwrap(),
        fy_px: 944.5,
        cx_px: 503.5,
        cy_px: 508.5,
        dist: [-0.08, 0.01, 1.2e-4, -3e-5, 2e-3],
    }
}

#[test]
fn the_calibration_sample_layout_reads_in_yaml_and_json() {
    assert_eq!(parse(SAMPLE_YAML).unwrap(), expected());
    assert_eq!(parse(SAMPLE_JSON).unwrap(), expected());
    // OpenCV 3's JSON writer printed integral reals as `0.` and `1.`.
    let old = SAMPLE_JSON.replace("0.0,", "0.,").replace("1.0 ]", "1. ]");
    assert!(old.contains(" 0., "));
    assert_eq!(parse(&old).unwrap(), expected());
}

#[test]
fn short_and_long_distortion_vectors() {
    // 1 × 4: k3 = 0.
    let four = SAMPLE_YAML.replacen(
        "   rows: 5\n   cols: 1\n   dt: d\n   data: [ -8.0000000000000002e-02, 1.0000000000000000e-02,\n       1.2000000000000000e-04, -3.0000000000000001e-05,\n       2.0000000000000000e-03 ]",
        "   rows: 1\n   cols: 4\n   dt: d\n   data: [ -0.08, 0.01, 1.2e-4, -3e-5 ]",
        1,
    );
    assert_ne!(four, SAMPLE_YAML);
    assert_eq!(
        parse(&four).unwrap().dist,
        [-0.08, 0.01, 1.2e-4, -3e-5, 0.0]
    );
    // 8 × 1 with the rational terms zero.
    let eight = four.replace(
        "   rows: 1\n   cols: 4\n   dt: d\n   data: [ -0.08, 0.01, 1.2e-4, -3e-5 ]",
        "   rows: 8\n   cols: 1\n   dt: d\n   data: [ -0.08, 0.01, 1.2e-4, -3e-5, 0.002,\n       0., 0., 0. ]",
    );
    assert_eq!(parse(&eight).unwrap().dist, expected().dist);
    let rational = eight.replace("0., 0., 0. ]", "0., 1.5e-02, 0. ]");
    let err = parse(&rational).unwrap_err().to_string();
    assert!(
        err.contains("distortion_coefficients[6]") && err.contains("k1, k2, p1, p2, k3"),
        "{err}"
    );
}

#[test]
fn bad_files_name_the_line_or_entry() {
    let cases: Vec<(String, &str)> = vec![
        (
            SAMPLE_YAML.replace("%YAML:1.0\n", ""),
            "line 1: neither OpenCV YAML",
        ),
        ("%YAML:1.0\n".into(), "no image_width"),
        (String::new(), "line 1"),
        (
            SAMPLE_YAML.replace("image_width: 1008\n", ""),
            "no image_width",
        ),
        (
            SAMPLE_YAML.replace("image_height: 1018", "image_height: -3"),
            "line 6: image_height",
        ),
        (
            SAMPLE_YAML.replace(
                "5.0850000000000000e+02, 0., 0., 1. ]",
                "5.0850000000000000e+02, 0., 0. ]",
            ),
            "line 18: data holds 8 values but rows × cols = 3 × 3",
        ),
        (
            SAMPLE_YAML.replace(
                "5.0850000000000000e+02, 0., 0., 1. ]",
                "5.0850000000000000e+02, 0., 0., 1.",
            ),
            "line 18: data must be a list",
        ),
        (
            SAMPLE_YAML.replace("9.4450000000000000e+02, 5.08", "abc, 5.08"),
            "line 18: data holds \"abc\"",
        ),
        (
            SAMPLE_YAML.replace("0., 0., 1. ]", "0., 0., .Nan ]"),
            "line 18: data holds \".Nan\"",
        ),
        (
            SAMPLE_YAML.replacen(
                "   rows: 3\n   cols: 3\n   dt: d",
                "   rows: 3\n   cols: 3\n   dt: \"3d\"",
                1,
            ),
            "line 17: dt = \"3d\"",
        ),
        (
            SAMPLE_YAML.replace(
                "9.4444444444444446e+02, 0., 5.035",
                "9.4444444444444446e+02, 1.5, 5.035",
            ),
            "no skew",
        ),
        (
            SAMPLE_YAML.replace("flags: 14", "flags 14"),
            "line 12: expected `name: value`",
        ),
        (
            SAMPLE_YAML.replace("fisheye_model: 0", "fisheye_model: 0\nimage_width: 640"),
            "line 14: image_width is given twice",
        ),
        (
            SAMPLE_JSON.replace("\"rows\": 3,", "\"rows\": 3"),
            "at line 10 column 9",
        ),
        (
            SAMPLE_JSON.replace("\"rows\": 3,", "\"rows\": 4,"),
            "camera_matrix.data holds 9 values but rows × cols = 4 × 3",
        ),
        (
            SAMPLE_JSON.replace("\"rows\": 1,", "\"rows\": 2,"),
            "distortion_coefficients.data holds 5",
        ),
        ("[1, 2]".into(), "neither OpenCV YAML"),
        (
            SAMPLE_YAML.replacen("   rows: 3\n", "   rows: 18446744073709551615\n", 1),
            "line 18: data holds 9 values but rows × cols = 18446744073709551615 × 3",
        ),
    ];
    for (text, want) in cases {
        let err = format!("{:#}", parse(&text).unwrap_err());
        assert!(err.contains(want), "want {want:?}, got {err}");
    }
}
