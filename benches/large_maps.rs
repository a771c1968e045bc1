//! Planning time on large braided mazes (issue 16): a three-visit sequence with windows from the
//! BFS distances (1.5 times the nominal cruise time of each leg, plus 10 steps), on 33x33, 65x65
//! and 128x128 maps, with the plain planner.
//!
//! Run: `cargo bench -p stl-bench --bench large_maps` (release, no burn).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_maze::{Cell, Maze, perfect_maze, place_regions};
use stl_plan::Planner;

/// A map of `n x n` cells with regions A, B, C, the start, and the sequence formula.
pub fn task(n: usize, seed: u64) -> (Maze, [f64; 2], stl_core::Formula) {
    let mut maze = perfect_maze(n, n, 12.0, 0.25, seed).expect("a maze");
    let start = maze.free_cells().next().expect("a free cell");
    place_regions(&mut maze, 3, (n / 4) as u32, &[start], seed).expect("regions");
    let cell = |name: &str| maze.region(name).expect("placed").rect.min();
    let dist = |a: Cell, b: Cell| {
        maze.bfs(a)
            .ok()
            .and_then(|r| r.distance(b))
            .expect("reachable")
    };
    let (a, b, c) = (cell("A"), cell("B"), cell("C"));
    // Cells of 12 m at the nominal 2 m/step: 6 steps per cell.
    let legs = [dist(start, a), dist(a, b), dist(b, c)];
    let mut t = 0;
    let mut parts = Vec::new();
    for (leg, name) in legs.iter().zip(["A", "B", "C"]) {
        t += (*leg as usize * 6) * 3 / 2 + 10;
        parts.push(format!("F[0,{t}] in({name})"));
    }
    let formula = stl_core::parse(&parts.join(" & ")).expect("a formula");
    (maze.clone(), maze.centre_of(start), formula)
}

fn bench(c: &mut Criterion) {
    let planner = Planner::plain();
    let mut group = c.benchmark_group("plan_plain_large");
    group.sample_size(10);
    for n in [33usize, 65, 128] {
        let (maze, start, formula) = task(n, 3);
        let plan = planner.plan(&maze, start, &formula).expect("a plan");
        eprintln!(
            "TIMINGS {n}: {:?} horizon {}",
            plan.timings,
            formula.horizon()
        );
        group.bench_with_input(BenchmarkId::new("sequence3", n), &n, |b, _| {
            b.iter(|| planner.plan(&maze, start, &formula).expect("a plan"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
