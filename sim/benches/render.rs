//! One full 1008 × 1018 exposure of the paper's concave KCl case with
//! 2,000 granules (`simulate_count`), rendering only (the physics is
//! simulated once outside the timed loop). Target: ≤ 0.5 s on one core:
//! `RAYON_NUM_THREADS=1 cargo bench -p sim --bench render`.

use criterion::{Criterion, criterion_group, criterion_main};
use sim::physics::{TimeWindow, simulate_count};
use sim::render::render_granules;
use sim::scenario::Scenario;

fn bench_render(c: &mut Criterion) {
    let s = Scenario::from_toml_str(include_str!("../../scenarios/paper-concave-kcl.toml"))
        .expect("the shipped scenario parses");
    let sim = simulate_count(&s, TimeWindow::exposure(&s), 2000).expect("simulates");
    assert!(
        sim.granules.len() >= 1900,
        "{} granules",
        sim.granules.len()
    );
    let mut group = c.benchmark_group("render");
    group.sample_size(10);
    group.bench_function("paper_concave_2000_granules_1008x1018", |b| {
        b.iter(|| render_granules(&s, 0, &sim.granules))
    });
    group.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
