//! The trajectory Transformer: masking, shapes, training, scheduled sampling, cached
//! inference, records.

use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stl_dynamics::{Dataset, DatasetConfig, generate_dataset};
use stl_learn::generator::features::{TokenFeaturizer, context_batch, traj_tensors};
use stl_learn::generator::train::{Minibatch, minibatch_loss};
use stl_learn::{
    GenTask, GenTrainConfig, GeneratorCard, GeneratorConfig, GeneratorModel, LearnError,
    hindsight_samples_for, load_generator, save_generator, train_generator,
};
use stl_maze::Maze;

/// burn's seed is one process-wide RNG and weights initialise lazily: tests that build models
/// run one at a time so that seeded runs repeat.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn dev() -> Device {
    stl_learn::device("flex").unwrap()
}

fn small() -> GeneratorConfig {
    GeneratorConfig {
        d_model: 32,
        heads: 4,
        layers: 2,
        d_ff: 64,
        ..GeneratorConfig::default()
    }
}

fn data() -> Dataset {
    let cfg = DatasetConfig {
        maps: 6,
        trajectories_per_map: 3,
        sizes: vec![5, 7, 9],
        seed: 4,
        ..DatasetConfig::default()
    };
    generate_dataset(&cfg, |_, _| {}).unwrap()
}

fn samples(d: &Dataset, n: usize, seed: u64) -> Vec<stl_learn::GenSample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    hindsight_samples_for(
        d,
        &stl_learn::HindsightConfig::default(),
        n,
        |_| true,
        &mut rng,
    )
}

/// Each sample's map and task, as `generate` and `context_batch` take them.
fn items_of<'a>(d: &'a Dataset, s: &'a [stl_learn::GenSample]) -> Vec<(&'a Maze, &'a GenTask)> {
    s.iter().map(|x| (&d.maps[x.map], &x.task)).collect()
}

/// A card with only a kind and a configuration.
fn bare_card(cfg: &GeneratorConfig) -> GeneratorCard {
    GeneratorCard {
        kind: stl_learn::GENERATOR_KIND.into(),
        config: cfg.clone(),
        training: None,
        report: None,
        command: None,
    }
}

fn model(cfg: &GeneratorConfig, seed: u64) -> GeneratorModel {
    let device = dev();
    device.seed(seed);
    GeneratorModel {
        net: cfg.init(&device),
        config: cfg.clone(),
    }
}

/// Teacher-forced features of `samples` (fed = truth), `g` tokens each.
fn teacher_features(
    d: &Dataset,
    s: &[stl_learn::GenSample],
    cfg: &GeneratorConfig,
    g: usize,
) -> (Vec<f32>, Vec<f32>) {
    let k = cfg.steps_per_token;
    let (mut f, mut p) = (Vec::new(), Vec::new());
    for x in s {
        let fz = TokenFeaturizer::new(&d.maps[x.map], &x.task, cfg);
        let mut fed = x.truth.clone();
        let last = *fed.last().unwrap();
        fed.resize(g * k + 1, last);
        for h in 0..g {
            fz.token(&fed, h, &mut f, &mut p);
        }
    }
    (f, p)
}

fn values(t: Tensor<3>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn a_step_does_not_see_later_trajectory_tokens() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 1);
    let s = samples(&d, 3, 7);
    let items = items_of(&d, &s);
    let ctx = context_batch(&items, &cfg, &dev());
    let g = 6;
    let (f, p) = teacher_features(&d, &s, &cfg, g);
    let w = cfg.widths().traj;
    let before = values(m.net.forward(
        &ctx,
        traj_tensors(f.clone(), p.clone(), 3, g, &cfg, &dev()).0,
        traj_tensors(f.clone(), p.clone(), 3, g, &cfg, &dev()).1,
    ));
    // Scramble tokens 3.. of every sample.
    let t = 2;
    let (mut f2, mut p2) = (f.clone(), p.clone());
    for b in 0..3 {
        for h in t + 1..g {
            for v in &mut f2[(b * g + h) * w..(b * g + h + 1) * w] {
                *v = -*v + 3.0;
            }
            for v in &mut p2[(b * g + h) * cfg.d_model..(b * g + h + 1) * cfg.d_model] {
                *v += 1.5;
            }
        }
    }
    let (tf, tp) = traj_tensors(f2, p2, 3, g, &cfg, &dev());
    let after = values(m.net.forward(&ctx, tf, tp));
    let k2 = 2 * cfg.steps_per_token;
    for b in 0..3 {
        for h in 0..g {
            let r = (b * g + h) * k2..(b * g + h + 1) * k2;
            let same = before[r.clone()]
                .iter()
                .zip(&after[r])
                .all(|(x, y)| (x - y).abs() < 1e-5);
            assert_eq!(same, h <= t, "sample {b} token {h}");
        }
    }
}

#[test]
fn shapes_for_several_map_sizes_and_subtask_counts() {
    let _serial = serial();
    let d = data();
    let device = dev();
    for cfg in [
        small(),
        GeneratorConfig {
            steps_per_token: 2,
            guidance: false,
            patch: 2,
            ..small()
        },
    ] {
        let m = model(&cfg, 2);
        let s = samples(&d, 8, 3);
        let sizes: std::collections::BTreeSet<usize> =
            s.iter().map(|x| d.maps[x.map].rows()).collect();
        let counts: std::collections::BTreeSet<usize> =
            s.iter().map(|x| x.task.subtasks.len()).collect();
        assert!(
            sizes.len() >= 2 && counts.len() >= 2,
            "{sizes:?} {counts:?}"
        );
        let items = items_of(&d, &s);
        let ctx = context_batch(&items, &cfg, &device);
        let g = 5;
        let (f, p) = teacher_features(&d, &s, &cfg, g);
        let (f, p) = traj_tensors(f, p, 8, g, &cfg, &device);
        let out = m.net.forward(&ctx, f, p);
        assert_eq!(out.dims(), [8, g, 2 * cfg.steps_per_token]);
        // Generation returns steps + 1 points per task, starting at the start.
        let generated = m.generate(&items, &[], 0, &device);
        for (x, pts) in s.iter().zip(&generated) {
            assert_eq!(pts.len(), x.task.steps + 1);
            assert_eq!(pts[0], x.task.start);
            assert!(pts.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        }
    }
}

#[test]
fn one_training_step_lowers_the_loss() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let ad = dev().autodiff();
    ad.seed(5);
    let net = cfg.init(&ad);
    let s = samples(&d, 4, 11);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let loss = |n: &stl_learn::TrajectoryTransformer, rng: &mut ChaCha8Rng| {
        minibatch_loss(
            n,
            None,
            Minibatch {
                maps: &d.maps,
                samples: &s,
            },
            &cfg,
            0.0,
            0.5,
            rng,
            &ad,
        )
    };
    let l0 = loss(&net, &mut rng);
    let v0 = l0.clone().into_data().try_to_vec::<f32>().unwrap()[0];
    let mut optim = AdamConfig::new().init();
    let grads = GradientsParams::from_grads(l0.backward(), &net);
    let net = optim.step(1e-3, net, grads);
    let v1 = loss(&net, &mut rng)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()[0];
    assert!(v1 < v0, "{v1} !< {v0}");
}

#[test]
fn epsilon_zero_is_teacher_forcing() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 9);
    let s = samples(&d, 4, 13);
    let device = dev();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut loss = |epsilon: f64, smoothness: f64| {
        minibatch_loss(
            &m.net,
            None,
            Minibatch {
                maps: &d.maps,
                samples: &s,
            },
            &cfg,
            epsilon,
            smoothness,
            &mut rng,
            &device,
        )
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()[0]
    };
    let zero = loss(0.0, 0.0);
    let smooth = loss(0.0, 0.5);
    // Feeding the model's own predictions changes the loss.
    let one = loss(1.0, 0.0);
    // The teacher-forced loss by hand: offsets from the true prefix against the true positions.
    let k = cfg.steps_per_token;
    let g = s.iter().map(|x| x.task.steps.div_ceil(k)).max().unwrap();
    let items = items_of(&d, &s);
    let ctx = context_batch(&items, &cfg, &device);
    let (f, p) = teacher_features(&d, &s, &cfg, g);
    let (f, p) = traj_tensors(f, p, s.len(), g, &cfg, &device);
    let out = values(m.net.forward(&ctx, f, p));
    let (mut sum, mut rough, mut n) = (0f64, 0f64, 0usize);
    for (b, x) in s.iter().enumerate() {
        let cs = d.maps[x.map].cell_size();
        for h in 0..g {
            // This token's errors so far; the two steps before it count as exact.
            let mut e: Vec<[f64; 2]> = Vec::new();
            for j in 0..k {
                let i = h * k + j + 1;
                if i > x.task.steps {
                    continue;
                }
                let base = x.truth[h * k];
                let o = ((b * g + h) * k + j) * 2;
                let ex = f64::from(out[o]) - (x.truth[i][0] - base[0]) / cs;
                let ey = f64::from(out[o + 1]) - (x.truth[i][1] - base[1]) / cs;
                sum += ex * ex + ey * ey;
                let back = |m: usize| if j >= m { e[j - m] } else { [0.0, 0.0] };
                let (p1, p2) = (back(1), back(2));
                let ax = ex - 2.0 * p1[0] + p2[0];
                let ay = ey - 2.0 * p1[1] + p2[1];
                rough += ax * ax + ay * ay;
                e.push([ex, ey]);
                n += 1;
            }
        }
    }
    let by_hand = sum / n as f64;
    assert!(
        (f64::from(zero) - by_hand).abs() < 1e-4 * by_hand.max(1.0),
        "{zero} vs {by_hand}"
    );
    // The smoothness term: acceleration errors along each token, weighted.
    let smooth_by_hand = by_hand + 0.5 * rough / n as f64;
    assert!(
        (f64::from(smooth) - smooth_by_hand).abs() < 1e-4 * smooth_by_hand.max(1.0),
        "{smooth} vs {smooth_by_hand}"
    );
    assert!(smooth_by_hand > by_hand * 1.01);
    assert!((one - zero).abs() > 1e-6, "{one} vs {zero}");
}

#[test]
fn cached_generation_equals_uncached() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 3);
    let s = samples(&d, 3, 17);
    let items = items_of(&d, &s);
    let noise = [0.0, 0.2, 0.0];
    // The cached rollout (returned) agrees with the full pass per token, point for point
    // within 1e-3.
    let cached_agreeing = |items: &[_]| {
        let a = m.generate(items, &noise, 5, &dev());
        let b = m.generate_uncached(items, &noise, 5, &dev());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.len(), y.len());
            for (p, q) in x.iter().zip(y) {
                assert!((p[0] - q[0]).abs() < 1e-3 && (p[1] - q[1]).abs() < 1e-3);
            }
        }
        a
    };
    let a = cached_agreeing(&items);
    // Copies of one task (candidates) share one context pass and one featurizer; the shared
    // path computes what the full pass per token computes.
    let a2 = cached_agreeing(&[items[1], items[1], items[1]]);
    assert_eq!(a2[0], a2[2], "the two noiseless copies roll out alike");
    assert_ne!(a2[0], a2[1]);
    // Noise gives another candidate; no noise is deterministic.
    let again = m.generate(&items, &noise, 5, &dev());
    assert_eq!(a, again);
    let other = m.generate(&items, &[0.0, 0.2, 0.0], 6, &dev());
    assert_eq!(a[0], other[0]);
    assert_ne!(a[1], other[1]);
}

#[test]
fn record_round_trip_and_typed_errors() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 4);
    let dir = std::env::temp_dir().join(format!("stlz-gen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("g");
    let card = bare_card(&cfg);
    save_generator(&m, &card, &stem).unwrap();
    let (back, c) = load_generator(&stem, Some(&cfg), &dev()).unwrap();
    assert_eq!(c, card);
    let s = samples(&d, 2, 19);
    let items = items_of(&d, &s);
    assert_eq!(
        m.generate(&items, &[], 0, &dev()),
        back.generate(&items, &[], 0, &dev())
    );
    // Another configuration asked for.
    let other = GeneratorConfig {
        layers: 3,
        ..cfg.clone()
    };
    assert!(matches!(
        load_generator(&stem, Some(&other), &dev()),
        Err(LearnError::ConfigMismatch { .. })
    ));
    // A card whose config does not match the weights.
    let lying = GeneratorCard {
        config: other,
        ..card.clone()
    };
    std::fs::write(
        stem.with_extension("json"),
        serde_json::to_string(&lying).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        load_generator(&stem, None, &dev()),
        Err(LearnError::Record { .. })
    ));
    // A time predictor's card.
    let mut v: serde_json::Value = serde_json::to_value(&card).unwrap();
    v["kind"] = "time_predictor".into();
    std::fs::write(stem.with_extension("json"), v.to_string()).unwrap();
    assert!(matches!(
        load_generator(&stem, None, &dev()),
        Err(LearnError::ConfigMismatch { .. })
    ));
    // Corrupt weights.
    std::fs::write(
        stem.with_extension("json"),
        serde_json::to_string(&card).unwrap(),
    )
    .unwrap();
    std::fs::write(stem.with_extension("bpk"), b"BURN not really").unwrap();
    let e = load_generator(&stem, None, &dev()).unwrap_err();
    assert!(matches!(e, LearnError::Record { .. }), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_scheduled_sampling_ramp_has_its_values_at_given_steps() {
    // epsilon 0.5 ramped linearly between 20% and 70% of 10 steps.
    let cfg = GenTrainConfig {
        steps: 10,
        epsilon: 0.5,
        epsilon_ramp: (0.2, 0.7),
        ..GenTrainConfig::default()
    };
    let want = [0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.5, 0.5];
    for (step, w) in want.iter().enumerate() {
        assert!(
            (cfg.epsilon_at(step) - w).abs() < 1e-12,
            "step {step}: {}",
            cfg.epsilon_at(step)
        );
    }
    // A step ramp (start == end) switches from 0 to epsilon at the start.
    let step = GenTrainConfig {
        epsilon_ramp: (0.5, 0.5),
        ..cfg.clone()
    };
    assert_eq!((step.epsilon_at(4), step.epsilon_at(5)), (0.0, 0.5));
    // Teacher forcing: epsilon 0 throughout.
    let tf = GenTrainConfig {
        epsilon: 0.0,
        ..cfg
    };
    assert!((0..=10).all(|s| tf.epsilon_at(s) == 0.0));
}

#[test]
fn a_tiny_training_run_reports_and_is_seeded() {
    let _serial = serial();
    let d = data();
    let cfg = GenTrainConfig {
        model: small(),
        batch: 2,
        steps: 3,
        eval_every: 2,
        eval_tasks: 4,
        holdout: 3,
        epsilon: 0.5,
        epsilon_ramp: (0.0, 0.5),
        seed: 8,
        ..GenTrainConfig::default()
    };
    let mut seen = Vec::new();
    let (m1, r1) = train_generator(&d, &cfg, &dev(), &mut |p| seen.push(p.epsilon)).unwrap();
    assert_eq!(r1.steps, 3);
    assert_eq!(r1.history.len(), 2);
    // Steps 1..=3 of 3 with the ramp over the first half: epsilon 0.5 * min(1, (s/3) / 0.5).
    assert_eq!(seen.len(), 3);
    for (got, want) in seen.iter().zip([1.0 / 3.0, 0.5, 0.5]) {
        assert!((got - want).abs() < 1e-12, "{seen:?}");
    }
    let (m2, r2) = train_generator(&d, &cfg, &dev(), &mut |_| {}).unwrap();
    assert_eq!(r1.history, r2.history);
    let s = samples(&d, 1, 2);
    let items = items_of(&d, &s);
    assert_eq!(
        m1.generate(&items, &[], 0, &dev()),
        m2.generate(&items, &[], 0, &dev())
    );
    // Sizes that do not fit: a typed error, not a panic.
    let odd = GenTrainConfig {
        model: GeneratorConfig {
            d_model: 30,
            heads: 4,
            ..small()
        },
        ..cfg.clone()
    };
    assert!(matches!(
        train_generator(&d, &odd, &dev(), &mut |_| {}),
        Err(LearnError::Data(m)) if m.contains("multiple of heads")
    ));
    let zero = GenTrainConfig {
        model: GeneratorConfig {
            steps_per_token: 0,
            ..small()
        },
        ..cfg.clone()
    };
    assert!(matches!(
        train_generator(&d, &zero, &dev(), &mut |_| {}),
        Err(LearnError::Data(_))
    ));
    // Every map held out: a typed error.
    let none = GenTrainConfig {
        holdout: 1,
        ..cfg.clone()
    };
    assert!(matches!(
        train_generator(&d, &none, &dev(), &mut |_| {}),
        Err(LearnError::Data(_))
    ));
}

#[test]
fn a_record_generates_the_same_on_both_cpu_backends() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 6);
    let dir = std::env::temp_dir().join(format!("stlz-gen-nd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("g");
    let card = bare_card(&cfg);
    save_generator(&m, &card, &stem).unwrap();
    let nd = stl_learn::device("ndarray").unwrap();
    let (on_nd, _) = load_generator(&stem, Some(&cfg), &nd).unwrap();
    let s = samples(&d, 2, 23);
    let items = items_of(&d, &s);
    let a = m.generate(&items, &[], 0, &dev());
    let b = on_nd.generate(&items, &[], 0, &nd);
    for (x, y) in a.iter().zip(&b) {
        for (p, q) in x.iter().zip(y) {
            assert!(
                (p[0] - q[0]).abs() < 1e-2 && (p[1] - q[1]).abs() < 1e-2,
                "{p:?} {q:?}"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn leg_wise_generation_with_one_candidate_is_the_mean_rollout_and_legs_share_their_prefix() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 6);
    let s = samples(&d, 4, 23);
    for shield in [false, true] {
        let one = stl_learn::LegwiseOptions {
            candidates: 1,
            noise: 0.1,
            retries: 0,
            shield,
            stop: Default::default(),
        };
        for x in &s {
            let maze = &d.maps[x.map];
            let items = [(maze, &x.task)];
            let whole = if shield {
                m.generate_shielded(&items, &[0.0], 0, &dev())
            } else {
                m.generate(&items, &[0.0], 0, &dev())
            };
            let legwise = m.generate_legwise(maze, &x.task, &one, 0, &dev());
            assert_eq!(legwise.len(), 1);
            assert_eq!(legwise[0].len(), x.task.steps + 1);
            for (p, q) in legwise[0].iter().zip(&whole[0]) {
                assert!((p[0] - q[0]).abs() < 1e-6 && (p[1] - q[1]).abs() < 1e-6);
            }
        }
    }
    // Several candidates: the final ones differ only after the last kept leg.
    let many = stl_learn::LegwiseOptions {
        candidates: 3,
        noise: 0.3,
        retries: 1,
        shield: false,
        stop: Default::default(),
    };
    let x = s
        .iter()
        .find(|x| {
            x.task
                .subtasks
                .iter()
                .filter(|t| t.kind.has_target())
                .count()
                >= 2
        })
        .expect("a task with two legs");
    let maze = &d.maps[x.map];
    let out = m.generate_legwise(maze, &x.task, &many, 9, &dev());
    // Three per sampling round of the last leg (one retry when none passed).
    assert!(out.len() == 3 || out.len() == 6, "{}", out.len());
    let first_leg = x
        .task
        .subtasks
        .iter()
        .filter(|t| t.kind.has_target())
        .map(|t| t.time)
        .min()
        .unwrap();
    if first_leg + cfg.steps_per_token < x.task.steps {
        assert_eq!(out[0][..=first_leg], out[1][..=first_leg]);
        assert_eq!(out[0][..=first_leg], out[2][..=first_leg]);
    }
    assert_ne!(out[1], out[2]);
    assert_eq!(out, m.generate_legwise(maze, &x.task, &many, 9, &dev()));
}

#[test]
fn arrival_errors_by_hand() {
    use stl_learn::generator::{GenSubTask, GenSubTaskKind};
    use stl_maze::{Cell, CellRect};
    let maze = Maze::from_text(".....", 10.0).unwrap();
    let at = |c: usize| maze.centre_of(Cell::new(0, c));
    let reach = |c: usize, time: usize| GenSubTask {
        kind: GenSubTaskKind::Reach,
        rect: CellRect::single(Cell::new(0, c)),
        target: at(c),
        window: (0, 20),
        time,
    };
    // Scheduled: cell 2 at step 2, cell 4 at step 4, cell 0 at step 6 (never reached).
    let task = GenTask {
        start: at(0),
        subtasks: vec![reach(2, 2), reach(4, 4), reach(0, 6)],
        steps: 8,
    };
    // One cell per step up to cell 3, a wait, cell 4 at step 5 (one late); cell 2 early.
    let points: Vec<[f64; 2]> = [0, 1, 2, 3, 3, 4, 4, 4, 4].iter().map(|&c| at(c)).collect();
    let mut task_late = task.clone();
    task_late.subtasks[0].time = 3;
    assert_eq!(
        stl_learn::arrival_errors(&maze, &task, &points),
        vec![(2, Some(0)), (4, Some(1)), (6, None)]
    );
    assert_eq!(
        stl_learn::arrival_errors(&maze, &task_late, &points)[0],
        (3, Some(-1))
    );
    // Inside cell 4 from step 5 on: scheduled at step 7 it is on time (its first entry, two
    // steps before, does not make it early), and the leg after it is looked for from step 7.
    let mut task_inside = task.clone();
    task_inside.subtasks[1].time = 7;
    task_inside.subtasks[2] = reach(3, 8);
    assert_eq!(
        stl_learn::arrival_errors(&maze, &task_inside, &points),
        vec![(2, Some(0)), (7, Some(0)), (8, None)]
    );
    // Scored: errors 0 and 1 on the reached legs; the leg never reached counts as arriving
    // after the last step (9 points - step 6 = 3). Nearest-rank quantiles of [0, 1, 3]:
    // median 1, p90 3; of the reached legs alone [0, 1]: median 0, p90 1.
    let sample = stl_learn::generator::train::GenSample {
        map: 0,
        task: task.clone(),
        truth: points.clone(),
    };
    let m = stl_learn::generator::train::score(
        std::slice::from_ref(&maze),
        &[sample],
        std::slice::from_ref(&points),
    );
    assert_eq!((m.arrival_legs, m.arrival_never), (3, 1));
    assert_eq!((m.arrival_median, m.arrival_p90), (1.0, 3.0));
    assert_eq!(
        (m.arrival_reached_median, m.arrival_reached_p90),
        (0.0, 1.0)
    );
}

#[test]
fn the_demonstrations_score_zero_arrival_error() {
    // A hindsight task's step is a moment its demonstration was inside the cell, so the
    // demonstration is on time on every leg (by first entry it would score several steps early).
    let d = data();
    let s = samples(&d, 40, 3);
    let truths: Vec<Vec<[f64; 2]>> = s.iter().map(|x| x.truth.clone()).collect();
    let m = stl_learn::generator::train::score(&d.maps, &s, &truths);
    assert!(m.arrival_legs >= 40, "{}", m.arrival_legs);
    assert_eq!(m.arrival_never, 0);
    assert_eq!((m.arrival_median, m.arrival_p90), (0.0, 0.0));
    assert_eq!(m.valid, 1.0);
    for x in &s {
        assert!(
            stl_learn::arrival_errors(&d.maps[x.map], &x.task, &x.truth)
                .iter()
                .all(|(_, e)| *e == Some(0))
        );
    }
}

#[test]
fn shielded_rollouts_never_cross_a_wall_and_free_ones_are_unchanged() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    // An untrained model wanders: its raw rollouts run into walls, the shielded ones never.
    let m = model(&cfg, 11);
    let s = samples(&d, 12, 23);
    let items = items_of(&d, &s);
    let noise = vec![0.3; items.len()];
    let raw = m.generate(&items, &noise, 4, &dev());
    let shielded = m.generate_shielded(&items, &noise, 4, &dev());
    let crossing =
        |maze: &Maze, pts: &[[f64; 2]]| pts.windows(2).any(|w| !maze.segment_free(w[0], w[1]));
    assert!(
        items
            .iter()
            .zip(&raw)
            .any(|((maze, _), pts)| crossing(maze, pts)),
        "the unshielded rollouts should hit a wall somewhere"
    );
    for ((maze, task), pts) in items.iter().zip(&shielded) {
        assert_eq!(pts.len(), task.steps + 1);
        assert_eq!(pts[0], task.start);
        assert!(!crossing(maze, pts));
    }
    // Leg by leg too: every candidate of the shielded leg-wise rollouts stays off the walls.
    let legwise = stl_learn::LegwiseOptions {
        candidates: 3,
        noise: 0.3,
        retries: 1,
        shield: true,
        stop: Default::default(),
    };
    for (maze, task) in &items {
        for pts in m.generate_legwise(maze, task, &legwise, 4, &dev()) {
            assert_eq!(pts.len(), task.steps + 1);
            assert!(!crossing(maze, &pts));
        }
    }
    // A rollout that stays free is left as it was: on an open map the two agree.
    let open = Maze::from_text(&vec![".".repeat(9); 9].join("\n"), 12.0).unwrap();
    let task = GenTask {
        start: open.centre_of(stl_maze::Cell::new(4, 4)),
        subtasks: Vec::new(),
        steps: 6,
    };
    let few = [(&open, &task)];
    let a = m.generate(&few, &[0.0], 1, &dev());
    let b = m.generate_shielded(&few, &[0.0], 1, &dev());
    if a[0].windows(2).all(|w| open.segment_free(w[0], w[1])) {
        assert_eq!(a, b);
    }
}

/// A sample of two legs, the first a reach more than three tokens of `k` steps before the
/// second: a chained rollout restarts between them.
fn two_legs_apart(s: &[stl_learn::GenSample], k: usize) -> &stl_learn::GenSample {
    s.iter()
        .find(|x| {
            let legs = x.task.legs();
            legs.len() == 2
                && legs[0].kind == stl_learn::generator::GenSubTaskKind::Reach
                && legs[0].time + 3 * k < legs[1].time
        })
        .expect("two legs")
}

/// Where a chained rollout of `task` ends its first piece, `k` steps a token: a token after the
/// first leg's scheduled step, within its window, on a token boundary.
fn first_piece_end(task: &stl_learn::GenTask, k: usize) -> usize {
    let leg = task.legs()[0];
    (leg.time + k).min(leg.window.1).div_ceil(k) * k
}

#[test]
fn chained_generation_restarts_at_each_leg_and_with_one_leg_is_the_plain_rollout() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 5);
    let k = cfg.steps_per_token;
    let s = samples(&d, 30, 8);
    let noise = [0.0, 0.1, 0.1];
    let one = s
        .iter()
        .find(|x| x.task.legs().len() == 1)
        .expect("one leg");
    let maze = &d.maps[one.map];
    let copies = vec![(maze, &one.task); noise.len()];
    assert_eq!(
        m.generate_chained(maze, &one.task, &noise, 3, false, &dev()),
        m.generate(&copies, &noise, 3, &dev())
    );
    // With two legs far enough apart, the first leg is the plain rollout's and the rest differs
    // (a fresh context sees only what is left); every row keeps its length and start.
    let two = two_legs_apart(&s, k);
    let maze = &d.maps[two.map];
    let copies = vec![(maze, &two.task); noise.len()];
    let chained = m.generate_chained(maze, &two.task, &noise, 3, false, &dev());
    let plain = m.generate(&copies, &noise, 3, &dev());
    let first_end = first_piece_end(&two.task, k);
    assert_eq!(chained[0][..=first_end], plain[0][..=first_end]);
    assert_ne!(chained[0], plain[0]);
    for row in &chained {
        assert_eq!((row.len(), row[0]), (two.task.steps + 1, two.task.start));
    }
    assert_eq!(
        chained,
        m.generate_chained(maze, &two.task, &noise, 3, false, &dev())
    );
}

#[test]
fn a_chained_rollout_with_an_overrun_goes_on_past_a_late_piece_and_no_further_than_its_cap() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 5);
    let k = cfg.steps_per_token;
    let s = samples(&d, 30, 8);
    let two = two_legs_apart(&s, k);
    let maze = &d.maps[two.map];
    let noise = [0.0, 0.1, 0.1];
    let with = |shield: bool, overrun: f64| {
        let options = stl_learn::RolloutOptions {
            shield,
            overrun,
            ..Default::default()
        };
        m.generate_chained_with(maze, &two.task, &noise, 3, &options, &dev())
    };
    // No overrun: the chained rollout, point for point, shielded or not.
    for shield in [false, true] {
        assert_eq!(
            with(shield, 0.0),
            m.generate_chained(maze, &two.task, &noise, 3, shield, &dev())
        );
    }
    // With one, the first piece is the same up to its scheduled end; a row is at most the
    // overrun longer (whole tokens), and the untrained model, late, goes on.
    let on_time = m.generate_chained(maze, &two.task, &noise, 3, true, &dev());
    let over = with(true, 1.0);
    let first_end = first_piece_end(&two.task, k);
    // The task's steps, the budget (all of them again) in whole tokens, and less than a token
    // where the last piece does not end on a token boundary.
    let steps = two.task.steps;
    let cap = steps + steps.div_ceil(k) * k + k - 1;
    for (row, cut) in over.iter().zip(&on_time) {
        assert_eq!(row[..=first_end], cut[..=first_end]);
        assert_eq!(row[0], two.task.start);
        assert!(row.len() <= cap + 1, "{} > {}", row.len(), cap + 1);
    }
    assert!(over.iter().any(|row| row.len() > two.task.steps + 1));
    assert_eq!(over, with(true, 1.0));
    // The mean row does not depend on the others: alone it is the same, and where it met
    // every leg on time without the overrun it is that rollout.
    let options = stl_learn::RolloutOptions {
        shield: true,
        overrun: 1.0,
        ..Default::default()
    };
    let alone = m.generate_chained_with(maze, &two.task, &[0.0], 3, &options, &dev());
    assert_eq!(alone[0], over[0]);
    // With its deadline passed a rollout generates nothing: whole, chained or leg-wise.
    let passed = stl_learn::Stop {
        deadline: Some(std::time::Instant::now()),
        ..Default::default()
    };
    let late = stl_learn::RolloutOptions {
        stop: passed.clone(),
        ..options.clone()
    };
    assert!(
        m.generate_chained_with(maze, &two.task, &[0.0], 3, &late, &dev())
            .is_empty()
    );
    assert!(
        m.generate_with(&[(maze, &two.task)], &[0.0], 3, &late, &dev())
            .is_empty()
    );
    let legwise = stl_learn::LegwiseOptions {
        stop: passed,
        ..Default::default()
    };
    assert!(
        m.generate_legwise(maze, &two.task, &legwise, 3, &dev())
            .is_empty()
    );
    // So with its tokens spent; an allowance the rollout fits in changes nothing, and counts
    // what it fed: the context pass of the one row's context, then one token per step.
    let allowance = |limit| stl_learn::RolloutOptions {
        stop: stl_learn::Stop {
            tokens: Some(stl_learn::TokenAllowance::new(limit)),
            ..Default::default()
        },
        ..options.clone()
    };
    let roomy = allowance(1_000_000);
    assert_eq!(
        m.generate_chained_with(maze, &two.task, &[0.0], 3, &roomy, &dev()),
        alone
    );
    let fed = roomy.stop.tokens.as_ref().unwrap().spent();
    assert!(fed > (alone[0].len() as u64 - 1) / 4, "{fed}");
    assert!(
        m.generate_chained_with(maze, &two.task, &[0.0], 3, &allowance(fed - 1), &dev())
            .is_empty()
    );
    assert_eq!(
        m.generate_chained_with(maze, &two.task, &[0.0], 3, &allowance(fed), &dev()),
        alone
    );
    let legs = two.task.legs();
    let entered = |t: usize, leg: usize| {
        maze.cell_of(on_time[0][t])
            .is_some_and(|c| legs[leg].rect.contains(c))
    };
    let first = (0..=first_end).find(|&t| entered(t, 0));
    let second = (first_end..=two.task.steps).find(|&t| entered(t, 1));
    if first.is_some() && second.is_some() {
        assert_eq!(over[0], on_time[0]);
    } else {
        assert!(over[0].len() >= on_time[0].len());
    }
}

#[test]
fn the_plain_context_pass_and_step_match_burns_cached_ones() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 8);
    // Three tasks on maps of different sizes and sub-task counts: the context has padding,
    // which both steps must ignore.
    let mut s = samples(&d, 40, 29);
    let mut sizes = Vec::new();
    s.retain(|x| {
        let key = (d.maps[x.map].cols(), x.task.subtasks.len());
        let fresh = !sizes.contains(&key);
        sizes.push(key);
        fresh
    });
    s.truncate(3);
    let items = items_of(&d, &s);
    let ctx = context_batch(&items, &cfg, &dev());
    assert!(ctx.pad.iter().any(|&p| p), "the batch should have padding");
    let g = 6;
    let (f, p) = teacher_features(&d, &s, &cfg, g);
    let (fw, dm) = (cfg.widths().traj, cfg.d_model);
    let mut reference = m.net.prefill(&ctx);
    let weights = m.net.decode_weights();
    let mut plain = weights.prefill(&ctx);
    assert_eq!((plain.rows(), plain.len()), (3, ctx.len()));
    let mut largest = 0.0f32;
    for h in 0..g {
        let (mut fh, mut ph) = (Vec::new(), Vec::new());
        for r in 0..3 {
            fh.extend_from_slice(&f[(r * g + h) * fw..(r * g + h + 1) * fw]);
            ph.extend_from_slice(&p[(r * g + h) * dm..(r * g + h + 1) * dm]);
        }
        let (tf, tp) = traj_tensors(fh.clone(), ph.clone(), 3, 1, &cfg, &dev());
        let want = values(m.net.step(&mut reference, tf, tp));
        let got = weights.step(&mut plain, &fh, &ph);
        assert_eq!(want.len(), got.len());
        assert_eq!(want.len(), 3 * 2 * cfg.steps_per_token);
        for (a, b) in want.iter().zip(&got) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + a.abs()),
                "token {h}: {a} vs {b}"
            );
            largest = largest.max(a.abs());
        }
    }
    assert!(largest > 1e-2, "outputs too small to compare: {largest}");
    assert_eq!(plain.len(), ctx.len() + g);
    // Keeping a row copies its cache to every row: the next step then gives every row the
    // kept row's output for the same token.
    plain.keep_row(1);
    let (fh, ph): (Vec<f32>, Vec<f32>) = (
        f[(g - 1) * fw..g * fw].repeat(3),
        p[(g - 1) * dm..g * dm].repeat(3),
    );
    let out = weights.step(&mut plain, &fh, &ph);
    let k2 = 2 * cfg.steps_per_token;
    assert_eq!(out[..k2], out[k2..2 * k2]);
    assert_eq!(out[..k2], out[2 * k2..]);
}

#[test]
fn a_context_fed_once_and_repeated_steps_as_a_batch_of_its_copies_bit_for_bit() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 9);
    let s = samples(&d, 1, 31);
    let item = (&d.maps[s[0].map], &s[0].task);
    let weights = m.net.decode_weights();
    // Three rows: one context pass repeated (the rows share its keys and values), or the
    // pass over three copies (each row its own).
    let mut shared = weights.prefill(&context_batch(&[item], &cfg, &dev()));
    shared.repeat_row(3);
    let mut copies = weights.prefill(&context_batch(&[item; 3], &cfg, &dev()));
    assert_eq!((shared.rows(), shared.len()), (copies.rows(), copies.len()));
    let (fw, dm) = (cfg.widths().traj, cfg.d_model);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut draw = |rows: usize, width: usize| -> Vec<f32> {
        (0..rows * width)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect()
    };
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut rows = 3;
    for token in 0..7 {
        // The rows' own tokens differ; rows leave the batch and one is kept for all.
        if token == 3 {
            shared.retain_rows(&[true, false, true]);
            copies.retain_rows(&[true, false, true]);
            rows = 2;
        }
        if token == 5 {
            shared.keep_row(1);
            copies.keep_row(1);
        }
        let (f, p) = (draw(rows, fw), draw(rows, dm));
        let (a, b) = (
            weights.step(&mut shared, &f, &p),
            weights.step(&mut copies, &f, &p),
        );
        assert_eq!(bits(&a), bits(&b), "token {token}");
    }
    // Repeating a cache that has its own tokens keeps them: the rows go on as that row.
    shared.repeat_row(2);
    copies.keep_row(0);
    let (f, p) = (draw(1, fw).repeat(2), draw(1, dm).repeat(2));
    let (a, b) = (
        weights.step(&mut shared, &f, &p),
        weights.step(&mut copies, &f, &p),
    );
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn the_generation_steps_erf_is_within_5e_7_of_the_correctly_rounded_one() {
    use stl_learn::generator::decode::erf;
    let mut worst = 0.0f32;
    for i in -80_000..=80_000 {
        let x = i as f32 * 1e-4;
        worst = worst.max((erf(x) - libm::erff(x)).abs());
    }
    assert!(worst < 5e-7, "{worst}");
    assert_eq!(erf(0.0), 0.0);
    assert_eq!((erf(10.0), erf(-10.0)), (1.0, -1.0));
    assert!(erf(-0.5) < 0.0 && (erf(-0.5) + erf(0.5)).abs() < 1e-7);
}

#[test]
fn the_generation_steps_exp_is_within_3e_7_relative_of_the_libraries() {
    use stl_learn::generator::decode::exp;
    let mut worst = 0.0f32;
    for i in 0..=870_000 {
        let x = -(i as f32) * 1e-4;
        let want = x.exp();
        worst = worst.max((exp(x) - want).abs() / want);
    }
    assert!(worst < 3e-7, "{worst}");
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(f32::NEG_INFINITY), 0.0);
    assert_eq!(exp(-200.0), 0.0);
}

#[test]
fn an_overrunning_rollout_goes_on_only_for_legs_not_yet_entered() {
    let _serial = serial();
    let d = data();
    let cfg = small();
    let m = model(&cfg, 5);
    let k = cfg.steps_per_token;
    let s = samples(&d, 30, 8);
    let noise = [0.0, 0.1];
    let x = s
        .iter()
        .find(|x| !x.task.legs().is_empty())
        .expect("a task with a leg");
    let maze = &d.maps[x.map];
    let copies = vec![(maze, &x.task); noise.len()];
    let shielded = m.generate_shielded(&copies, &noise, 3, &dev());
    let with = |shield: bool, overrun: f64| {
        let options = stl_learn::RolloutOptions {
            shield,
            overrun,
            ..Default::default()
        };
        m.generate_with(&copies, &noise, 3, &options, &dev())
    };
    // No overrun: the plain and shielded rollouts, point for point.
    assert_eq!(with(true, 0.0), shielded);
    assert_eq!(with(false, 0.0), m.generate(&copies, &noise, 3, &dev()));
    // With one, each row starts as the rollout cut at the task's steps, and is longer only
    // if that rollout had not entered every leg by then, by at most the overrun.
    let cap = (2 * x.task.steps).div_ceil(k) * k;
    let over = with(true, 1.0);
    for (row, cut) in over.iter().zip(&shielded) {
        assert_eq!(row[..cut.len()], cut[..]);
        assert!(row.len() <= cap + 1, "{} > {}", row.len(), cap + 1);
        if x.task.met_by(maze, cut) {
            assert_eq!(row.len(), cut.len());
        }
    }
    // The untrained model does not get to its legs in time here: the rows went on.
    assert!(over.iter().any(|row| row.len() > x.task.steps + 1));
    // Mean rollouts (no noise) do not depend on the rest of the batch, also as rows that
    // need no more steps leave it: two different tasks in one batch, each as it is alone.
    let y = s
        .iter()
        .find(|y| !y.task.legs().is_empty() && y.task != x.task)
        .expect("a second task");
    let options = stl_learn::RolloutOptions {
        shield: true,
        overrun: 1.0,
        ..Default::default()
    };
    let pair = [(maze, &x.task), (&d.maps[y.map], &y.task)];
    let both = m.generate_with(&pair, &[0.0, 0.0], 3, &options, &dev());
    for (i, item) in pair.iter().enumerate() {
        let alone = m.generate_with(std::slice::from_ref(item), &[0.0], 3, &options, &dev());
        assert_eq!(both[i], alone[0], "row {i}");
    }
    assert_ne!(both[0].len(), both[1].len());
    // A task whose one leg holds the start is entered at step 0: nothing to overrun.
    let mut here = x.task.clone();
    here.subtasks.retain(|s| s.kind.has_target());
    here.subtasks.truncate(1);
    let start_cell = maze.cell_of(here.start).unwrap();
    here.subtasks[0].rect = stl_maze::CellRect::single(start_cell);
    here.subtasks[0].target = maze.centre_of(start_cell);
    let copies = vec![(maze, &here); noise.len()];
    let options = stl_learn::RolloutOptions {
        shield: true,
        overrun: 1.0,
        ..Default::default()
    };
    assert_eq!(
        m.generate_with(&copies, &noise, 3, &options, &dev()),
        m.generate_shielded(&copies, &noise, 3, &dev())
    );
}
