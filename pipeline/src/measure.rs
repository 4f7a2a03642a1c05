//! The whole measurement, image + rig → trajectories and velocities: the
//! stages of [`crate::stages`] called in order (docs/model.md §8–§11).
//!
//! 1. the examined ring, the filtered window and its hole ([`Ring`]);
//! 2. Ziou's filter on the window and the line strength;
//! 3. non-maximum suppression, hysteresis and sub-pixel ridges;
//! 4. distortion correction of the ridge positions into the frame seen from
//!    above ([`DiscFrame`]) — rectified to a straight-down camera when the
//!    rig gives the camera's pose ([`Plane`]) — keeping the ring;
//! 5. the polar Hough transform about A_i, peak extraction and refinement;
//! 6. the sub-pixel profile fit along each refined line and its ballistic
//!    correction (gravity's bend, docs/model.md §18), then eq. 10, 11 and
//!    18 and the outlet kinematics;
//! 7. each line's θ_out sd, overlap and quality ([`Assessment`]); the
//!    ambiguous lines are dropped unless `keep_ambiguous`.
//!
//! [`measure`] uses fresh buffers; [`measure_with`] reuses a caller's
//! [`Scratch`].

use std::time::Instant;

use model::frame::DiscFrame;
use model::rig::Rig;

use crate::error::Error;
use crate::gray::{BinaryImage, GrayImage};
use crate::load::MAX_IMAGE_PIXELS;
use crate::options::MeasureOptions;
use crate::output::{Detection, Measurement, Quality, StageTimings, diagnostics, summarise};
use crate::scratch::Scratch;
use crate::stages::FramePoint;
use crate::stages::ballistic::Ballistic;
use crate::stages::extract::FittedLine;
use crate::stages::extract::extract;
use crate::stages::filter::ZiouFilter;
use crate::stages::geometry::Kinematics;
use crate::stages::joint::{JointLines, joint_lines};
use crate::stages::profile::{PlanePixels, member_points, profile_lines_full};
use crate::stages::rectify::Plane;
use crate::stages::ridges::{detect_lines, strength};
use crate::stages::ring::Ring;
use crate::stages::split::split_lines;
use crate::stages::twin::twin_lines;
use crate::stages::uncertainty::Assessment;
use crate::stages::undistort::{UndistortMap, frame_points};

/// Spacing of the undistortion map's nodes, raw pixels.
const MAP_STEP_PX: f64 = 32.0;

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Measures one exposure with a rig. Errors only for unusable input (an
/// invalid rig or options, an image of the wrong size, a ring outside the
/// image); an image without trajectories gives an empty result with a
/// diagnostic. Uses fresh buffers: see [`measure_with`] to reuse them.
pub fn measure(image: &GrayImage, rig: &Rig, opts: &MeasureOptions) -> Result<Measurement, Error> {
    measure_with(&mut Scratch::default(), image, rig, opts)
}

/// [`measure`] with the buffers of `scratch`, kept for the next call: the
/// result is the same whatever the scratch held.
///
/// The whole measurement runs on one of rayon's threads, whose nested
/// parallel loops then stay on the pool: called from outside it, each
/// parallel loop would otherwise hand its work to the pool and wait, and
/// with one thread that is a round trip between threads (and often
/// between cores, with their caches) for every stage.
pub fn measure_with(
    scratch: &mut Scratch,
    image: &GrayImage,
    rig: &Rig,
    opts: &MeasureOptions,
) -> Result<Measurement, Error> {
    rayon::scope(|_| run(scratch, image, rig, opts))
}

/// The rig, the options and the image's size, checked before any work.
fn check_input(image: &GrayImage, rig: &Rig, opts: &MeasureOptions) -> Result<(), Error> {
    rig.validate()?;
    opts.validate()?;
    if image.width != rig.image.width_px || image.height != rig.image.height_px {
        return Err(Error::ImageSizeMismatch {
            got_w: image.width,
            got_h: image.height,
            want_w: rig.image.width_px,
            want_h: rig.image.height_px,
        });
    }
    let n = image.width as usize * image.height as usize;
    if n as u64 > MAX_IMAGE_PIXELS {
        return Err(model::Error::invalid(
            "image.width_px × image.height_px",
            format!("{} × {} = {n}", image.width, image.height),
            format!("at most {MAX_IMAGE_PIXELS} pixels"),
        )
        .into());
    }
    if image.data.len() != n {
        return Err(model::Error::invalid(
            "image data",
            format!("{} values", image.data.len()),
            format!("width × height = {n}"),
        )
        .into());
    }
    check_pixels(&image.data, image.width as usize)?;
    let (th_min, th_max) = rig.theta_out_bounds_rad();
    let r_vane = rig.vane_radius_px();
    opts.check_hough_size(r_vane * th_max.cos(), r_vane * th_min.cos())
}

/// Largest pixel magnitude measured: the filter works in `f32`, and the
/// line strength squares its responses, which for values up to 1e12 (and
/// every allowed α, ω) stay far below `f32::MAX` ≈ 3.4e38. Real images are
/// 8- or 16-bit digital numbers or floats of order 1.
pub const MAX_PIXEL_ABS: f32 = 1e12;

/// Positions of non-finite pixels quoted in the error.
const QUOTED_PIXELS: usize = 5;

/// Every pixel finite and within ±[`MAX_PIXEL_ABS`]: one branch-free pass
/// (the positions are looked for only when it fails).
fn check_pixels(data: &[f32], width: usize) -> Result<(), Error> {
    let ok = data
        .chunks(4096)
        .all(|c| c.iter().fold(true, |ok, x| ok & (x.abs() <= MAX_PIXEL_ABS)));
    if ok {
        return Ok(());
    }
    let at = |k: usize| ((k % width) as u32, (k / width) as u32);
    let (mut count, mut first) = (0usize, Vec::new());
    for (k, x) in data.iter().enumerate() {
        if !x.is_finite() {
            if count < QUOTED_PIXELS {
                first.push(format!("{:?}", at(k)));
            }
            count += 1;
        }
    }
    if count > 0 {
        if count > QUOTED_PIXELS {
            first.push("…".into());
        }
        return Err(Error::NonFinitePixels {
            count,
            first: first.join(", "),
        });
    }
    let k = data
        .iter()
        .position(|x| x.abs() > MAX_PIXEL_ABS)
        .unwrap_or(0);
    let (u, v) = at(k);
    Err(Error::PixelOutOfRange {
        u,
        v,
        value: data[k],
        limit: MAX_PIXEL_ABS,
    })
}

/// Step 6's line fits: the profile fit along each line, the split of
/// blends, the twins, the joint fit of the bundles, and the ballistic
/// correction, each as the options ask.
/// The flag says whether the profile fit ran (else `profiled` is empty).
#[allow(clippy::too_many_arguments)]
fn fit_lines(
    image: &GrayImage,
    px: &PlanePixels,
    frame: &DiscFrame,
    points: &[FramePoint],
    mut lines: Vec<FittedLine>,
    rig: &Rig,
    kin: Kinematics,
    opts: &MeasureOptions,
) -> (JointLines, bool) {
    let profile = opts.refine && opts.profile_fit;
    let mut fits = if profile {
        let p = profile_lines_full(image, px, frame, points, &mut lines);
        let (lines, samples, shapes) = if opts.split_blends {
            split_lines(points, lines, p.samples, p.shapes, p.ridges)
        } else {
            (lines, p.samples, p.shapes)
        };
        let (lines, samples, shapes) = if opts.twins {
            twin_lines(image, px, frame, points, lines, samples, shapes)
        } else {
            (lines, samples, shapes)
        };
        if opts.joint_fit {
            joint_lines(image, px, frame, points, lines, samples, shapes)
        } else {
            let cov = vec![None; lines.len()];
            JointLines {
                lines,
                samples,
                profiled: shapes.iter().map(Option::is_some).collect(),
                shape: shapes,
                cov,
            }
        }
    } else {
        let samples = lines.iter().map(|l| member_points(points, l)).collect();
        let cov = vec![None; lines.len()];
        JointLines {
            lines,
            samples,
            profiled: Vec::new(),
            shape: Vec::new(),
            cov,
        }
    };
    if opts.refine && opts.ballistic {
        Ballistic::new(rig, kin).correct_lines(&fits.samples, &mut fits.lines);
    }
    (fits, profile)
}

/// What every stage needs of the rig: the lens, the plane seen from
/// above, the disc frame, the ring and the vane circle, and the ρ range
/// the outlet-angle bounds allow.
struct Setup {
    lens: model::camera::Lens,
    plane: Plane,
    frame: DiscFrame,
    ring_px: (f64, f64),
    r_vane: f64,
    rho_px: (f64, f64),
}

impl Setup {
    fn of(rig: &Rig) -> Setup {
        // Rectified to a straight-down camera when the rig gives a pose (§15).
        let plane = Plane::of(rig);
        let frame = DiscFrame::new(plane.disc_centre(rig), rig.disc.sense);
        let r_vane = rig.vane_radius_px();
        let (th_min, th_max) = rig.theta_out_bounds_rad();
        Setup {
            lens: rig.lens(),
            plane,
            frame,
            ring_px: rig.ring_px(),
            r_vane,
            rho_px: (r_vane * th_max.cos(), r_vane * th_min.cos()),
        }
    }
}

/// Steps 1–4's record: the filtered window, the ridge statistics, and the
/// binary image of the ridge pixels in the ring (the ridge pixels
/// themselves, in the frame, are in the scratch's `points`).
struct Ridges {
    window: [usize; 4],
    detection: crate::stages::ridges::LineDetection,
    binary: BinaryImage,
}

fn run(
    s: &mut Scratch,
    image: &GrayImage,
    rig: &Rig,
    opts: &MeasureOptions,
) -> Result<Measurement, Error> {
    let t_all = Instant::now();
    check_input(image, rig, opts)?;
    let mut timings = StageTimings::default();
    let setup = Setup::of(rig);
    let ridges = find_ridges(s, image, rig, &setup, opts, &mut timings)?;
    let (lines, ex) = hough_lines(s, &setup, opts)?;
    timings.hough_ms = ex.hough_ms;
    timings.refine_ms = ex.refine_ms;
    let (lines, mut trajectories, outside) = measure_lines(
        image,
        rig,
        &setup,
        &s.points,
        lines,
        opts,
        &ridges,
        &mut timings,
    );
    let detection = detection(&setup, &ridges, s, &lines, &ex, outside);
    let diagnostics = diagnostics(
        &detection,
        trajectories.len(),
        lines.len(),
        opts.max_trajectories,
    );
    let summary = summarise(&trajectories, opts.profile_bin_deg, detection);
    if !opts.keep_ambiguous {
        trajectories.retain(|t| t.quality == Quality::Ok);
    }
    timings.total_ms = ms(t_all);
    Ok(Measurement {
        trajectories,
        summary,
        timings_ms: timings,
        diagnostics,
        binary: ridges.binary,
    })
}

/// Steps 1–4: the ring and its window (ring ∩ image plus the filter's
/// margin, less the hole); Ziou's filter and the line strength; ridges by
/// non-maximum suppression and hysteresis in the ring's mask; their ideal
/// positions in the frame (into `s.points`), the exact ring test and the
/// binary image.
fn find_ridges(
    s: &mut Scratch,
    image: &GrayImage,
    rig: &Rig,
    setup: &Setup,
    opts: &MeasureOptions,
    timings: &mut StageTimings,
) -> Result<Ridges, Error> {
    let (w, h) = (image.width as usize, image.height as usize);
    let t = Instant::now();
    let map = UndistortMap::new(
        &setup.lens,
        -0.5,
        -0.5,
        w as f64 - 0.5,
        h as f64 - 0.5,
        MAP_STEP_PX,
    );
    let centre = (setup.frame.center, rig.center_raw());
    let ring = Ring::new(
        &setup.lens,
        &map,
        &setup.plane,
        centre,
        setup.ring_px,
        (w, h),
    )?;
    let [x0, y0, ww, wh] = ring.window;
    let window = ring.window_pixels(&image.data, &mut s.window);
    timings.setup_ms = ms(t);

    let t = Instant::now();
    let filter = ZiouFilter::new(opts.alpha, opts.omega);
    let resp = s.filter.run(&filter, window, ww, wh, ring.hole);
    strength(resp, &mut s.strength);
    timings.filter_ms = ms(t);

    let t = Instant::now();
    let region = |x: usize, y: usize| ring.examined(x, y);
    let detection = detect_lines(
        resp,
        &s.strength,
        (x0, y0),
        &region,
        resp.input_max_abs,
        &opts.line_options(),
        &mut s.pixels,
    );
    timings.lines_ms = ms(t);

    let t = Instant::now();
    let mut binary = BinaryImage::new(image.width, image.height);
    frame_points(
        &map,
        &setup.plane,
        &setup.frame,
        setup.ring_px,
        &s.pixels,
        &mut s.exact,
        &mut s.points,
        &mut binary,
    );
    timings.undistort_ms = ms(t);
    Ok(Ridges {
        window: ring.window,
        detection,
        binary,
    })
}

/// Step 5: the polar Hough transform about the disc centre, peak
/// extraction and refinement (timed inside).
fn hough_lines(
    s: &mut Scratch,
    setup: &Setup,
    opts: &MeasureOptions,
) -> Result<(Vec<FittedLine>, crate::stages::extract::ExtractStats), Error> {
    let ex_opts = opts.extract_options(setup.rho_px.0, setup.rho_px.1);
    extract(&s.points, &ex_opts, &mut s.extract).map_err(|e| Error::TooManyVotes {
        points: e.points,
        limit: e.limit,
        theta_cell_deg: opts.theta_cell_deg,
        orientation_tol_deg: opts.orientation_tol_deg,
    })
}

/// Steps 6 and 7: the profile fit, the ballistic correction, each line's
/// sd, overlap and quality, and the geometry and kinematics of each line.
/// Returns the lines, their trajectories and the count rejected outside
/// the outlet-angle bounds.
#[allow(clippy::too_many_arguments)]
fn measure_lines(
    image: &GrayImage,
    rig: &Rig,
    setup: &Setup,
    points: &[FramePoint],
    lines: Vec<FittedLine>,
    opts: &MeasureOptions,
    ridges: &Ridges,
    timings: &mut StageTimings,
) -> (Vec<FittedLine>, Vec<crate::output::Trajectory>, usize) {
    let t = Instant::now();
    let kin = Kinematics::new(rig, setup.frame, setup.plane);
    let px = PlanePixels {
        lens: setup.lens,
        plane: setup.plane,
    };
    let (fits, profile) = fit_lines(image, &px, &setup.frame, points, lines, rig, kin, opts);
    let lines = fits.lines;
    let t_assess = Instant::now();
    let assessed = Assessment::of(
        &kin,
        &lines,
        &fits.samples,
        profile.then_some(&fits.profiled[..]),
        Some(&fits.cov),
        &fits.shape,
        &ridges.binary,
    );
    timings.assess_ms = ms(t_assess);
    let (trajectories, outside) = kin.trajectories(&lines, &assessed);
    timings.kinematics_ms = ms(t);
    (lines, trajectories, outside)
}

/// The summary's record of what each stage found.
fn detection(
    setup: &Setup,
    ridges: &Ridges,
    s: &Scratch,
    lines: &[FittedLine],
    ex: &crate::stages::extract::ExtractStats,
    outside: usize,
) -> Detection {
    let a = setup.frame.center.0;
    let det = &ridges.detection;
    Detection {
        window_px: ridges.window,
        ring_px: [setup.ring_px.0, setup.ring_px.1],
        center_ideal_px: [a.x, a.y],
        vane_radius_px: setup.r_vane,
        rho_range_px: [setup.rho_px.0, setup.rho_px.1],
        strength_median: det.median as f64,
        strength_sigma: det.sigma as f64,
        hysteresis_high: det.high as f64,
        hysteresis_low: det.low as f64,
        nms_candidates: det.candidates,
        line_pixels: s.pixels.len(),
        ring_line_pixels: s.points.len(),
        assigned_pixels: lines.iter().map(|l| l.members.len()).sum(),
        hough_votes: ex.total_votes,
        hough_cell_threshold: ex.cell_threshold,
        peaks_examined: ex.peaks_examined,
        peaks_rejected: ex.peaks_rejected,
        rejected_outside_bounds: outside,
    }
}

#[cfg(test)]
mod known_answers;
#[cfg(test)]
pub(crate) mod tests;
