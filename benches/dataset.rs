//! Offline dataset generation speed: steps generated per second on one core.
//!
//! Run: `cargo bench -p stl-dynamics --bench dataset`. The group's throughput line is steps/s.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stl_dynamics::{DatasetConfig, generate_dataset};

fn bench(c: &mut Criterion) {
    let cfg = DatasetConfig {
        maps: 100,
        trajectories_per_map: 8,
        seed: 1,
        ..DatasetConfig::default()
    };
    let steps = generate_dataset(&cfg, |_, _| {}).unwrap().steps();
    let mut group = c.benchmark_group("dataset");
    group.sample_size(10);
    group.throughput(Throughput::Elements(steps as u64));
    group.bench_function(format!("generate_{steps}_steps"), |b| {
        b.iter(|| generate_dataset(&cfg, |_, _| {}).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
