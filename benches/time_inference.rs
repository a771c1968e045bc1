//! Time predictor inference: one batch of 64 queries on a 9x9 map (and a 21x21 one).
//!
//! Run (dev profile, whose dependencies are optimised, so burn is not rebuilt):
//! `cargo bench --profile dev --workspace --bench time_inference`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use stl_learn::{MapQueries, TimeBatch, TimePredictorConfig, device};
use stl_maze::perfect_maze;

fn bench(c: &mut Criterion) {
    let cfg = TimePredictorConfig::default();
    let mut group = c.benchmark_group("time_predictor_batch64");
    group.throughput(Throughput::Elements(64));
    for dev_name in ["flex", "ndarray"] {
        let Ok(dev) = device(dev_name) else { continue };
        dev.seed(0);
        let net = cfg.init(&dev);
        for size in [9usize, 21] {
            let maze = perfect_maze(size, size, 12.0, 0.25, 1).unwrap();
            let free: Vec<[f64; 2]> = maze.free_cells().map(|c| maze.centre_of(c)).collect();
            let pairs: Vec<([f64; 2], [f64; 2])> = (0..64)
                .map(|k| (free[k % free.len()], free[(7 * k + 3) % free.len()]))
                .collect();
            group.bench_with_input(BenchmarkId::new(dev_name, size), &pairs, |b, pairs| {
                b.iter(|| {
                    let batch = TimeBatch::new(&[MapQueries { maze: &maze, pairs }], &cfg, &dev);
                    net.forward(&batch, &cfg).into_data()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
