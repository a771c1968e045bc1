//! Planning time on large braided mazes: a three-visit sequence with windows from the
//! BFS distances (1.5 times the nominal cruise time of each leg, plus 10 steps), on 33x33, 65x65
//! and 128x128 maps, with the plain planner.
//!
//! Run: `cargo bench -p stl-bench --bench large_maps` (release, no burn).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_bench::scale::sequence_task;
use stl_plan::Planner;

fn bench(c: &mut Criterion) {
    let planner = Planner::plain();
    let mut group = c.benchmark_group("plan_plain_large");
    group.sample_size(10);
    for n in [33usize, 65, 128] {
        let (maze, start, formula) = sequence_task(n, 3).expect("a task");
        planner.plan(&maze, start, &formula).expect("a plan");
        group.bench_with_input(BenchmarkId::new("sequence3", n), &n, |b, _| {
            b.iter(|| planner.plan(&maze, start, &formula).expect("a plan"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
