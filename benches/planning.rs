//! Planning time on a fixed set of suite-like tasks, one per template and map size: the plain
//! planner (heuristic selection, BFS travel times, geometric generator) and, with the `learned`
//! feature, the default planner (time predictor, Transformer with four candidates, geometric
//! fallback).
//!
//! Run: `cargo bench -p stl-zero --no-default-features --bench planning` (plain only, release),
//! or `cargo bench --profile dev --workspace --bench planning` (both; burn is not rebuilt).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_maze::MapPreset;
use stl_zero::Planner;
use stl_zero::suite::generate_suite;

fn bench(c: &mut Criterion) {
    let mut planners = vec![("plain", Planner::plain())];
    if cfg!(feature = "learned") {
        planners.push(("learned", Planner::default()));
    }
    for (name, planner) in &planners {
        bench_planner(c, name, planner);
    }
}

fn bench_planner(c: &mut Criterion, name: &str, planner: &Planner) {
    let mut group = c.benchmark_group(format!("plan_{name}"));
    if name != "plain" {
        group.sample_size(10);
    }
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
