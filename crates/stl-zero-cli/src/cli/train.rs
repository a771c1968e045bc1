//! `stl-zero train time-predictor|generator` and `stl-zero eval time-predictor|generator`.

use std::path::PathBuf;

use crate::error::CliError;
use clap::{Args, Subcommand};
use stl_dynamics::{Dataset, DynamicsKind, Vehicle, hindsight_samples, read_dataset};
use stl_learn::{
    GenTrainConfig, GeneratorCard, GeneratorConfig, ModelCard, TrainConfig, device,
    fit_calibration, load_generator, load_time_model, metrics, model_metrics, rollouts_with,
    save_generator, save_time_model, score, train_generator, train_time_predictor,
    validation_samples,
};
use stl_plan::{BfsTravelTime, TravelTime};

use super::progress::bar;
use super::values::DeviceArg;

/// What to train.
#[derive(Subcommand)]
pub enum TrainCommand {
    /// The time predictor (CNN + MLP, L1 + lambda TRL).
    TimePredictor(TrainTimeArgs),
    /// The trajectory Transformer (hindsight tasks, L2 loss, scheduled sampling).
    Generator(TrainGenArgs),
    /// Calibrate a trained quantile time predictor on the held-out maps of its training data
    /// (a shift per quantile, linear in the map size), writing the record back.
    Calibrate(CalibrateArgs),
}

/// Arguments of `train calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Record stem of the time predictor (rewritten in place unless --out is given).
    #[arg(long)]
    model: PathBuf,
    /// The maps to calibrate on: the training data (its held-out maps are used) or, with
    /// `--holdout 1`, a dataset of its own (every map).
    #[arg(long)]
    data: PathBuf,
    /// Use every `holdout`-th map of `--data` (default: the training's holdout).
    #[arg(long)]
    holdout: Option<usize>,
    /// Output record stem.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The burn backend.
    #[arg(long, value_enum, default_value_t = DeviceArg::Flex)]
    device: DeviceArg,
}

/// What to evaluate.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// The time predictor against hindsight samples of a dataset, beside the BFS baseline.
    TimePredictor(EvalTimeArgs),
    /// The trajectory Transformer: closed-loop rollouts of hindsight tasks on a dataset's maps.
    Generator(EvalGenArgs),
}

/// Arguments of `train generator`.
#[derive(Args)]
pub struct TrainGenArgs {
    /// Dataset file (`stl-zero dataset`).
    #[arg(long)]
    data: PathBuf,
    /// Output record stem: writes STEM.bpk and STEM.json.
    #[arg(long)]
    out: PathBuf,
    /// The burn backend.
    #[arg(long, value_enum, default_value_t = DeviceArg::Flex)]
    device: DeviceArg,
    /// Optimiser steps.
    #[arg(long, default_value_t = 3000)]
    steps: usize,
    /// Tasks per minibatch.
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Final scheduled-sampling probability (0 = teacher forcing).
    #[arg(long, default_value_t = 0.5)]
    epsilon: f64,
    /// Trajectory steps per token.
    #[arg(long, default_value_t = 4)]
    steps_per_token: usize,
    /// Token width.
    #[arg(long, default_value_t = 64)]
    d_model: usize,
    /// Transformer blocks.
    #[arg(long, default_value_t = 3)]
    layers: usize,
    /// Leave out the BFS guidance features of trajectory tokens.
    #[arg(long)]
    no_guidance: bool,
    /// Most keypoints (reach or stay sub-tasks) per hindsight task.
    #[arg(long, default_value_t = 3)]
    max_keypoints: usize,
    /// Range of the pace factor hindsight segments are re-timed by (`LO,HI`; `1,1`: none, the
    /// committed model's setting; measured: `0.6,1.8`).
    #[arg(long, default_value = "1,1")]
    pace: String,
    /// Weight of the smoothness (acceleration error) term of the loss; 0 leaves it out.
    #[arg(long, default_value_t = 0.0)]
    smoothness: f64,
    /// Draw each minibatch from maps of one size (much faster on mixed sizes; off reproduces
    /// the committed model).
    #[arg(long)]
    size_buckets: bool,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// `0.6,1.8` as a positive, ordered pace range.
pub fn parse_pace(text: &str) -> Result<(f64, f64), CliError> {
    let bad = || CliError::BadValue {
        flag: "pace",
        value: text.to_string(),
        problem: "is not two positive, ordered factors such as 0.6,1.8".into(),
    };
    let (a, b) = text.split_once(',').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite() && a > 0.0 && a <= b) {
        return Err(bad());
    }
    Ok((a, b))
}

/// Arguments of `eval generator`.
#[derive(Args)]
pub struct EvalGenArgs {
    /// Record stem.
    #[arg(long)]
    model: PathBuf,
    /// Dataset of maps the model has not seen.
    #[arg(long)]
    data: PathBuf,
    /// The burn backend.
    #[arg(long, value_enum, default_value_t = DeviceArg::Flex)]
    device: DeviceArg,
    /// Tasks.
    #[arg(long, default_value_t = 400)]
    tasks: usize,
    /// Seed of the tasks.
    #[arg(long, default_value_t = 99)]
    seed: u64,
    /// Generate leg by leg with verified best-of-N (`--candidates` per leg) instead of one
    /// mean rollout of the whole task.
    #[arg(long)]
    legwise: bool,
    /// Candidates per leg with `--legwise`.
    #[arg(long, default_value_t = 4)]
    candidates: usize,
    /// Re-time the tasks' segments by a pace factor from this range (`LO,HI`) instead of the
    /// range the model was trained with (its card's), so that models trained on different
    /// ranges meet the same tasks; `1,1` is the offline data's own pace.
    #[arg(long)]
    pace: Option<String>,
    /// Score what the planner's learned generator makes of each rollout (its default
    /// post-processing, `stl_plan::PostProcess`: loops cut, smoothed, moved off the walls and
    /// re-timed to the sub-tasks' scheduled steps), rather than the raw model output.
    #[arg(long)]
    retime: bool,
    /// Let each whole-trajectory rollout go on past its task's last step, while a leg is not
    /// yet entered, by up to this fraction of the steps (as the planner's learned generator
    /// does, `stl_plan::DEFAULT_OVERRUN`); with `--retime` the re-timed path is then cut at
    /// the task's last step. 0 (the default): rollouts end at the task's last step.
    #[arg(long, default_value_t = 0.0)]
    overrun: f64,
}

/// Arguments of `train time-predictor`.
#[derive(Args)]
pub struct TrainTimeArgs {
    /// Dataset file (`stl-zero dataset`).
    #[arg(long)]
    data: PathBuf,
    /// Output record stem: writes STEM.bpk and STEM.json.
    #[arg(long)]
    out: PathBuf,
    /// The burn backend.
    #[arg(long, value_enum, default_value_t = DeviceArg::Flex)]
    device: DeviceArg,
    /// Weight of the TRL ranking loss.
    #[arg(long, default_value_t = 0.5)]
    lambda: f64,
    /// Weight of the triangle term (0 = off).
    #[arg(long, default_value_t = 0.0)]
    triangle: f64,
    /// Quantile levels of the outputs, comma-separated and increasing in (0, 1), trained with
    /// the pinball loss; `none`: the paper's single output trained with L1.
    #[arg(long, default_value = "0.1,0.5")]
    quantiles: String,
    /// Leave out the guidance inputs (BFS path length, map size): the paper's features only.
    #[arg(long)]
    no_guidance: bool,
    /// Largest number of steps.
    #[arg(long, default_value_t = 6000)]
    steps: usize,
    /// Stop after this many validations (every 200 steps) without improvement.
    #[arg(long, default_value_t = 6)]
    patience: usize,
    /// Largest gap, in steps, between the two points of a training query along their
    /// trajectory (the committed model: 80; building floors have legs of hundreds of steps).
    #[arg(long, default_value_t = TrainConfig::default().max_gap)]
    max_gap: usize,
    /// Draw each minibatch's maps from one band of sizes (much faster with building floors in
    /// the data; off reproduces the committed model).
    #[arg(long)]
    size_buckets: bool,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Arguments of `eval time-predictor`.
#[derive(Args)]
pub struct EvalTimeArgs {
    /// Record stem.
    #[arg(long)]
    model: PathBuf,
    /// Dataset of maps the model has not seen.
    #[arg(long)]
    data: PathBuf,
    /// The burn backend.
    #[arg(long, value_enum, default_value_t = DeviceArg::Flex)]
    device: DeviceArg,
    /// Samples per trajectory.
    #[arg(long, default_value_t = 4)]
    per_trajectory: usize,
    /// Seed of the samples.
    #[arg(long, default_value_t = 99)]
    seed: u64,
}

fn load_data(path: &PathBuf) -> Result<Dataset, CliError> {
    Ok(read_dataset(std::io::BufReader::new(std::fs::File::open(
        path,
    )?))?)
}

pub fn run_train(cmd: TrainCommand) -> Result<(), CliError> {
    let a = match cmd {
        TrainCommand::TimePredictor(a) => a,
        TrainCommand::Generator(a) => return run_train_generator(a),
        TrainCommand::Calibrate(a) => return run_calibrate(a),
    };
    let quantiles = parse_quantiles(&a.quantiles)?;
    let data = load_data(&a.data)?;
    let dev = device(a.device.name())?;
    let cfg = TrainConfig {
        model: stl_learn::TimePredictorConfig {
            quantiles,
            guidance: !a.no_guidance,
            ..Default::default()
        },
        lambda: a.lambda,
        triangle: a.triangle,
        max_steps: a.steps,
        patience: a.patience,
        max_gap: a.max_gap,
        size_buckets: a.size_buckets,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let pb = bar(cfg.max_steps as u64, "training");
    let (model, report) = train_time_predictor(&data, &cfg, &dev, &mut |p| {
        pb.set_position(p.step as u64);
        pb.set_message(format!("loss {:.2} val MAE {:.2}", p.loss, p.val_mae));
    })?;
    pb.finish_and_clear();
    let command = format!(
        "stl-zero train time-predictor --data {} --out {} --device {} --lambda {} --triangle {} --quantiles {}{} --steps {} --patience {}{}{} --seed {}",
        a.data.display(),
        a.out.display(),
        a.device,
        a.lambda,
        a.triangle,
        a.quantiles,
        if a.no_guidance { " --no-guidance" } else { "" },
        a.steps,
        a.patience,
        if a.max_gap == TrainConfig::default().max_gap {
            String::new()
        } else {
            format!(" --max-gap {}", a.max_gap)
        },
        if a.size_buckets {
            " --size-buckets"
        } else {
            ""
        },
        a.seed
    );
    let card = ModelCard {
        kind: "time_predictor".into(),
        config: model.config.clone(),
        training: Some(cfg),
        report: Some(report.clone()),
        command: Some(command),
    };
    save_time_model(&model, &card, &a.out)?;
    println!(
        "{} steps in {:.1} s on {}; held-out maps: MAE {:.2} steps, relative error {:.3}, order accuracy {:.3} -> {}.bpk/.json",
        report.steps,
        report.seconds,
        a.device,
        report.validation.mae,
        report.validation.relative_error,
        report.validation.order_accuracy,
        a.out.display()
    );
    for q in &report.validation.quantiles {
        println!(
            "  quantile {}: coverage {:.3}, pinball {:.2} steps",
            q.level, q.coverage, q.pinball
        );
    }
    Ok(())
}

fn run_calibrate(a: CalibrateArgs) -> Result<(), CliError> {
    let data = load_data(&a.data)?;
    let dev = device(a.device.name())?;
    let (model, mut card) = load_time_model(&a.model, None, &dev)?;
    let mut cfg = card.training.clone().unwrap_or_default();
    if let Some(h) = a.holdout {
        cfg.holdout = h.max(1);
    }
    let model = fit_calibration(model, &data, &cfg, &dev)?;
    let out = a.out.clone().unwrap_or_else(|| a.model.clone());
    card.config = model.config.clone();
    let step = format!(
        "stl-zero train calibrate --model {} --data {} --holdout {} --device {}",
        out.display(),
        a.data.display(),
        cfg.holdout,
        a.device
    );
    card.command = Some(match card.command.take() {
        Some(c) => format!("{c} && {step}"),
        None => step,
    });
    save_time_model(&model, &card, &out)?;
    for (q, [c, b]) in model.config.quantiles.iter().zip(&model.config.calibration) {
        println!("quantile {q}: shift {c:+.2} {b:+.2} * size/10 steps");
    }
    println!("-> {}.bpk/.json", out.display());
    Ok(())
}

/// `0.1,0.5` as levels; `none` (or nothing) as no quantiles. Levels must increase inside (0, 1).
pub fn parse_quantiles(text: &str) -> Result<Vec<f64>, CliError> {
    let text = text.trim();
    if text.is_empty() || text == "none" {
        return Ok(Vec::new());
    }
    let bad = || CliError::BadValue {
        flag: "quantiles",
        value: text.to_string(),
        problem: "is not a list of increasing levels in (0, 1) such as 0.1,0.5 (or none)".into(),
    };
    let levels = text
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|_| bad()))
        .collect::<Result<Vec<f64>, _>>()?;
    let config = stl_learn::TimePredictorConfig {
        quantiles: levels.clone(),
        ..Default::default()
    };
    if !config.quantiles_valid() {
        return Err(bad());
    }
    Ok(levels)
}

fn run_train_generator(a: TrainGenArgs) -> Result<(), CliError> {
    let pace = parse_pace(&a.pace)?;
    if !(a.smoothness.is_finite() && a.smoothness >= 0.0) {
        return Err(CliError::BadValue {
            flag: "smoothness",
            value: a.smoothness.to_string(),
            problem: "must be a finite weight of 0 or more".into(),
        });
    }
    let data = load_data(&a.data)?;
    let dev = device(a.device.name())?;
    let cfg = GenTrainConfig {
        model: GeneratorConfig {
            d_model: a.d_model,
            layers: a.layers,
            steps_per_token: a.steps_per_token.max(1),
            guidance: !a.no_guidance,
            ..GeneratorConfig::default()
        },
        hindsight: stl_learn::HindsightConfig {
            max_keypoints: a.max_keypoints.max(1),
            pace,
            ..stl_learn::HindsightConfig::default()
        },
        smoothness: a.smoothness,
        size_buckets: a.size_buckets,
        steps: a.steps,
        batch: a.batch,
        epsilon: a.epsilon,
        seed: a.seed,
        ..GenTrainConfig::default()
    };
    let pb = bar(cfg.steps as u64, "training");
    let (model, report) = train_generator(&data, &cfg, &dev, &mut |p| {
        pb.set_position(p.step as u64);
        let val = p.validation.map_or(String::new(), |m| {
            format!(
                " | val ADE {:.2} cells, valid {:.0}%",
                m.ade,
                100.0 * m.valid
            )
        });
        pb.set_message(format!("loss {:.3} eps {:.2}{val}", p.loss, p.epsilon));
    })?;
    pb.finish_and_clear();
    let command = format!(
        "stl-zero train generator --data {} --out {} --device {} --steps {} --batch {} --epsilon {} --steps-per-token {} --d-model {} --layers {}{} --max-keypoints {} --pace {} --smoothness {}{} --seed {}",
        a.data.display(),
        a.out.display(),
        a.device,
        a.steps,
        a.batch,
        a.epsilon,
        a.steps_per_token,
        a.d_model,
        a.layers,
        if a.no_guidance { " --no-guidance" } else { "" },
        a.max_keypoints,
        a.pace,
        a.smoothness,
        if a.size_buckets {
            " --size-buckets"
        } else {
            ""
        },
        a.seed
    );
    let card = GeneratorCard {
        kind: stl_learn::GENERATOR_KIND.into(),
        config: model.config.clone(),
        training: Some(cfg),
        report: Some(report.clone()),
        command: Some(command),
    };
    save_generator(&model, &card, &a.out)?;
    let v = report.validation;
    println!(
        "{} steps in {:.1} s on {}; kept step {}; held-out maps, closed loop: ADE {:.3} cells, FDE {:.3}, collision-free {:.1}%, sub-tasks met {:.1}%, both {:.1}% -> {}.bpk/.json",
        report.steps,
        report.seconds,
        a.device,
        report.best_step,
        v.ade,
        v.fde,
        100.0 * v.collision_free,
        100.0 * v.subtasks_met,
        100.0 * v.valid,
        a.out.display()
    );
    Ok(())
}

fn run_eval_generator(a: EvalGenArgs) -> Result<(), CliError> {
    // Its default is 0, which leg-wise rollouts take too.
    let problem = if !(a.overrun.is_finite() && a.overrun >= 0.0) {
        Some("is not a fraction of the steps (a number >= 0)")
    } else if a.overrun > 0.0 && a.legwise {
        Some("applies to whole-trajectory rollouts, not with --legwise")
    } else {
        None
    };
    if let Some(problem) = problem {
        return Err(CliError::BadValue {
            flag: "overrun",
            value: a.overrun.to_string(),
            problem: problem.into(),
        });
    }
    let data = load_data(&a.data)?;
    let dev = device(a.device.name())?;
    let (model, card) = load_generator(&a.model, None, &dev)?;
    let mut cfg = card.training.unwrap_or_default();
    if let Some(p) = &a.pace {
        cfg.hindsight.pace = parse_pace(p)?;
    }
    cfg.eval_tasks = a.tasks;
    cfg.seed = a.seed;
    cfg.holdout = 1; // every map of this dataset
    let samples = validation_samples(&data, &cfg);
    let mut sizes: Vec<usize> = samples.iter().map(|s| data.maps[s.map].rows()).collect();
    sizes.sort_unstable();
    sizes.dedup();
    println!(
        "| map size | trajectory | tasks | ADE (cells) | FDE (cells) | collision-free % | sub-tasks met % | both % | reach / stay / avoid / until met % (count) | arrival error median / p90, steps (legs, never) | reached legs only: median / p90 |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let t = std::time::Instant::now();
    let nominal = eval_rollouts(&a, &model, &data, &samples, &dev);
    let ms = t.elapsed().as_secs_f64() * 1e3 / samples.len().max(1) as f64;
    let executed: Vec<Vec<Vec<[f64; 2]>>> = DynamicsKind::ALL
        .iter()
        .map(|&k| {
            nominal
                .iter()
                .zip(&samples)
                .map(|(pts, s)| {
                    Vehicle::new(k)
                        .execute(pts, Some(&data.maps[s.map]))
                        .map(|r| r.positions())
                        .unwrap_or_default()
                })
                .collect()
        })
        .collect();
    let mut all: Vec<_> = sizes.iter().map(|s| Some(*s)).collect();
    all.push(None);
    for size in all {
        print_eval_rows(&data, &samples, &nominal, &executed, size);
    }
    println!(
        "\ngeneration: {ms:.2} ms per trajectory ({}, {} tasks)",
        if a.legwise {
            format!("leg-wise, {} candidates per leg", a.candidates.max(1))
        } else {
            "batches of 32".to_string()
        },
        samples.len()
    );
    Ok(())
}

/// The nominal trajectories `eval generator` scores: one rollout per sample (leg-wise or of
/// the whole trajectory, unshielded), post-processed as the planner's generator does by
/// default (loops cut, smoothed, off the walls, re-timed, fitted to the task's length) with
/// `--retime`.
fn eval_rollouts(
    a: &EvalGenArgs,
    model: &stl_learn::GeneratorModel,
    data: &Dataset,
    samples: &[stl_learn::GenSample],
    dev: &stl_learn::Device,
) -> Vec<Vec<[f64; 2]>> {
    let nominal = if a.legwise {
        let options = stl_learn::LegwiseOptions {
            candidates: a.candidates.max(1),
            // The model's own steps, unshielded, as in the whole-trajectory rows.
            shield: false,
            ..stl_learn::LegwiseOptions::default()
        };
        samples
            .iter()
            .map(|s| {
                model
                    .generate_legwise(&data.maps[s.map], &s.task, &options, a.seed, dev)
                    .into_iter()
                    .next()
                    .unwrap_or_else(|| vec![s.task.start])
            })
            .collect()
    } else {
        let options = stl_learn::RolloutOptions {
            // The model's own steps, unshielded, as in earlier rounds' rows.
            shield: false,
            overrun: a.overrun,
            ..Default::default()
        };
        rollouts_with(model, &data.maps, samples, &options, dev)
    };
    if a.retime {
        let post = stl_plan::PostConfig::default();
        nominal
            .iter()
            .zip(samples)
            .map(|(raw, s)| {
                stl_plan::PostProcess::for_task(&s.task, &post, a.overrun > 0.0)
                    .apply(&data.maps[s.map], raw)
            })
            .collect()
    } else {
        nominal
    }
}

/// The rows of `eval generator`'s table for the maps of one `size` (all maps when `None`):
/// the demonstrations, the nominal trajectories and their executions under each motion model.
fn print_eval_rows(
    data: &Dataset,
    samples: &[stl_learn::GenSample],
    nominal: &[Vec<[f64; 2]>],
    executed: &[Vec<Vec<[f64; 2]>>],
    size: Option<usize>,
) {
    let idx: Vec<usize> = (0..samples.len())
        .filter(|&i| size.is_none_or(|z| data.maps[samples[i].map].rows() == z))
        .collect();
    let subset: Vec<_> = idx.iter().map(|&i| samples[i].clone()).collect();
    let name = size.map_or("all".to_string(), |z| format!("{z}x{z}"));
    // The demonstrations the tasks were cut from, scored the same way: the reference a
    // perfect generator would reach (ADE 0, every sub-task met, arrival error 0).
    let mut rows = vec![
        ("truth", subset.iter().map(|s| s.truth.clone()).collect()),
        (
            "nominal",
            idx.iter().map(|&i| nominal[i].clone()).collect::<Vec<_>>(),
        ),
    ];
    for (k, ex) in DynamicsKind::ALL.iter().zip(executed) {
        rows.push((k.short(), idx.iter().map(|&i| ex[i].clone()).collect()));
    }
    for (what, trajs) in rows {
        let m = score(&data.maps, &subset, &trajs);
        let kinds: Vec<String> = (0..4)
            .map(|k| format!("{:.0} ({})", 100.0 * m.kind_met[k], m.kind_count[k]))
            .collect();
        println!(
            "| {name} | {} | {} | {:.3} | {:.3} | {:.1} | {:.1} | {:.1} | {} | {:.0} / {:.0} ({}, {}) | {:.0} / {:.0} |",
            what.to_uppercase(),
            m.samples,
            m.ade,
            m.fde,
            100.0 * m.collision_free,
            100.0 * m.subtasks_met,
            100.0 * m.valid,
            kinds.join(" / "),
            m.arrival_median,
            m.arrival_p90,
            m.arrival_legs,
            m.arrival_never,
            m.arrival_reached_median,
            m.arrival_reached_p90
        );
    }
}

/// The rows of the time predictor's table a map counts in: its shape up to the longest side
/// the planner asks the default model about (`stl_plan::DEFAULT_TIME_MODEL_LARGEST_SIDE`),
/// beyond that the band of its longer side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum SizeClass {
    Shape(usize, usize),
    LongerSide(usize, usize),
}

impl SizeClass {
    const BANDS: [(usize, usize); 3] = [
        (stl_plan::DEFAULT_TIME_MODEL_LARGEST_SIDE + 1, 80),
        (81, 150),
        (151, usize::MAX),
    ];

    fn of(m: &stl_maze::Maze) -> Self {
        let longer = m.rows().max(m.cols());
        match Self::BANDS.iter().find(|(_, hi)| longer <= *hi) {
            Some(&(lo, hi)) if longer >= lo => SizeClass::LongerSide(lo, hi),
            _ => SizeClass::Shape(m.rows(), m.cols()),
        }
    }
}

impl std::fmt::Display for SizeClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            SizeClass::Shape(r, c) => write!(f, "{r}x{c}"),
            SizeClass::LongerSide(lo, usize::MAX) => write!(f, "longer side {lo}+"),
            SizeClass::LongerSide(lo, hi) => write!(f, "longer side {lo}-{hi}"),
        }
    }
}

pub fn run_eval(cmd: EvalCommand) -> Result<(), CliError> {
    let a = match cmd {
        EvalCommand::TimePredictor(a) => a,
        EvalCommand::Generator(a) => return run_eval_generator(a),
    };
    let data = load_data(&a.data)?;
    let dev = device(a.device.name())?;
    let (model, _) = load_time_model(&a.model, None, &dev)?;
    let samples = hindsight_samples(&data, a.per_trajectory, 80, a.seed);
    let mut sizes: Vec<SizeClass> = data.maps.iter().map(SizeClass::of).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let baseline = BfsTravelTime::default();
    println!(
        "| map size | samples | model MAE | model rel. err | model order acc. | model coverage{} | BFS MAE | BFS rel. err | BFS order acc. | BFS coverage |",
        model
            .config
            .quantiles
            .iter()
            .map(|q| format!(" | coverage q={q}"))
            .collect::<String>()
    );
    println!(
        "|---|---|---|---|---|---|---|---|---|---|{}",
        "---|".repeat(model.config.quantiles.len())
    );
    for size in sizes {
        let subset: Vec<_> = samples
            .iter()
            .copied()
            .filter(|s| SizeClass::of(&data.maps[s.map as usize]) == size)
            .collect();
        let m = model_metrics(&model, &data.maps, &subset, &dev);
        let bfs: Vec<f32> = subset
            .iter()
            .map(|s| {
                let p = |v: [f32; 2]| [f64::from(v[0]), f64::from(v[1])];
                baseline.estimate(&data.maps[s.map as usize], &[(p(s.start), p(s.goal))])[0]
                    .unwrap_or(0.0) as f32
            })
            .collect();
        let b = metrics(&subset, &bfs);
        println!(
            "| {size} | {} | {:.2} | {:.3} | {:.3} | {:.3}{} | {:.2} | {:.3} | {:.3} | {:.3} |",
            m.samples,
            m.mae,
            m.relative_error,
            m.order_accuracy,
            m.coverage,
            m.quantiles
                .iter()
                .map(|q| format!(" | {:.3}", q.coverage))
                .collect::<String>(),
            b.mae,
            b.relative_error,
            b.order_accuracy,
            b.coverage
        );
    }
    Ok(())
}
