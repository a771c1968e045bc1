//! Robustness of `G[0,w]`, `F[0,w]` and `U[0,w]` over signals of 10^4 to 10^6 samples, windows
//! 10 to 10^4, evaluated with a reused [`Workspace`] (as the planner checks many candidates on
//! one formula) and, for contrast, with fresh buffers on every call (`*_fresh`).
//!
//! Run: `cargo bench -p stl-core --bench robustness`. Throughput is reported per sample.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use stl_core::{Monitor, MonitorOptions, NoRegions, Signal, Workspace, parse};

fn signal(n: usize) -> Signal {
    // A deterministic, non-monotone signal (a cheap integer hash), so extrema move. The same
    // signal as `stl_bench::scale::hash_signal`, written out: stl-core cannot depend on stl-bench.
    let x = (0..n)
        .map(|i| ((i as u64).wrapping_mul(2654435761) % 1000) as f64 / 100.0 - 5.0)
        .collect();
    let y = (0..n)
        .map(|i| ((i as u64).wrapping_mul(40503) % 997) as f64 / 100.0 - 5.0)
        .collect();
    Signal::new(vec!["x".into(), "y".into()], vec![x, y]).unwrap()
}

fn bench(c: &mut Criterion) {
    for n in [10_000usize, 100_000, 1_000_000] {
        let s = signal(n);
        let mut group = c.benchmark_group(format!("robustness_n{n}"));
        group.throughput(Throughput::Elements(n as u64));
        if n >= 1_000_000 {
            group.sample_size(20);
        }
        for w in [10usize, 100, 1000, 10_000] {
            if w >= n {
                continue;
            }
            for (name, text) in [
                ("G", format!("G[0,{w}] x > 0")),
                ("F", format!("F[0,{w}] x > 0")),
                ("U", format!("x > -4 U[0,{w}] y > 4")),
            ] {
                let m = Monitor::new(
                    &parse(&text).unwrap(),
                    &NoRegions,
                    MonitorOptions::default(),
                )
                .unwrap();
                let mut ws = Workspace::default();
                group.bench_with_input(BenchmarkId::new(name, w), &s, |b, s| {
                    b.iter(|| m.robustness_trace_with(s, &mut ws).unwrap()[0])
                });
                if w == 10 {
                    group.bench_with_input(
                        BenchmarkId::new(format!("{name}_fresh"), w),
                        &s,
                        |b, s| b.iter(|| m.robustness_trace(s).unwrap()),
                    );
                }
            }
        }
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
