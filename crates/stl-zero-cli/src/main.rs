//! The `stl-zero` command line: `plan`, `simulate`, `replay`, `robustness`, `dataset`,
//! `suite`, `bench`, `scale`, `completions`, and with the `learned` feature `train` and `eval`.
//!
//! Exit status: 0 the specification is met, 1 an error (a file that does not load), 2 a usage
//! error, 3 no plan exists, 4 the executed run fails (collides or misses the formula).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use stl_core::{Monitor, MonitorOptions, ParseOptions, RegionMap, UntilSemantics};

mod cli;
mod error;
mod files;
mod map_file;
mod peak_alloc;
mod picture;
mod signal_csv;
mod trajectory_file;

use error::{CliError, Exit, parse_formula_with};
use files::{read_input, read_json};
use signal_csv::read_signal_csv;

#[derive(Parser)]
#[command(
    name = "stl-zero",
    version,
    about = "Zero-shot STL planning on variable maps",
    after_help = "Exit status: 0 the specification is met, 1 an error (a file that does not load), \
                  2 a usage error, 3 no plan exists, 4 the executed run fails or the verdict is NOT MET."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum UntilArg {
    /// The paper's until: lhs on [t+a, t'].
    Paper,
    /// rtamt's until: lhs on [t, t').
    Rtamt,
}

#[derive(Subcommand)]
enum Command {
    /// Robustness of a formula on a signal read from CSV; exits 0 when it is positive (the
    /// formula holds), 4 when not.
    Robustness {
        /// The STL formula, e.g. `F[0,10] x > 1 & G[0,5] y < 2`.
        #[arg(long, allow_hyphen_values = true)]
        formula: String,
        /// CSV file whose header names the components (a `t`/`time` column is the index);
        /// `-` reads standard input.
        #[arg(long)]
        signal: PathBuf,
        /// Until semantics.
        #[arg(long, value_enum, default_value = "paper")]
        until: UntilArg,
        /// Print the robustness at every defined step as a JSON array (`"inf"` and `"-inf"`
        /// where a window holds no step, as at the start for a past operator).
        #[arg(long)]
        trace: bool,
        /// JSON file of regions for `in(NAME)`: `{"shapes": {"A": {"box": {"min": [0,0], "max": [1,1]}}}}`.
        #[arg(long)]
        regions: Option<PathBuf>,
        /// Sampling period in seconds: the formula's bounds are then seconds (rtamt's
        /// `always[0:1.5]`), each a whole number of periods, and the time column reads seconds.
        #[arg(long, value_parser = cli::values::positive_seconds)]
        dt: Option<f64>,
    },
    /// Generate an offline trajectory dataset (maps and executed trajectories).
    Dataset(cli::dataset::DatasetArgs),
    /// Plan on a map, execute with a tracking controller, print and draw.
    Plan(cli::plan::PlanArgs),
    /// Load a map as `plan` does (a ROS map coarsened, its regions file applied), say what the
    /// planner sees, and write it as text, JSON or a picture.
    Map(cli::map::MapCommandArgs),
    /// Print a pipeline's settings as the JSON that `--config FILE` reads (a file needs only
    /// the settings it changes).
    Config(cli::settings::ConfigArgs),
    /// Execute a saved plan (the JSON of `plan --nominal-out`) on a map and judge the run.
    Replay(cli::replay::ReplayArgs),
    /// Plan, then execute while the map changes (map events), replanning for what the formula
    /// still asks; print each event, each replan and the verdict, and draw the run.
    Simulate(Box<cli::simulate::SimulateArgs>),
    /// Plan several robots on one map, each with its own formula, never closer than a
    /// separation; execute each and judge the team (exit 0: every robot met and kept apart).
    Team(cli::team::TeamArgs),
    /// Run the team split: teams with demonstration windows on mazes, rooms and warehouse
    /// floors (and maps that change); print all-robots success, separation and timing.
    TeamBench(cli::team_bench::TeamBenchArgs),
    /// Generate the benchmark suite (U, M, L map sizes).
    Suite(cli::suite::SuiteArgs),
    /// Run the benchmark suite and print the Table I rows.
    Bench(cli::suite::BenchArgs),
    /// Measure how planning and robustness scale (map size, disjunctions, signal length,
    /// window), with peak heap memory; print tables and write SVG plots.
    Scale(cli::scale::ScaleArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Train a learned model.
    #[cfg(feature = "learned")]
    #[command(subcommand)]
    Train(cli::train::TrainCommand),
    /// Evaluate a learned model.
    #[cfg(feature = "learned")]
    #[command(subcommand)]
    Eval(cli::train::EvalCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let exit = match run(cli) {
        Ok(exit) => exit,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit()
        }
    };
    ExitCode::from(exit as u8)
}

fn run(cli: Cli) -> Result<Exit, CliError> {
    match cli.command {
        Command::Robustness {
            formula,
            signal,
            until,
            trace,
            regions,
            dt,
        } => {
            let options = dt.map_or_else(ParseOptions::default, ParseOptions::seconds);
            let f = parse_formula_with(&formula, &options)?;
            let env: RegionMap = match regions {
                Some(path) => {
                    let env: RegionMap = read_json(&path)?;
                    env.validate()?;
                    env
                }
                None => RegionMap::default(),
            };
            let sig = read_signal_csv(read_input(&signal)?.as_bytes(), dt)?;
            let options = MonitorOptions {
                until: match until {
                    UntilArg::Paper => UntilSemantics::Paper,
                    UntilArg::Rtamt => UntilSemantics::Rtamt,
                },
                ..MonitorOptions::default()
            };
            let m = Monitor::new(&f, &env, options)?;
            let rho = if trace {
                let t = m.robustness_trace(&sig)?;
                println!("{}", trace_json(&t));
                t[0]
            } else {
                let rho = m.robustness(&sig)?;
                println!("{rho}");
                rho
            };
            Ok(if rho > 0.0 { Exit::Met } else { Exit::NotMet })
        }
        Command::Dataset(args) => done(cli::dataset::run(args)),
        Command::Plan(args) => cli::plan::run(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Config(args) => done(cli::settings::run(args)),
        Command::Map(args) => cli::map::run(args),
        Command::Simulate(args) => cli::simulate::run(*args),
        Command::Team(args) => cli::team::run(args),
        Command::TeamBench(args) => done(cli::team_bench::run(args)),
        Command::Suite(args) => done(cli::suite::run_suite_cmd(args)),
        Command::Bench(args) => done(cli::suite::run_bench(args)),
        Command::Scale(args) => done(cli::scale::run(args)),
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "stl-zero",
                &mut std::io::stdout(),
            );
            Ok(Exit::Met)
        }
        #[cfg(feature = "learned")]
        Command::Train(c) => done(cli::train::run_train(c)),
        #[cfg(feature = "learned")]
        Command::Eval(c) => done(cli::train::run_eval(c)),
    }
}

/// A robustness trace as a JSON array, infinities as the strings `"inf"` and `"-inf"` (JSON
/// has no number for them).
fn trace_json(trace: &[f64]) -> String {
    let values: Vec<serde_json::Value> = trace
        .iter()
        .map(|&v| match v {
            f64::INFINITY => "inf".into(),
            f64::NEG_INFINITY => "-inf".into(),
            v => v.into(),
        })
        .collect();
    serde_json::Value::Array(values).to_string()
}

/// A command that judges no specification: done is success.
fn done(result: Result<(), CliError>) -> Result<Exit, CliError> {
    result.map(|()| Exit::Met)
}
