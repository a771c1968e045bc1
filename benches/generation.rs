//! Trajectory generation: a 128-step trajectory (32 tokens of 4 steps) on a 9x9 and a 15x15
//! maze with three sub-tasks, with the key/value cache (the plain-loop context pass and step of
//! `stl_learn::generator::decode`, which every rollout uses) and with a full pass per token
//! (burn's forward, the reference), for one candidate and a batch of four; and the same with 2
//! steps per token (64 tokens). Then the two halves of a chained piece on a map larger than
//! the window, at the committed model's shape (d 64, 4 heads, 3 layers): the context pass over
//! a 128x128 maze's window (88 tokens) and one generation step over that cache for one row
//! and for eight.
//!
//! Run: `cargo bench -p stl-learn --bench generation` (release; the dev profile's overflow
//! checks make the loops several times slower).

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
    decode(c, &dev);
}

/// The context pass and one step of `stl_learn::generator::decode` on a windowed 128x128 task.
fn decode(c: &mut Criterion, dev: &stl_learn::Device) {
    use stl_learn::generator::features::{TokenFeaturizer, context_batch};
    let cfg = GeneratorConfig {
        d_model: 64,
        heads: 4,
        layers: 3,
        d_ff: 128,
        ..GeneratorConfig::default()
    };
    let net = cfg.init(dev);
    let maze = perfect_maze(128, 128, 12.0, 0.25, 3).unwrap();
    // Three visits near the start, as a chained piece's next legs are: the window stays 25
    // cells (81 map tokens, 88 in all).
    let free: Vec<Cell> = maze.free_cells().collect();
    let visit = |i: usize, at: usize| GenSubTask {
        kind: GenSubTaskKind::Reach,
        rect: CellRect::single(free[i]),
        target: maze.centre_of(free[i]),
        window: (at, at + 4),
        time: at,
    };
    let t = GenTask {
        start: maze.centre_of(free[0]),
        subtasks: vec![visit(10, 30), visit(20, 60), visit(30, 90)],
        steps: 90,
    };
    let weights = net.decode_weights();
    let ctx = context_batch(&[(&maze, &t)], &cfg, dev);
    let mut group = c.benchmark_group("decode_128x128_window");
    group.sample_size(20);
    group.bench_function("context_pass", |b| b.iter(|| weights.prefill(&ctx)));
    let featurizer = TokenFeaturizer::new(&maze, &t, &cfg);
    for rows in [1usize, 8] {
        let mut cache = weights.prefill(&ctx);
        cache.repeat_row(rows);
        let (mut feats, mut pe) = (Vec::new(), Vec::new());
        for _ in 0..rows {
            featurizer.token(&[t.start], 0, &mut feats, &mut pe);
        }
        group.bench_function(BenchmarkId::new("step", format!("rows{rows}")), |b| {
            b.iter_batched(
                || {
                    // A clone has no room to grow: the step's keys would move the cache.
                    let mut fresh = cache.clone();
                    fresh.reserve(1);
                    fresh
                },
                |mut cache| weights.step(&mut cache, &feats, &pe),
                criterion::BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
