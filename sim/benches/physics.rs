//! Granule physics benchmark: 10,000 granules from the feed, along the vane
//! and through the air to a 1 m flight radius, on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

use sim::physics::{TimeWindow, simulate_count};
use sim::scenario::Scenario;

fn load(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    let mut s = Scenario::load(&path).expect("shipped scenario loads");
    s.flight.max_radius_m = 1.0;
    s
}

fn physics(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let mut group = c.benchmark_group("physics");
    group.sample_size(20);
    for name in ["paper-concave-kcl.toml", "flat-plastic-spheres.toml"] {
        let s = load(name);
        let window = TimeWindow::exposure(&s);
        group.bench_function(format!("10k_granules_to_1m_one_core/{name}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    let sim = simulate_count(black_box(&s), window, 10_000).expect("simulates");
                    assert_eq!(sim.granules.len() + sim.stuck, 10_000);
                    sim
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, physics);
criterion_main!(benches);
