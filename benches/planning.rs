//! Planning time on a fixed set of suite-like tasks, one per template and map size: the plain
//! planner (heuristic selection, BFS travel times, geometric generator) and, where `stl-plan`
//! has its `learned` feature, the paper's pipeline (time predictor, Transformer with four
//! candidates, geometric fallback).
//!
//! Run: `cargo bench -p stl-bench --bench planning` (plain only, release, no burn), or
//! `cargo bench --profile dev --workspace --bench planning` (both; burn is not rebuilt).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_bench::suite::generate_suite;
use stl_maze::MapPreset;
use stl_plan::{Pipeline, Planner};

fn bench(c: &mut Criterion) {
    let mut planners = vec![("plain", Planner::plain())];
    // Where `stl-plan` has its `learned` feature (any workspace build with the command line).
    if let Ok(paper) = Planner::for_pipeline(Pipeline::Learned) {
        planners.push(("learned", paper));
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
