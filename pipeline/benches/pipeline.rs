//! The pipeline on a full 1008 × 1018 synthetic exposure (150 streaks
//! radiating as a spreader's do, Gaussian profile, noise, textured
//! background) with the paper's rig and a 300 px ring: the whole
//! measurement and each stage; and the whole measurement on a dense one
//! (260 streaks, about the paper's flow: `measure_dense_x1`).
//!
//! `cargo bench -p pipeline --features bench --bench pipeline`; prefix
//! with `RAYON_NUM_THREADS=1` for the one-core figures. Every benchmark
//! reuses its buffers (one [`Scratch`], or the stages' own) across
//! iterations, as a caller measuring many images does: the steady state has
//! no page faults.

use criterion::{Criterion, criterion_group, criterion_main};
use model::frame::DiscPoint;
use model::rig::{EXAMPLE_RIG, Rig};
use nalgebra::{Point2, UnitVector2, Vector2};
use pipeline::bench::{
    ExtractOptions, ExtractScratch, FilterScratch, FramePoint, Hole, LineOptions, UndistortMap,
    ZiouFilter, detect_lines, extract, strength,
};
use pipeline::{GrayImage, MeasureOptions, Scratch, StageTimings, measure_with};
use std::hint::black_box;

/// The paper's rig with the benchmark's 300 px ring.
fn rig_text() -> String {
    format!("{EXAMPLE_RIG}\n[measurement]\nring_inner_px = 360.0\nring_width_px = 300.0\n")
}

/// Prints each stage's median inside the measurement (its own clock), over
/// warm runs: what the stage benchmarks time in isolation.
fn stage_medians(scratch: &mut Scratch, img: &GrayImage, rig: &Rig, opts: &MeasureOptions) {
    let runs: Vec<StageTimings> = (0..60)
        .map(|_| {
            measure_with(scratch, img, rig, opts)
                .expect("bench measurement")
                .timings_ms
        })
        .skip(10)
        .collect();
    let median = |f: fn(&StageTimings) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    eprintln!(
        "stage medians in the measurement (ms): setup {:.2}, filter {:.2}, lines {:.2}, \
         undistort {:.2}, hough {:.2}, refine {:.2}, kinematics {:.2} (assessment {:.2}), total {:.2}",
        median(|t| t.setup_ms),
        median(|t| t.filter_ms),
        median(|t| t.lines_ms),
        median(|t| t.undistort_ms),
        median(|t| t.hough_ms),
        median(|t| t.refine_ms),
        median(|t| t.kinematics_ms),
        median(|t| t.assess_ms),
        median(|t| t.total_ms),
    );
}

fn bench(c: &mut Criterion) {
    let rig = Rig::from_toml_str(&rig_text()).expect("bench rig");
    let lens = rig.lens();
    let a = lens.ideal_from_raw(rig.center_raw()).0;
    let (img, _) = pipeline::synth::spreader_exposure(
        &lens,
        [a.x, a.y],
        rig.vane_radius_px(),
        150,
        (20f64.to_radians(), 70f64.to_radians()),
        420.0,
        1,
    );
    let opts = MeasureOptions::default();
    let mut scratch = Scratch::default();
    let m = measure_with(&mut scratch, &img, &rig, &opts).expect("bench measurement");
    eprintln!(
        "bench exposure: {} trajectories, {} ring line pixels, window {:?}",
        m.trajectories.len(),
        m.summary.detection.ring_line_pixels,
        m.summary.detection.window_px,
    );
    stage_medians(&mut scratch, &img, &rig, &opts);
    let mut g = c.benchmark_group("pipeline");
    g.sample_size(30);
    g.bench_function("measure_full_frame", |b| {
        b.iter(|| measure_with(&mut scratch, black_box(&img), &rig, &opts).unwrap())
    });
    let fast = MeasureOptions {
        refine: false,
        ..opts
    };
    g.bench_function("measure_full_frame_no_refine", |b| {
        b.iter(|| measure_with(&mut scratch, black_box(&img), &rig, &fast).unwrap())
    });
    // A dense exposure, about the paper's flow (× 1: ~260 streaks on the
    // frame, most of them crossing or overlapping others): the cost of the
    // profile fit and the assessment where lines crowd. Synthetic, since
    // the pipeline's benches cannot use the simulator.
    let (dense, _) = pipeline::synth::spreader_exposure(
        &lens,
        [a.x, a.y],
        rig.vane_radius_px(),
        260,
        (20f64.to_radians(), 70f64.to_radians()),
        420.0,
        2,
    );
    let md = measure_with(&mut scratch, &dense, &rig, &opts).expect("dense measurement");
    eprintln!(
        "dense exposure: {} ok trajectories ({} ambiguous), {} ring line pixels",
        md.summary.count, md.summary.ambiguous, md.summary.detection.ring_line_pixels,
    );
    stage_medians(&mut scratch, &dense, &rig, &opts);
    g.bench_function("measure_dense_x1", |b| {
        b.iter(|| measure_with(&mut scratch, black_box(&dense), &rig, &opts).unwrap())
    });

    // Stages on the same window the measurement filters.
    let [x0, y0, ww, wh] = m.summary.detection.window_px;
    let mut window = Vec::with_capacity(ww * wh);
    for v in y0..y0 + wh {
        window.extend_from_slice(&img.data[v * 1008 + x0..v * 1008 + x0 + ww]);
    }
    let filter = ZiouFilter::new(opts.alpha, opts.omega);
    // As `measure` does: the inside of the ring less a margin is skipped
    // (slightly smaller here, for the lens's barrel distortion).
    let hole = Some(Hole {
        cx: rig.center_raw().0.x - x0 as f64,
        cy: rig.center_raw().0.y - y0 as f64,
        radius: rig.ring_px().0 - 40.0,
    });
    // As `measure_with` does, the image-sized buffers are reused from one
    // run to the next (fresh pages would fault on first touch every time).
    let mut fs = FilterScratch::default();
    let mut lam = Vec::new();
    g.bench_function("stage_filter", |b| {
        b.iter(|| {
            let r = fs.run(&filter, black_box(&window), ww, wh, hole);
            strength(r, &mut lam);
            lam[lam.len() / 2]
        })
    });
    let resp = fs.run(&filter, &window, ww, wh, hole).clone();
    strength(&resp, &mut lam);
    let (inner, outer) = rig.ring_px();
    let ring_mask: Vec<bool> = (0..ww * wh)
        .map(|i| {
            let r = ((i % ww + x0) as f64 - a.x).hypot((i / ww + y0) as f64 - a.y);
            r >= inner && r <= outer
        })
        .collect();
    let region = |x: usize, y: usize| ring_mask[y * ww + x];
    let mut pixels = Vec::new();
    g.bench_function("stage_nms_hysteresis", |b| {
        b.iter(|| {
            detect_lines(
                &resp,
                black_box(&lam),
                (x0, y0),
                &region,
                100.0,
                &LineOptions::default(),
                &mut pixels,
            )
        })
    });
    detect_lines(
        &resp,
        &lam,
        (x0, y0),
        &region,
        100.0,
        &LineOptions::default(),
        &mut pixels,
    );
    let points: Vec<FramePoint> = pixels
        .iter()
        .filter(|p| region(p.iu as usize - x0, p.iv as usize - y0))
        .map(|p| FramePoint {
            pos: DiscPoint(Point2::new(p.u - a.x, -(p.v - a.y))),
            w: p.strength as f64,
            normal: p
                .normal
                .map(|n| UnitVector2::new_unchecked(Vector2::new(n.x, -n.y))),
        })
        .collect();
    let r_vane = rig.vane_radius_px();
    let (tmin, tmax) = rig.theta_out_bounds_rad();
    let ex = |refine: bool| ExtractOptions {
        theta_cell_rad: opts.theta_cell_deg.to_radians(),
        rho_cell_px: opts.rho_cell_px,
        rho_min_px: r_vane * tmax.cos(),
        rho_max_px: r_vane * tmin.cos(),
        min_pixels: opts.min_segment_px,
        peak_k: opts.peak_k,
        band_px: opts.band_px,
        refine_band_px: opts.refine_band_px,
        refine,
        min_fill: opts.min_fill,
        max_rms_px: opts.max_rms_px,
        max_lines: opts.max_trajectories,
        orientation_tol_rad: opts.orientation_tol_deg.map(f64::to_radians),
        max_votes: pipeline::MAX_HOUGH_VOTES,
    };
    let mut es = ExtractScratch::default();
    let (_, st) = extract(&points, &ex(true), &mut es).unwrap();
    eprintln!("extraction: {st:?}");
    g.bench_function("stage_hough_only", |b| {
        b.iter(|| extract(black_box(&points), &ex(false), &mut es))
    });
    g.bench_function("stage_hough_and_refine", |b| {
        b.iter(|| extract(black_box(&points), &ex(true), &mut es))
    });
    let map = UndistortMap::new(&lens, -0.5, -0.5, 1007.5, 1017.5, 16.0);
    g.bench_function("stage_undistort_pixels", |b| {
        b.iter(|| pixels.iter().map(|p| map.exact(p.u, p.v)[0]).sum::<f64>())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
