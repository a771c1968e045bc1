//! `stl-zero replay`: execute a saved plan on a map and judge the run.

use std::path::PathBuf;

use clap::Args;
use stl_dynamics::Vehicle;
use stl_plan::score_formula;

use super::values::DynamicsArg;
use crate::error::{CliError, Exit, parse_formula};
use crate::map_file::MapArgs;
use crate::trajectory_file::{TrajectoryFile, TrajectoryKind};

/// Arguments of `stl-zero replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The saved plan: the JSON `plan --nominal-out` writes (`-`: standard input).
    #[arg(long)]
    plan: PathBuf,
    #[command(flatten)]
    map: MapArgs,
    /// Motion model that executes the plan.
    #[arg(long, value_enum, default_value_t = DynamicsArg::Di)]
    dynamics: DynamicsArg,
    /// Write the executed trajectory with time stamps (CSV for a `.csv` file, else JSON).
    #[arg(long)]
    executed_out: Option<PathBuf>,
    /// Print nothing but errors: the exit status tells the verdict.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(args: ReplayArgs) -> Result<Exit, CliError> {
    let saved = TrajectoryFile::read(&args.plan)?;
    let map = args.map.load()?;
    let vehicle = Vehicle::new(args.dynamics.into());
    if (saved.trajectory.dt - vehicle.dt()).abs() > 1e-9 {
        return Err(CliError::BadValue {
            flag: "plan",
            value: args.plan.display().to_string(),
            problem: format!(
                "was made for a step of {} s; the {} robot steps {} s",
                saved.trajectory.dt,
                vehicle.kind().short(),
                vehicle.dt()
            ),
        });
    }
    let given = parse_formula(&saved.formula)?;
    let formula = map.frame.localise(&given);
    let nominal: Vec<[f64; 2]> = saved
        .trajectory
        .positions()
        .into_iter()
        .map(|p| map.frame.to_local(p))
        .collect();
    let executed = vehicle.execute(&nominal, None)?.positions;
    let exec = score_formula(
        &formula,
        &map.maze,
        vehicle.kind().short(),
        executed,
        &Default::default(),
    )?;
    if !args.quiet {
        println!("formula:  {given}");
        println!(
            "executed: {} steps ({}), {}, robustness {:.3} -> {}",
            exec.executed.len(),
            exec.robot,
            match exec.collision {
                None => "collision-free".to_string(),
                Some(s) => format!("COLLIDES at step {s}"),
            },
            exec.executed_robustness,
            if exec.success { "MET" } else { "NOT MET" }
        );
    }
    if let Some(path) = &args.executed_out {
        let positions = map.frame.trajectory_to_world(&exec.executed);
        let file = TrajectoryFile::new(
            TrajectoryKind::Executed,
            saved.formula.clone(),
            &positions,
            vehicle.dt(),
        )?;
        file.write(path)?;
        if !args.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(if exec.success {
        Exit::Met
    } else {
        Exit::NotMet
    })
}
