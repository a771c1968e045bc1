//! The time predictor: shapes, sampling, losses, a training step, records.

use burn::prelude::*;
use stl_dynamics::{DatasetConfig, generate_dataset};
use stl_learn::time::loss::{l1, pinball, triangle, trl};
use stl_learn::{
    LearnError, MapQueries, ModelCard, TimeBatch, TimePredictorConfig, TrainConfig, device,
    load_time_model, sample_at, save_time_model, train_time_predictor,
};
use stl_maze::{MapPreset, Maze, perfect_maze};

fn devices() -> Vec<Device> {
    let mut v = vec![device("flex").unwrap()];
    if let Ok(d) = device("ndarray") {
        v.push(d);
    }
    v
}

fn values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// Seeded runs share burn's process-wide RNG: every test here holds this lock (those that seed
/// it or train, and those that draw from it unseeded beside them), so that a seeded test's
/// draws are its own whatever the thread scheduling.
fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn shapes_for_several_map_sizes_and_non_negative_output() {
    let _serial = serial();
    let cfg = TimePredictorConfig::default();
    for dev in devices() {
        dev.seed(1);
        let net = cfg.init(&dev);
        for (rows, cols) in [(5, 5), (9, 9), (7, 13), (21, 21)] {
            let m = perfect_maze(rows, cols, 12.0, 0.2, 3).unwrap();
            let pairs: Vec<_> = (0..5)
                .map(|k| ([18.0, 18.0], [18.0 + 6.0 * k as f64, 18.0]))
                .collect();
            let out = net.forward(
                &TimeBatch::new(
                    &[MapQueries {
                        maze: &m,
                        pairs: &pairs,
                    }],
                    &cfg,
                    &dev,
                ),
                &cfg,
            );
            assert_eq!(out.dims(), [5, cfg.outputs()]);
            assert!(values(out).iter().all(|v| *v >= 0.0 && v.is_finite()));
        }
        // Two maps of different sizes in one batch.
        let (a, b) = (
            MapPreset::U5.generate(1).unwrap(),
            MapPreset::L9.generate(2).unwrap(),
        );
        let pairs = [([18.0, 18.0], [30.0, 18.0]); 3];
        let batch = TimeBatch::new(
            &[
                MapQueries {
                    maze: &a,
                    pairs: &pairs,
                },
                MapQueries {
                    maze: &b,
                    pairs: &pairs,
                },
            ],
            &cfg,
            &dev,
        );
        assert_eq!(batch.maps.dims(), [2, 2, 9, 9]);
        assert_eq!(net.forward(&batch, &cfg).dims(), [6, cfg.outputs()]);
    }
}

#[test]
fn bilinear_sampling_at_centres_and_midpoints() {
    let _serial = serial();
    for dev in devices() {
        // A 1-channel 2x3 map with values v(row, col) = 10 row + col.
        let data: Vec<f32> = vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
        let f = Tensor::<4>::from_data(TensorData::new(data, [1, 1, 2, 3]), &dev);
        let pts = [[0.5, 0.5], [2.5, 1.5], [1.0, 0.5], [1.5, 1.0], [2.0, 1.0]];
        let grid: Vec<f32> = pts
            .iter()
            .flat_map(|p| stl_learn::time::model::normalised(*p, 3, 2))
            .collect();
        let g = Tensor::<4>::from_data(TensorData::new(grid, [1, pts.len(), 1, 2]), &dev);
        let v = values(sample_at(f, g));
        let expect = [0.0, 12.0, 0.5, 6.0, 6.5];
        for (a, b) in v.iter().zip(expect) {
            assert!((a - b).abs() < 1e-5, "{v:?} vs {expect:?}");
        }
    }
}

#[test]
fn trl_loss_by_hand() {
    let _serial = serial();
    let dev = device("flex").unwrap();
    let p = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v.clone(), [v.len(), 1]), &dev);
    // Targets 1 < 3; predictions 2 and 2.5: the pair (i=1, j=0) has s = +1, diff 0.5:
    // hinge max(0, 1 - 0.5) = 0.5; (i=0, j=1): s = -1, diff -0.5: the same 0.5. Mean 0.5.
    let v = values(trl(p(vec![2.0, 2.5]), &[1.0, 3.0], 1.0).reshape([1, 1]));
    assert!((v[0] - 0.5).abs() < 1e-6, "{v:?}");
    // Right order by more than the margin: zero.
    let v = values(trl(p(vec![1.0, 5.0]), &[1.0, 3.0], 1.0).reshape([1, 1]));
    assert_eq!(v[0], 0.0);
    // Equal targets do not count; wrong order by 2 with margin 1: hinge 3.
    let v = values(trl(p(vec![4.0, 2.0, 9.0]), &[1.0, 3.0, 1.0], 1.0).reshape([1, 1]));
    // Pairs with different targets: (0,1), (1,0), (1,2), (2,1).
    // (0,1): s=-1, diff 2 -> 1 + 2 = 3; (1,2): s=+1, diff -7 -> 8. Mean (3+3+8+8)/4 = 5.5.
    assert!((v[0] - 5.5).abs() < 1e-5, "{v:?}");
    let v = values(l1(p(vec![1.0, 4.0]), p(vec![2.0, 2.0])).reshape([1, 1]));
    assert!((v[0] - 1.5).abs() < 1e-6);
    let v =
        values(triangle(p(vec![1.0, 1.0]), p(vec![1.0, 1.0]), p(vec![3.0, 1.0])).reshape([1, 1]));
    assert!((v[0] - 0.5).abs() < 1e-6);
}

#[test]
fn one_step_on_a_tiny_batch_lowers_the_loss_and_moves_the_encoder() {
    let _serial = serial();
    use burn::optim::{AdamConfig, GradientsParams};
    // The paper's single output with L1 + lambda TRL.
    let cfg = TimePredictorConfig {
        quantiles: Vec::new(),
        ..TimePredictorConfig::default()
    };
    for dev in devices() {
        let ad = dev.clone().autodiff();
        ad.seed(3);
        let mut net = cfg.init(&ad);
        let m = perfect_maze(7, 7, 12.0, 0.3, 5).unwrap();
        let pairs = [
            ([18.0, 18.0], [66.0, 66.0]),
            ([18.0, 18.0], [30.0, 18.0]),
            ([42.0, 42.0], [18.0, 66.0]),
        ];
        let batch = TimeBatch::new(
            &[MapQueries {
                maze: &m,
                pairs: &pairs,
            }],
            &cfg,
            &ad,
        );
        let target = Tensor::<2>::from_data(TensorData::new(vec![40.0f32, 6.0, 25.0], [3, 1]), &ad);
        let loss_of = |net: &stl_learn::TimePredictor| {
            let p = net.forward(&batch, &cfg);
            l1(p.clone(), target.clone()) + trl(p, &[40.0, 6.0, 25.0], 1.0) * 0.5
        };
        let before = loss_of(&net);
        let v0: f32 = before.clone().into_data().try_to_vec::<f32>().unwrap()[0];
        let w0 = net.encoder_weights();
        let grads = GradientsParams::from_grads(before.backward(), &net);
        let mut optim = AdamConfig::new().init();
        net = optim.step(1e-2, net, grads);
        let v1: f32 = loss_of(&net).into_data().try_to_vec::<f32>().unwrap()[0];
        assert!(v1 < v0, "loss {v0} -> {v1}");
        let w1 = net.encoder_weights();
        assert_eq!(w0.len(), w1.len());
        assert!(
            w0.iter().zip(&w1).any(|(a, b)| a != b),
            "the encoder did not move"
        );
    }
}

fn tiny_data() -> stl_dynamics::Dataset {
    generate_dataset(
        &DatasetConfig {
            sizes: vec![5, 7],
            maps: 6,
            trajectories_per_map: 3,
            seed: 4,
            ..DatasetConfig::default()
        },
        |_, _| {},
    )
    .unwrap()
}

#[test]
fn a_few_training_steps_lower_the_loss() {
    let _serial = serial();
    let data = tiny_data();
    for dev in devices() {
        let cfg = TrainConfig {
            max_steps: 30,
            eval_every: 30,
            maps_per_batch: 4,
            queries_per_map: 6,
            learning_rate: 5e-3,
            patience: 10,
            ..TrainConfig::default()
        };
        let (_, report) = train_time_predictor(&data, &cfg, &dev, &mut |_| {}).unwrap();
        assert_eq!(report.steps, 30);
        // The first minibatch losses are recorded only at validation; compare the trained
        // model's validation error with an untrained one.
        let untrained = TrainConfig {
            max_steps: 1,
            eval_every: 1,
            ..cfg.clone()
        };
        let (_, r0) = train_time_predictor(&data, &untrained, &dev, &mut |_| {}).unwrap();
        assert!(
            report.validation.mae < r0.validation.mae,
            "{} !< {}",
            report.validation.mae,
            r0.validation.mae
        );
    }
}

#[test]
fn record_round_trip_and_typed_errors() {
    let _serial = serial();
    let data = tiny_data();
    let dev = device("flex").unwrap();
    let cfg = TrainConfig {
        max_steps: 3,
        eval_every: 3,
        ..TrainConfig::default()
    };
    let (model, report) = train_time_predictor(&data, &cfg, &dev, &mut |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("stl-learn-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("tp");
    let card = ModelCard {
        kind: "time_predictor".into(),
        config: model.config.clone(),
        training: Some(cfg.clone()),
        report: Some(report),
        command: None,
    };
    save_time_model(&model, &card, &stem).unwrap();
    let (back, back_card) = load_time_model(&stem, Some(&model.config), &dev).unwrap();
    assert_eq!(
        (&back_card.config, &back_card.training),
        (&card.config, &card.training)
    );
    let m = Maze::from_text(".....\n.###.\n.....", 12.0).unwrap();
    let pairs = [([6.0, 6.0], [54.0, 30.0]), ([6.0, 6.0], [18.0, 6.0])];
    assert_eq!(
        model.predict(&m, &pairs, &dev),
        back.predict(&m, &pairs, &dev)
    );

    let other = TimePredictorConfig {
        hidden: 32,
        ..model.config.clone()
    };
    assert!(matches!(
        load_time_model(&stem, Some(&other), &dev),
        Err(LearnError::ConfigMismatch { .. })
    ));
    // A card that claims other sizes than the weights have.
    let liar = dir.join("liar");
    std::fs::copy(stem.with_extension("bpk"), liar.with_extension("bpk")).unwrap();
    let mut lie = card.clone();
    lie.config = other;
    std::fs::write(
        liar.with_extension("json"),
        serde_json::to_string(&lie).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        load_time_model(&liar, None, &dev),
        Err(LearnError::Record { .. })
    ));
    // Corrupt weights.
    let bad = dir.join("bad");
    std::fs::write(bad.with_extension("bpk"), b"BURN but not really").unwrap();
    std::fs::write(
        bad.with_extension("json"),
        serde_json::to_string(&card).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        load_time_model(&bad, None, &dev),
        Err(LearnError::Record { .. })
    ));
    assert!(matches!(
        load_time_model(&dir.join("missing"), None, &dev),
        Err(LearnError::Record { .. })
    ));
    assert!(matches!(device("tpu"), Err(LearnError::Device(..))));
}

#[test]
fn a_card_that_is_not_json_or_a_missing_record_is_a_typed_error() {
    let _serial = serial();
    let dir = std::env::temp_dir().join(format!("stlz-badcard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stem = dir.join("m");
    std::fs::write(dir.join("m.json"), "{ this is not json").unwrap();
    std::fs::write(dir.join("m.bpk"), b"weights").unwrap();
    let dev = device("flex").unwrap();
    let Err(e) = load_time_model(&stem, None, &dev) else {
        panic!("a card that is not JSON loaded");
    };
    let text = e.to_string();
    assert!(matches!(e, LearnError::Record { .. }), "{e:?}");
    assert!(
        text.contains("bad model card") && text.contains("m"),
        "{text}"
    );
    let Err(e) = load_time_model(&dir.join("absent"), None, &dev) else {
        panic!("a missing record loaded");
    };
    assert!(e.to_string().contains("absent"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn metrics_by_hand_with_coverage() {
    let _serial = serial();
    let sample = |map: u32, steps: u32| stl_dynamics::TimeSample {
        map,
        start: [0.0, 0.0],
        goal: [1.0, 1.0],
        steps,
        min_steps: steps,
    };
    let samples = [sample(0, 10), sample(0, 20), sample(1, 30), sample(1, 40)];
    let pred = [15.0, 20.0, 25.0, 35.0];
    let m = stl_learn::metrics(&samples, &pred);
    // |e| = 5, 0, 5, 5; relative 0.5, 0, 1/6, 1/8; covered 10 <= 15 and 20 <= 20: 2 of 4.
    assert_eq!(m.samples, 4);
    assert!((m.mae - 3.75).abs() < 1e-12);
    assert!((m.relative_error - (0.5 + 1.0 / 6.0 + 0.125) / 4.0).abs() < 1e-12);
    assert_eq!(m.coverage, 0.5);
    // Pairs within a map: (10, 20) ordered 15 < 20, (30, 40) ordered 25 < 35: both right.
    assert_eq!(m.order_accuracy, 1.0);
}

#[test]
fn quantile_outputs_never_cross_and_no_quantiles_is_the_single_output() {
    let _serial = serial();
    let m = perfect_maze(9, 9, 12.0, 0.2, 5).unwrap();
    let pairs: Vec<_> = (0..12)
        .map(|k| ([18.0, 18.0], [6.0 + 9.0 * k as f64, 90.0]))
        .collect();
    let levels = vec![0.05, 0.1, 0.5, 0.9];
    for dev in devices() {
        for seed in 0..4 {
            dev.seed(seed);
            let cfg = TimePredictorConfig {
                quantiles: levels.clone(),
                ..TimePredictorConfig::default()
            };
            let out = cfg.init(&dev).forward(
                &TimeBatch::new(
                    &[MapQueries {
                        maze: &m,
                        pairs: &pairs,
                    }],
                    &cfg,
                    &dev,
                ),
                &cfg,
            );
            assert_eq!(out.dims(), [12, 4]);
            for row in values(out).chunks(4) {
                assert!(row.windows(2).all(|w| w[0] <= w[1]), "seed {seed}: {row:?}");
            }
        }
        let single = TimePredictorConfig {
            quantiles: Vec::new(),
            ..TimePredictorConfig::default()
        };
        let out = single.init(&dev).forward(
            &TimeBatch::new(
                &[MapQueries {
                    maze: &m,
                    pairs: &pairs,
                }],
                &single,
                &dev,
            ),
            &single,
        );
        assert_eq!(out.dims(), [12, 1]);
    }
    // The typical output is the level nearest the median; without levels, the only one.
    let cfg = TimePredictorConfig {
        quantiles: levels,
        ..TimePredictorConfig::default()
    };
    assert_eq!((cfg.outputs(), cfg.typical_output()), (4, 2));
    let single = TimePredictorConfig {
        quantiles: Vec::new(),
        ..cfg
    };
    assert_eq!((single.outputs(), single.typical_output()), (1, 0));
}

#[test]
fn pinball_loss_by_hand() {
    let _serial = serial();
    let dev = device("flex").unwrap();
    let t = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [2, 1]), &dev);
    let scalar = |x: Tensor<1>| x.into_data().try_to_vec::<f32>().unwrap()[0];
    // Residuals t - p = 2 and -1: at q = 0.1, (0.1 * 2 + 0.9 * 1) / 2 = 0.55.
    let q10 = scalar(pinball(t(vec![2.0, 5.0]), t(vec![4.0, 4.0]), 0.1));
    assert!((q10 - 0.55).abs() < 1e-6, "{q10}");
    // At q = 0.5 it is half the L1 loss: (2 + 1) / 2 / 2 = 0.75.
    let q50 = scalar(pinball(t(vec![2.0, 5.0]), t(vec![4.0, 4.0]), 0.5));
    let half_l1 = 0.5 * scalar(l1(t(vec![2.0, 5.0]), t(vec![4.0, 4.0])));
    assert!((q50 - 0.75).abs() < 1e-6 && (q50 - half_l1).abs() < 1e-6);
}

#[test]
fn quantile_coverage_by_hand() {
    let _serial = serial();
    let sample = |steps: u32| stl_dynamics::TimeSample {
        map: 0,
        start: [0.0, 0.0],
        goal: [1.0, 1.0],
        steps,
        min_steps: steps,
    };
    let samples = [sample(10), sample(20), sample(30), sample(40)];
    let rows = vec![
        vec![8.0, 12.0],
        vec![15.0, 25.0],
        vec![30.0, 31.0],
        vec![20.0, 45.0],
    ];
    let c = stl_learn::quantile_coverage(&samples, &rows, &[0.1, 0.5]);
    // q = 0.1 covers only 30 <= 30; q = 0.5 covers 10, 20, 30 and 40 <= 45: all four.
    assert_eq!((c[0].level, c[0].coverage), (0.1, 0.25));
    assert_eq!((c[1].level, c[1].coverage), (0.5, 1.0));
    // Pinball at 0.1: residuals 2, 5, 0, 20 (all above): 0.1 * 27 / 4 = 0.675.
    assert!((c[0].pinball - 0.675).abs() < 1e-12, "{}", c[0].pinball);
    // At 0.5: residuals -2, -5, -1, -5: 0.5 * 13 / 4 = 1.625.
    assert!((c[1].pinball - 1.625).abs() < 1e-12, "{}", c[1].pinball);
}

#[test]
fn levels_that_do_not_increase_inside_zero_one_are_a_typed_error() {
    let _serial = serial();
    let data = tiny_data();
    let dev = device("flex").unwrap();
    for levels in [
        vec![0.5, 0.1],
        vec![0.1, 0.1],
        vec![0.0, 0.5],
        vec![0.5, 1.0],
    ] {
        let cfg = TrainConfig {
            model: TimePredictorConfig {
                quantiles: levels.clone(),
                ..TimePredictorConfig::default()
            },
            max_steps: 1,
            ..TrainConfig::default()
        };
        match train_time_predictor(&data, &cfg, &dev, &mut |_| {}) {
            Err(LearnError::Data(msg)) => assert!(msg.contains("quantile"), "{msg}"),
            other => panic!("{levels:?}: {:?}", other.map(|(_, r)| r)),
        }
    }
}

#[test]
fn a_card_from_before_quantiles_reads_as_the_papers_single_output() {
    let _serial = serial();
    let old = r#"{"version":1,"channels":16,"conv_layers":4,"hidden":64,"fourier":4,"output_scale":10.0}"#;
    let cfg: TimePredictorConfig = serde_json::from_str(old).unwrap();
    assert!(cfg.quantiles.is_empty() && !cfg.guidance);
    assert_eq!((cfg.outputs(), cfg.geometric_features()), (1, 20));
}

#[test]
fn the_guidance_features_are_the_bfs_path_and_the_map_size() {
    let _serial = serial();
    // The wall in row 1 makes (0,1) -> (2,1) a path of 4 cells, twice the Manhattan distance.
    let m = Maze::from_text(".....\n.###.\n.....", 12.0).unwrap();
    let c = |r, k| m.centre_of(stl_maze::Cell::new(r, k));
    let pairs = [(c(0, 1), c(2, 1)), (c(0, 0), c(0, 4))];
    let dev = device("flex").unwrap();
    let cfg = TimePredictorConfig::default();
    let g = cfg.geometric_features();
    let batch = TimeBatch::new(
        &[MapQueries {
            maze: &m,
            pairs: &pairs,
        }],
        &cfg,
        &dev,
    );
    let geo = values(batch.geometric);
    for (k, path) in [(0, 4.0), (1, 4.0)] {
        let row = &geo[k * g..(k + 1) * g];
        assert_eq!(&row[g - 3..], &[path / 10.0, 0.3, 0.5], "pair {k}");
    }
}

#[test]
fn calibration_shifts_by_size_and_keeps_quantiles_ordered() {
    let _serial = serial();
    let cfg = TimePredictorConfig {
        calibration: vec![[1.0, 0.0], [-5.0, 1.0]],
        ..TimePredictorConfig::default()
    };
    // On a 10-cell map: +1 and -5 + 1 = -4; the second would fall below the first, so it is
    // lifted to it; nothing goes below zero.
    let mut row = [2.0f32, 4.0];
    cfg.calibrated(&mut row, 10);
    assert_eq!(row, [3.0, 3.0]);
    let mut row = [0.5f32, 9.0];
    cfg.calibrated(&mut row, 30);
    assert_eq!(row, [1.5, 7.0]);
    let none = TimePredictorConfig::default();
    let mut row = [-1.0f32, 2.0];
    none.calibrated(&mut row, 9);
    assert_eq!(row, [0.0, 2.0]);
}

#[test]
fn calibration_is_fitted_per_quantile_and_moves_coverage_towards_its_level() {
    let _serial = serial();
    let data = tiny_data();
    let dev = device("flex").unwrap();
    let cfg = TrainConfig {
        model: TimePredictorConfig {
            output_scale: 40.0,
            ..TimePredictorConfig::default()
        },
        max_steps: 2,
        eval_every: 2,
        holdout: 1,
        ..TrainConfig::default()
    };
    // An untrained model with outputs four times too large is far off; calibrating on the same (held-out) samples brings each
    // quantile's coverage near its level there.
    dev.seed(5);
    let model = stl_learn::TimeModel {
        net: cfg.model.init(&dev),
        config: cfg.model.clone(),
    };
    let val: Vec<_> =
        stl_dynamics::hindsight_samples(&data, cfg.val_samples, cfg.max_gap, cfg.seed ^ 0x7a1);
    let before = stl_learn::model_metrics(&model, &data.maps, &val, &dev);
    assert!(
        before
            .quantiles
            .iter()
            .any(|q| (q.coverage - q.level).abs() > 0.2),
        "{before:?}"
    );
    let model = stl_learn::fit_calibration(model, &data, &cfg, &dev).unwrap();
    assert_eq!(model.config.calibration.len(), 2);
    let m = stl_learn::model_metrics(&model, &data.maps, &val, &dev);
    for q in &m.quantiles {
        assert!((q.coverage - q.level).abs() < 0.15, "{q:?}");
    }
    // A single-output model has nothing to calibrate.
    let single = TrainConfig {
        model: TimePredictorConfig {
            quantiles: Vec::new(),
            ..TimePredictorConfig::default()
        },
        ..cfg
    };
    let model = stl_learn::TimeModel {
        net: single.model.init(&dev),
        config: single.model.clone(),
    };
    let model = stl_learn::fit_calibration(model, &data, &single, &dev).unwrap();
    assert!(model.config.calibration.is_empty());
}
