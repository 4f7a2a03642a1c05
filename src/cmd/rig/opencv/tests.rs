//! Calibration files in the exact form `cv::FileStorage` writes them
//! (written by hand after OpenCV's documented format and the layout of the
//! calibration sample's `out_camera_data.yml`), and broken ones.

use super::*;

/// The calibration sample's output layout (OpenCV 4, YAML).
pub const SAMPLE_YAML: &str = include_str!("../../../../tests/data/opencv-sample.yml");

/// The same calibration as OpenCV 4 writes it in JSON.
pub const SAMPLE_JSON: &str = include_str!("../../../../tests/data/opencv-sample.json");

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
