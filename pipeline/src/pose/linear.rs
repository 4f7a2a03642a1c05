//! Linear starts for the pose: the DLT of 3-D marks and the homography of
//! the marks' (best-fit) plane, both on normalized (undistorted)
//! coordinates with Hartley's normalization, both solved as the smallest
//! eigenvector of `AᵀA` (so 4 marks, 8 equations for 9 unknowns, still
//! have their null vector); and for 4 or 5 marks off a plane, where the DLT
//! is underdetermined and the best-fit plane may be far from them,
//! DeMenthon and Davis's POSIT (scaled orthographic projection, iterated).

use model::camera::Normalized;
use model::pose::Pose;
use nalgebra::{DMatrix, Matrix3, Matrix3x4, Point3, Rotation3, SMatrix, SVector, Vector3};

use super::{Mark, Start};

/// Singular-value ratio below which the marks count as lying on a line
/// (second/first) or in a plane (third/first).
const FLAT_RATIO: f64 = 1e-6;

/// The marks' spread: centroid, principal axes and whether they are flat.
pub(super) struct Layout {
    centroid: Point3<f64>,
    /// Principal axes as columns, a proper rotation (the third is the
    /// best-fit plane's normal).
    axes: Matrix3<f64>,
    /// All marks in one plane (to [`FLAT_RATIO`]).
    planar: bool,
    /// RMS distance of the marks from their centroid, metres.
    spread: f64,
}

impl Layout {
    /// The layout of the marks, or why they fix no pose (on one line).
    pub(super) fn of(marks: &[Mark]) -> Result<Layout, String> {
        let n = marks.len() as f64;
        let centroid =
            Point3::from(marks.iter().map(|m| m.disc_m.coords).sum::<Vector3<f64>>() / n);
        let centred = DMatrix::from_fn(marks.len(), 3, |i, j| marks[i].disc_m[j] - centroid[j]);
        let svd = centred.svd(false, true);
        let vt = svd.v_t.expect("requested");
        // nalgebra does not sort singular values: order them.
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
        let s = order.map(|k| svd.singular_values[k]);
        if s[0].is_nan() || s[0] <= 0.0 || s[1] <= FLAT_RATIO * s[0] {
            return Err(
                "the marks lie on one line (or coincide): a pose needs marks spread over \
                 a plane or a volume"
                    .into(),
            );
        }
        let axis = |k: usize| Vector3::new(vt[(k, 0)], vt[(k, 1)], vt[(k, 2)]);
        let (e1, e2) = (axis(order[0]), axis(order[1]));
        let axes = Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]);
        Ok(Layout {
            centroid,
            axes,
            planar: s[2] <= FLAT_RATIO * s[0],
            spread: (s.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        })
    }
}

/// Every start that places all marks in front of the camera: the plane's
/// homography always, the DLT when the marks span a volume and are at
/// least 6.
pub(super) fn starts(layout: &Layout, marks: &[Mark], n: &[Normalized]) -> Vec<(Pose, Start)> {
    let mut out = Vec::new();
    if let Some(p) = homography_start(layout, marks, n) {
        out.push((p, Start::Homography));
    }
    if !layout.planar {
        if marks.len() >= 6
            && let Some(p) = dlt_start(marks, n)
        {
            out.push((p, Start::Dlt));
        }
        if let Some(p) = posit_start(marks, n) {
            out.push((p, Start::Posit));
        }
        // Few marks off a plane can leave the linear starts in another
        // basin: a camera looking down, at eight rolls, starts there too.
        if marks.len() < 6 {
            out.extend(
                downward_starts(layout, n)
                    .into_iter()
                    .map(|p| (p, Start::Downward)),
            );
        }
    }
    out.retain(|(p, _)| {
        let iso = p.camera_from_disc();
        p.is_finite() && marks.iter().all(|m| (iso * m.disc_m).z > 0.0)
    });
    out
}

/// Hartley's normalization of 2-D points: centroid to the origin, mean
/// distance √2.
fn normalize_2d(pts: &[[f64; 2]]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0] / n, b + p[1] / n));
    let mean_d = pts
        .iter()
        .map(|p| (p[0] - mx).hypot(p[1] - my))
        .sum::<f64>()
        / n;
    let s = if mean_d > 0.0 {
        std::f64::consts::SQRT_2 / mean_d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

fn apply(t: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let q = t * Vector3::new(p[0], p[1], 1.0);
    [q.x / q.z, q.y / q.z]
}

/// The eigenvector of the smallest eigenvalue of `AᵀA`, `A` given by rows.
fn null_vector<const N: usize>(rows: &[SVector<f64, N>]) -> SVector<f64, N> {
    let ata: SMatrix<f64, N, N> = rows.iter().map(|r| r * r.transpose()).sum();
    let eig = DMatrix::from_column_slice(N, N, ata.as_slice()).symmetric_eigen();
    let k = eig.eigenvalues.imin();
    SVector::<f64, N>::from_column_slice(eig.eigenvectors.column(k).as_slice())
}

/// The rotation nearest `m` (Frobenius), `U Vᵀ` with the sign fixed.
fn nearest_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    r
}

fn pose_from(r: &Matrix3<f64>, t: &Vector3<f64>) -> Pose {
    let rot = Rotation3::from_matrix_unchecked(*r);
    let v = rot.scaled_axis();
    Pose {
        rvec: [v.x, v.y, v.z],
        tvec: [t.x, t.y, t.z],
    }
}

/// Homography from the marks' plane coordinates to normalized image
/// coordinates, decomposed with `K = I`: `H ∝ [q₁ q₂ s]` with `q` the
/// columns of `R E` (E the plane's axes) and `s = R c + t` (c its centroid).
fn homography_start(layout: &Layout, marks: &[Mark], n: &[Normalized]) -> Option<Pose> {
    let e = &layout.axes;
    let plane: Vec<[f64; 2]> = marks
        .iter()
        .map(|m| {
            let d = m.disc_m - layout.centroid;
            [e.column(0).dot(&d), e.column(1).dot(&d)]
        })
        .collect();
    let image: Vec<[f64; 2]> = n.iter().map(|p| [p.0.x, p.0.y]).collect();
    let (t1, t2) = (normalize_2d(&plane), normalize_2d(&image));
    let rows: Vec<SVector<f64, 9>> = plane
        .iter()
        .zip(&image)
        .flat_map(|(a, x)| {
            let (a, x) = (apply(&t1, *a), apply(&t2, *x));
            [
                SVector::<f64, 9>::from_column_slice(&[
                    a[0],
                    a[1],
                    1.0,
                    0.0,
                    0.0,
                    0.0,
                    -x[0] * a[0],
                    -x[0] * a[1],
                    -x[0],
                ]),
                SVector::<f64, 9>::from_column_slice(&[
                    0.0,
                    0.0,
                    0.0,
                    a[0],
                    a[1],
                    1.0,
                    -x[1] * a[0],
                    -x[1] * a[1],
                    -x[1],
                ]),
            ]
        })
        .collect();
    let h = null_vector(&rows);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = t2.try_inverse()? * hn * t1;
    let (h1, h2, h3) = (hm.column(0), hm.column(1), hm.column(2));
    let mut lambda = 2.0 / (h1.norm() + h2.norm());
    // The centroid (plane coordinates 0, 0) lies in front of the camera.
    if h3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let (q1, q2) = (h1 * lambda, h2 * lambda);
    let q = nearest_rotation(&Matrix3::from_columns(&[q1, q2, q1.cross(&q2)]));
    let r = q * e.transpose();
    let t = h3 * lambda - r * layout.centroid.coords;
    Some(pose_from(&r, &t))
}

/// The DLT: `x ∝ P X` with `P ∝ [R | t]` in normalized coordinates, the
/// 3-D points centred and scaled first.
fn dlt_start(marks: &[Mark], n: &[Normalized]) -> Option<Pose> {
    let count = marks.len() as f64;
    let c = marks.iter().map(|m| m.disc_m.coords).sum::<Vector3<f64>>() / count;
    let rms = (marks
        .iter()
        .map(|m| (m.disc_m.coords - c).norm_squared())
        .sum::<f64>()
        / count)
        .sqrt();
    let s = 3f64.sqrt() / rms;
    let image: Vec<[f64; 2]> = n.iter().map(|p| [p.0.x, p.0.y]).collect();
    let t2 = normalize_2d(&image);
    let rows: Vec<SVector<f64, 12>> = marks
        .iter()
        .zip(&image)
        .flat_map(|(m, x)| {
            let w = (m.disc_m.coords - c) * s;
            let x = apply(&t2, *x);
            let mut r1 = SVector::<f64, 12>::zeros();
            let mut r2 = SVector::<f64, 12>::zeros();
            for (k, wk) in [w.x, w.y, w.z, 1.0].into_iter().enumerate() {
                r1[k] = wk;
                r1[8 + k] = -x[0] * wk;
                r2[4 + k] = wk;
                r2[8 + k] = -x[1] * wk;
            }
            [r1, r2]
        })
        .collect();
    let p = null_vector(&rows);
    let pn = Matrix3x4::from_row_slice(p.as_slice());
    // Undo the normalizations: P = T₂⁻¹ P̃ T₃, T₃ = [s I | −s c].
    let mut t3 = nalgebra::Matrix4::identity() * s;
    t3[(3, 3)] = 1.0;
    t3.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-c * s));
    let pm = t2.try_inverse()? * pn * t3;
    let a = pm.fixed_view::<3, 3>(0, 0).into_owned();
    let sv = a.svd(false, false).singular_values;
    let mut lambda = 3.0 / sv.sum();
    if a.determinant() < 0.0 {
        lambda = -lambda;
    }
    let r = nearest_rotation(&(a * lambda));
    let t = pm.column(3) * lambda;
    Some(pose_from(&r, &t))
}

/// POSIT (DeMenthon & Davis, "Model-based object pose in 25 lines of
/// code", 1995) with the first mark as reference, in normalized
/// coordinates (focal length 1): the scaled orthographic pose, corrected by
/// each mark's depth until the corrections settle.
fn posit_start(marks: &[Mark], n: &[Normalized]) -> Option<Pose> {
    let m0 = marks[0].disc_m;
    let x0 = n[0].0;
    let rel: Vec<Vector3<f64>> = marks[1..].iter().map(|m| m.disc_m - m0).collect();
    let a = DMatrix::from_fn(rel.len(), 3, |i, j| rel[i][j]);
    let b = a.pseudo_inverse(1e-12).ok()?;
    let mut eps = vec![0.0; rel.len()];
    let mut pose = None;
    for _ in 0..100 {
        let xs = nalgebra::DVector::from_fn(rel.len(), |i, _| n[i + 1].0.x * (1.0 + eps[i]) - x0.x);
        let ys = nalgebra::DVector::from_fn(rel.len(), |i, _| n[i + 1].0.y * (1.0 + eps[i]) - x0.y);
        let (iv, jv) = (&b * xs, &b * ys);
        let (iv, jv) = (
            Vector3::new(iv[0], iv[1], iv[2]),
            Vector3::new(jv[0], jv[1], jv[2]),
        );
        let s = (iv.norm() * jv.norm()).sqrt();
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        let (i, j) = (iv.normalize(), jv.normalize());
        let k = i.cross(&j).normalize();
        let z0 = 1.0 / s;
        let next: Vec<f64> = rel.iter().map(|r| r.dot(&k) / z0).collect();
        let change = next
            .iter()
            .zip(&eps)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eps = next;
        let r = nearest_rotation(&Matrix3::from_rows(&[
            i.transpose(),
            j.transpose(),
            k.transpose(),
        ]));
        let t0 = Vector3::new(x0.x * z0, x0.y * z0, z0);
        pose = Some(pose_from(&r, &(t0 - r * m0.coords)));
        if change < 1e-12 {
            break;
        }
    }
    pose
}

/// A camera looking straight down (`rvec = (π, 0, 0)`) turned about its
/// axis in steps of 45°, placed so the marks' centroid images at their mean
/// pixel and their spread at its size.
fn downward_starts(layout: &Layout, n: &[Normalized]) -> Vec<Pose> {
    let count = n.len() as f64;
    let (mx, my) = n.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + p.0.x / count, b + p.0.y / count)
    });
    let spread_image = (n
        .iter()
        .map(|p| (p.0.x - mx).powi(2) + (p.0.y - my).powi(2))
        .sum::<f64>()
        / count)
        .sqrt();
    let depth = layout.spread / spread_image.max(1e-12);
    let nominal = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    (0..8)
        .map(|k| {
            let roll = Rotation3::from_axis_angle(
                &Vector3::z_axis(),
                k as f64 * std::f64::consts::FRAC_PI_4,
            );
            let r = (roll * nominal).into_inner();
            let t = Vector3::new(mx, my, 1.0) * depth - r * layout.centroid.coords;
            pose_from(&r, &t)
        })
        .collect()
}
