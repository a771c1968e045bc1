//! `stl-zero train time-predictor` and `stl-zero eval time-predictor`.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use stl_dynamics::{Dataset, hindsight_samples, read_dataset};
use stl_learn::{
    ModelCard, TrainConfig, device, load_time_model, metrics, save_time_model, train_time_predictor,
};
use stl_zero::ZeroError;
use stl_zero::planner::{BfsTravelTime, TravelTime};

use super::progress::bar;

/// What to train.
#[derive(Subcommand)]
pub enum TrainCommand {
    /// The time predictor (CNN + MLP, L1 + lambda TRL).
    TimePredictor(TrainTimeArgs),
}

/// What to evaluate.
#[derive(Subcommand)]
pub enum EvalCommand {
    /// The time predictor against hindsight samples of a dataset, beside the BFS baseline.
    TimePredictor(EvalTimeArgs),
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
    /// flex or ndarray.
    #[arg(long, default_value = "flex")]
    device: String,
    /// Weight of the TRL ranking loss.
    #[arg(long, default_value_t = 0.5)]
    lambda: f64,
    /// Weight of the triangle term (0 = off).
    #[arg(long, default_value_t = 0.0)]
    triangle: f64,
    /// Largest number of steps.
    #[arg(long, default_value_t = 6000)]
    steps: usize,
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
    /// flex or ndarray.
    #[arg(long, default_value = "flex")]
    device: String,
    /// Samples per trajectory.
    #[arg(long, default_value_t = 4)]
    per_trajectory: usize,
    /// Seed of the samples.
    #[arg(long, default_value_t = 99)]
    seed: u64,
}

fn load_data(path: &PathBuf) -> Result<Dataset, ZeroError> {
    Ok(read_dataset(std::io::BufReader::new(std::fs::File::open(
        path,
    )?))?)
}

pub fn run_train(cmd: TrainCommand) -> Result<(), ZeroError> {
    let TrainCommand::TimePredictor(a) = cmd;
    let data = load_data(&a.data)?;
    let dev = device(&a.device).map_err(|e| ZeroError::Usage(e.to_string()))?;
    let cfg = TrainConfig {
        lambda: a.lambda,
        triangle: a.triangle,
        max_steps: a.steps,
        seed: a.seed,
        ..TrainConfig::default()
    };
    let pb = bar(cfg.max_steps as u64, "training");
    let (model, report) = train_time_predictor(&data, &cfg, &dev, &mut |p| {
        pb.set_position(p.step as u64);
        pb.set_message(format!("loss {:.2} val MAE {:.2}", p.loss, p.val_mae));
    })
    .map_err(|e| ZeroError::Usage(e.to_string()))?;
    pb.finish_and_clear();
    let command = format!(
        "stl-zero train time-predictor --data {} --out {} --device {} --lambda {} --triangle {} --steps {} --seed {}",
        a.data.display(),
        a.out.display(),
        a.device,
        a.lambda,
        a.triangle,
        a.steps,
        a.seed
    );
    let card = ModelCard {
        kind: "time_predictor".into(),
        config: model.config.clone(),
        training: Some(cfg),
        report: Some(report.clone()),
        command: Some(command),
    };
    save_time_model(&model, &card, &a.out).map_err(|e| ZeroError::Usage(e.to_string()))?;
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
    Ok(())
}

pub fn run_eval(cmd: EvalCommand) -> Result<(), ZeroError> {
    let EvalCommand::TimePredictor(a) = cmd;
    let data = load_data(&a.data)?;
    let dev = device(&a.device).map_err(|e| ZeroError::Usage(e.to_string()))?;
    let (model, _) =
        load_time_model(&a.model, None, &dev).map_err(|e| ZeroError::Usage(e.to_string()))?;
    let samples = hindsight_samples(&data, a.per_trajectory, 80, a.seed);
    let mut sizes: Vec<usize> = data.maps.iter().map(|m| m.rows()).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let baseline = BfsTravelTime::default();
    println!(
        "| map size | samples | model MAE | model rel. err | model order acc. | BFS MAE | BFS rel. err | BFS order acc. |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for size in sizes {
        let subset: Vec<_> = samples
            .iter()
            .copied()
            .filter(|s| data.maps[s.map as usize].rows() == size)
            .collect();
        let pred = model.predict_samples(&data.maps, &subset, &dev);
        let m = metrics(&subset, &pred);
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
            "| {size}x{size} | {} | {:.2} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} |",
            m.samples,
            m.mae,
            m.relative_error,
            m.order_accuracy,
            b.mae,
            b.relative_error,
            b.order_accuracy
        );
    }
    Ok(())
}
