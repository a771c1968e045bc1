//! Trajectory generation: a 128-step trajectory (32 tokens of 4 steps) on a 9x9 and a 15x15
//! maze with three sub-tasks, with the key/value cache (the plain-loop context pass and step of
//! `stl_learn::generator::decode`, which every rollout uses) and with a full pass per token
//! (burn's forward, the reference), for one candidate and a batch of four; and the same with 2
//! steps per token (64 tokens).
//!
//! Run (dev profile, whose dependencies are optimised, so burn is not rebuilt):
//! `cargo bench --profile dev --workspace --bench generation`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use stl_learn::generator::{GenSubTask, GenSubTaskKind};
use stl_learn::{GenTask, GeneratorConfig, GeneratorModel, device};
use stl_maze::{Cell, CellRect, Maze, perfect_maze};

fn task(maze: &Maze) -> GenTask {
    let free: Vec<Cell> = maze.free_cells().collect();
    let sub = |kind, c: Cell, window: (usize, usize)| GenSubTask {
        kind,
        rect: CellRect::single(c),
        target: maze.centre_of(c),
        window,
        time: window.0,
    };
    let mut t = GenTask {
        start: maze.centre_of(free[0]),
        subtasks: vec![
            sub(GenSubTaskKind::Reach, free[free.len() / 3], (40, 40)),
            sub(GenSubTaskKind::Stay, free[free.len() / 2], (80, 96)),
            sub(GenSubTaskKind::Reach, free[free.len() - 1], (128, 128)),
        ],
        steps: 128,
    };
    t.sort();
    t
}

fn bench(c: &mut Criterion) {
    let dev = device("flex").expect("flex");
    dev.seed(0);
    let cfg = GeneratorConfig::default();
    let model = GeneratorModel {
        net: cfg.init(&dev),
        config: cfg,
    };
    let mut group = c.benchmark_group("generate_128_steps");
    group.sample_size(10);
    for size in [9usize, 15] {
        let maze = perfect_maze(size, size, 12.0, 0.25, 1).unwrap();
        let t = task(&maze);
        for batch in [1usize, 4] {
            let items: Vec<(&Maze, &GenTask)> = (0..batch).map(|_| (&maze, &t)).collect();
            let id = format!("{size}x{size}/batch{batch}");
            group.bench_with_input(BenchmarkId::new("cached", &id), &items, |b, items| {
                b.iter(|| model.generate(items, &[], 0, &dev))
            });
            group.bench_with_input(BenchmarkId::new("uncached", &id), &items, |b, items| {
                b.iter(|| model.generate_uncached(items, &[], 0, &dev))
            });
        }
    }
    let k2 = GeneratorConfig {
        steps_per_token: 2,
        ..GeneratorConfig::default()
    };
    let model2 = GeneratorModel {
        net: k2.init(&dev),
        config: k2,
    };
    let maze = perfect_maze(9, 9, 12.0, 0.25, 1).unwrap();
    let t = task(&maze);
    let items = [(&maze, &t)];
    group.bench_function("cached_2_steps_per_token/9x9/batch1", |b| {
        b.iter(|| model2.generate(&items, &[], 0, &dev))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
