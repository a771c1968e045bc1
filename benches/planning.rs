//! Planning time of the plain planner (heuristic selection, BFS travel times, geometric
//! generator) on a fixed set of suite-like tasks, one per template and map size.
//!
//! Run: `cargo bench -p stl-zero --no-default-features --bench planning`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_maze::MapPreset;
use stl_zero::Planner;
use stl_zero::suite::generate_suite;

fn bench(c: &mut Criterion) {
    let planner = Planner::default();
    let mut group = c.benchmark_group("plan");
    for preset in MapPreset::ALL {
        let suite = generate_suite(preset, 9, 7);
        let tasks: Vec<_> = suite
            .tasks
            .iter()
            .map(|t| (t, stl_core::parse(&t.formula).unwrap()))
            .collect();
        group.bench_with_input(
            BenchmarkId::new("nine_templates", preset.scale()),
            &tasks,
            |b, tasks| {
                b.iter(|| {
                    tasks
                        .iter()
                        .filter(|(t, f)| planner.plan(&t.maze, t.start, f).is_ok())
                        .count()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
