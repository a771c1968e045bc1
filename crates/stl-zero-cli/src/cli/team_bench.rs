//! `stl-zero team-bench`: the team split ([`stl_bench::team`]): teams drawn on mazes, rooms or
//! warehouse floors with demonstration windows, each planned and executed (and run on a
//! changing map with `--closures`); one row per layout and motion model.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use stl_bench::team::{
    TEAM_SEPARATION, TeamLayout, TeamSpec, run_team_split, team_cases, team_table,
};
use stl_plan::{Planner, TeamConfig, TeamPlanner};

use super::progress::bar;
use super::values::{DynamicsChoice, PipelineArg};
use crate::error::CliError;
use crate::files::write_file;

/// `--layout`: the maps of the teams.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LayoutChoice {
    /// Braided mazes: one-cell corridors.
    Maze,
    /// Rooms of 3 x 3 cells joined by doors.
    Rooms,
    /// Warehouse floors: racks and one-cell aisles.
    Warehouse,
    /// All three.
    All,
}

impl LayoutChoice {
    fn layouts(self) -> Vec<TeamLayout> {
        match self {
            LayoutChoice::Maze => vec![TeamLayout::Maze],
            LayoutChoice::Rooms => vec![TeamLayout::Rooms],
            LayoutChoice::Warehouse => vec![TeamLayout::Warehouse],
            LayoutChoice::All => TeamLayout::ALL.to_vec(),
        }
    }
}

/// Arguments of `stl-zero team-bench`.
#[derive(Args)]
pub struct TeamBenchArgs {
    /// The maps.
    #[arg(long, value_enum, default_value_t = LayoutChoice::All)]
    layout: LayoutChoice,
    /// Robots per team.
    #[arg(long, default_value_t = 8)]
    robots: usize,
    /// Map side in cells.
    #[arg(long, default_value_t = 32)]
    size: usize,
    /// Teams per layout (seeds from `--seed` on).
    #[arg(long, default_value_t = 20)]
    teams: usize,
    /// Cells that close while each team drives (0: the fixed map only).
    #[arg(long, default_value_t = 0)]
    closures: usize,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The single-robot planner underneath.
    #[arg(long, value_enum, default_value_t = PipelineArg::Plain)]
    pipeline: PipelineArg,
    /// Motion models to execute with.
    #[arg(long, value_enum, default_value_t = DynamicsChoice::All)]
    dynamics: DynamicsChoice,
    /// Also write the rows as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// The smallest map side the split draws on (a warehouse needs its racks and aisles).
const MIN_SIZE: usize = 9;

pub fn run(args: TeamBenchArgs) -> Result<(), CliError> {
    let bad = |flag: &'static str, value: usize, problem: &str| CliError::BadValue {
        flag,
        value: value.to_string(),
        problem: problem.to_string(),
    };
    if args.robots == 0 {
        return Err(bad("robots", 0, "is no team: at least one robot"));
    }
    if args.teams == 0 {
        return Err(bad("teams", 0, "runs nothing: at least one team"));
    }
    if args.size < MIN_SIZE {
        let problem = format!("is too small: at least {MIN_SIZE} cells a side");
        return Err(bad("size", args.size, &problem));
    }
    let planner = TeamPlanner::new(
        Planner::for_pipeline(args.pipeline.into())?,
        TeamConfig::new(TEAM_SEPARATION),
    );
    let kinds = args.dynamics.kinds();
    let mut rows = Vec::new();
    for layout in args.layout.layouts() {
        let spec = TeamSpec {
            layout,
            robots: args.robots,
            size: args.size,
            teams: args.teams,
            closures: args.closures,
        };
        let pb = bar(2, &format!("{} teams", layout.name()));
        let cases = team_cases(&spec, args.seed);
        pb.inc(1);
        rows.extend(run_team_split(&planner, &spec, &cases, &kinds));
        pb.finish_and_clear();
    }
    println!(
        "team split: {} pipeline, separation {TEAM_SEPARATION} m, seeds {}..{}\n",
        args.pipeline,
        args.seed,
        args.seed + args.teams as u64
    );
    print!("{}", team_table(&rows));
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&rows)?;
        write_file(path, json)?;
    }
    Ok(())
}
