//! The `stl-zero` command line: `plan`, `robustness`, `dataset`, `suite`, `bench`, and with
//! the `learned` feature `train` and `eval`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use stl_core::{Monitor, MonitorOptions, RegionMap, UntilSemantics, parse};

mod cli;
mod error;
mod map_file;
mod peak_alloc;
mod picture;
mod signal_csv;

use error::CliError;
use signal_csv::read_signal_csv;

#[derive(Parser)]
#[command(
    name = "stl-zero",
    version,
    about = "Zero-shot STL planning on variable maps"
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
    /// Robustness of a formula on a signal read from CSV.
    Robustness {
        /// The STL formula, e.g. "F[0,10] x > 1 & G[0,5] y < 2".
        #[arg(long)]
        formula: String,
        /// CSV file whose header names the components (a `t`/`time` column is the index).
        #[arg(long)]
        signal: PathBuf,
        /// Until semantics.
        #[arg(long, value_enum, default_value = "paper")]
        until: UntilArg,
        /// Print the robustness at every defined step as a JSON array.
        #[arg(long)]
        trace: bool,
        /// JSON file of regions for `in(NAME)`: {"shapes": {"A": {"box": {"min": [0,0], "max": [1,1]}}}}.
        #[arg(long)]
        regions: Option<PathBuf>,
    },
    /// Generate an offline trajectory dataset (maps and executed trajectories).
    Dataset(cli::dataset::DatasetArgs),
    /// Plan on a map, execute with a tracking controller, print and draw.
    Plan(cli::plan::PlanArgs),
    /// Plan, then execute while the map changes (map events), replanning for what the formula
    /// still asks; print each event, each replan and the verdict, and draw the run.
    Simulate(Box<cli::simulate::SimulateArgs>),
    /// Generate the benchmark suite (U, M, L map sizes).
    Suite(cli::suite::SuiteArgs),
    /// Run the benchmark suite and print the Table I rows.
    Bench(cli::suite::BenchArgs),
    /// Measure how planning and robustness scale (map size, disjunctions, signal length,
    /// window), with peak heap memory; print tables and write SVG plots.
    Scale(cli::scale::ScaleArgs),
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
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Robustness {
            formula,
            signal,
            until,
            trace,
            regions,
        } => {
            let f = parse(&formula)?;
            let env: RegionMap = match regions {
                Some(path) => {
                    let env: RegionMap = serde_json::from_str(&std::fs::read_to_string(path)?)?;
                    env.validate()?;
                    env
                }
                None => RegionMap::default(),
            };
            let sig = read_signal_csv(std::fs::File::open(&signal)?)?;
            let options = MonitorOptions {
                until: match until {
                    UntilArg::Paper => UntilSemantics::Paper,
                    UntilArg::Rtamt => UntilSemantics::Rtamt,
                },
                ..MonitorOptions::default()
            };
            let m = Monitor::new(&f, &env, options)?;
            if trace {
                let t = m.robustness_trace(&sig)?;
                println!("{}", serde_json::to_string(&t)?);
            } else {
                println!("{}", m.robustness(&sig)?);
            }
            Ok(())
        }
        Command::Dataset(args) => cli::dataset::run(args),
        Command::Plan(args) => cli::plan::run(args),
        Command::Simulate(args) => cli::simulate::run(*args),
        Command::Suite(args) => cli::suite::run_suite_cmd(args),
        Command::Bench(args) => cli::suite::run_bench(args),
        Command::Scale(args) => cli::scale::run(args),
        #[cfg(feature = "learned")]
        Command::Train(c) => cli::train::run_train(c),
        #[cfg(feature = "learned")]
        Command::Eval(c) => cli::train::run_eval(c),
    }
}
