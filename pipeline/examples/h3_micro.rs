use std::time::Instant;
fn main() {
    let (w, h) = (1008usize, 1018usize);
    let mut img = pipeline::GrayImage::filled(w as u32, h as u32, 10.0);
    pipeline::synth::add_noise(&mut img, 2.0, 1);
    let filt = pipeline::ziou::ZiouFilter::new(0.75, 0.01);
    let g: pipeline::ziou::Recursion<f32> = filt.g.cast();
    let mut out = vec![0f32; h * 64];
    let mut sc = pipeline::ziou::StripScratch::default();
    let mut best = f64::INFINITY;
    for _ in 0..50 {
        let t = Instant::now();
        for c0 in (0..w - 64).step_by(64) {
            pipeline::ziou::filter_strip_into(
                &g,
                &img.data,
                w,
                h,
                c0,
                64,
                &[(0, h)],
                &mut out,
                &mut sc,
            );
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(&out);
    }
    println!("one column pass over the image (no transpose): {best:.2} ms");
    let mut dst = vec![0f32; w * h];
    let mut best = f64::INFINITY;
    for _ in 0..50 {
        let t = Instant::now();
        let mut v = vec![0f32; w * h];
        v[7] = 1.0;
        std::hint::black_box(&v);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("alloc+touch 4MB: {best:.2} ms");
    let mut best = f64::INFINITY;
    for _ in 0..50 {
        let t = Instant::now();
        dst.copy_from_slice(&img.data);
        std::hint::black_box(&dst);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("copy 4MB: {best:.2} ms");
    let mut best = f64::INFINITY;
    for _ in 0..20 {
        let t = Instant::now();
        let r = pipeline::ziou::responses(&filt, &img.data, w, h, None);
        std::hint::black_box(&r);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("responses: {best:.2} ms");
    let mut best = f64::INFINITY;
    let mut big = vec![0f32; w * h];
    for _ in 0..20 {
        let t = Instant::now();
        for k in 0..w / 64 {
            let c0 = k * 64;
            pipeline::ziou::filter_strip_into(
                &g,
                &img.data,
                w,
                h,
                c0,
                64,
                &[(0, h)],
                &mut out,
                &mut sc,
            );
            let chunk = &mut big[c0 * h..(c0 + 64) * h];
            for r in 0..h {
                for j in 0..64 {
                    chunk[j * h + r] = out[r * 64 + j];
                }
            }
        }
        std::hint::black_box(&big);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!("pass + naive transpose: {best:.2} ms");
}
#[allow(dead_code)]
fn more() {}
