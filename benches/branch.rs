//! DNF plus heuristic scoring and ranking of formulas with 1 to 64 branches on a 9x9 map, BFS
//! done beforehand (once per map and start, as the planner does); and the lazy ranking's top 3
//! of conjunctions of 1 to 40 two-way disjunctions (up to 2^40 branches), never built.
//!
//! Run: `cargo bench -p stl-branch --bench branch`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_branch::{
    BranchSelector, HeuristicSelector, HeuristicWeights, SelectionContext, dnf, rank_lazily,
};
use stl_core::parse;
use stl_maze::{Cell, MapPreset, place_regions};

fn formula(groups: usize) -> String {
    // 2^groups branches: a sequence of either-or reach tasks and an avoid.
    let regions = ["A", "B", "C", "D", "E"];
    let mut parts: Vec<String> = (0..groups)
        .map(|g| {
            let (x, y) = (regions[g % 5], regions[(g + 2) % 5]);
            format!("F[{},{}] (in({x}) | in({y}))", 5 * g, 5 * g + 20)
        })
        .collect();
    parts.push("G[0,40] !in(E)".into());
    parts.join(" & ")
}

fn bench(c: &mut Criterion) {
    let mut maze = MapPreset::L9.generate(1).unwrap();
    place_regions(&mut maze, 5, 2, &[Cell::new(1, 1)], 1).unwrap();
    let reach = maze.bfs(Cell::new(1, 1)).unwrap();
    let selector = HeuristicSelector::default();
    let mut group = c.benchmark_group("dnf_and_rank_9x9");
    for groups in 0..=6 {
        let f = parse(&formula(groups)).unwrap();
        let branches = 1usize << groups;
        group.bench_with_input(BenchmarkId::from_parameter(branches), &f, |b, f| {
            b.iter(|| {
                let d = dnf(f, 1024).unwrap();
                let ctx = SelectionContext {
                    maze: &maze,
                    reach: &reach,
                };
                selector.rank(&d.branches, ctx).map(|r| r.order.len())
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("lazy_top3_9x9");
    for groups in [1, 5, 10, 20, 30, 40] {
        let f = parse(&formula(groups)).unwrap();
        group.bench_with_input(BenchmarkId::from_parameter(groups), &f, |b, f| {
            b.iter(|| {
                let ctx = SelectionContext {
                    maze: &maze,
                    reach: &reach,
                };
                rank_lazily(f, 3, ctx, &HeuristicWeights::default()).map(|r| r.order.len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
