//! `stl-zero team`: plan several robots on one map, each with its own formula, never closer
//! than a separation; execute each with its tracker (on a map that changes, with `--events`,
//! replanning together) and judge the team.

use std::path::PathBuf;

use clap::Args;
use serde::{Deserialize, Serialize};
use stl_dynamics::Vehicle;
use stl_maze::{MapEvents, MapFrame, Maze};
use stl_plan::{
    ClosestApproach, Robot, SimulateOptions, SimulationOutcome, TeamConfig, TeamMember, TeamPlan,
    TeamPlanner, TeamTask, simulate_team,
};

use super::values::{DynamicsArg, OnRobotArg, PipelineArg};
use crate::error::{CliError, Exit, parse_formula};
use crate::files::{parse_json, read_input, read_json, write_file};
use crate::map_file::MapArgs;
use crate::picture::{TeamTrack, render_team_svg};
use crate::trajectory_file::{TrajectoryFile, TrajectoryKind};

/// Arguments of `stl-zero team`.
#[derive(Args)]
pub struct TeamArgs {
    #[command(flatten)]
    map: MapArgs,
    /// The team: JSON `{"separation": 6.0, "robots": [{"name": "r1", "start": [x, y],
    /// "formula": "F[0,80] in(A)", "dynamics": "uni"}, ...], "team": "F[0,80] in(B)",
    /// "exclusive": ["H"]}`, positions and separation in map metres; `dynamics`, `team` (a
    /// formula over the team, `in(R)`: some robot in R, its parts assigned to robots) and
    /// `exclusive` (regions that hold one robot at a time) optional (`-`: standard input).
    #[arg(long)]
    robots: PathBuf,
    /// The single-robot planner underneath (`plain`, `learned`, ...; see `plan --help`).
    #[arg(long, value_enum, default_value_t = PipelineArg::default())]
    pipeline: PipelineArg,
    /// Motion model of the robots whose entry names none.
    #[arg(long, value_enum, default_value_t = DynamicsArg::Di)]
    dynamics: DynamicsArg,
    /// Map events while the team drives (as for `simulate`; `-`: standard input): at each, every
    /// robot checks the rest of its plan against the new map and the others' plans and replans
    /// around them; when one finds no plan, the whole team plans again.
    #[arg(long)]
    events: Option<PathBuf>,
    /// With `--events`: an event that would block a robot's own cell (`wait`: until it has
    /// left).
    #[arg(long, value_enum, default_value_t = OnRobotArg::Wait)]
    on_robot: OnRobotArg,
    /// Write every robot's nominal and executed trajectory with time stamps (JSON).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a picture, PNG for a `.png` file, else SVG: each robot in its own colour, the
    /// closest approach ringed.
    #[arg(long)]
    picture: Option<PathBuf>,
    /// Print nothing but errors: the exit status tells the verdict.
    #[arg(long, short)]
    quiet: bool,
}

/// The team file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TeamFile {
    /// Metres (map), at every step between any two robots.
    separation: f64,
    robots: Vec<RobotEntry>,
    #[serde(default)]
    team: Option<String>,
    #[serde(default)]
    exclusive: Vec<String>,
}

/// One robot of the team file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotEntry {
    name: String,
    start: [f64; 2],
    formula: String,
    #[serde(default)]
    dynamics: Option<String>,
}

/// What `--out` writes.
#[derive(Serialize)]
struct TeamOut {
    separation: f64,
    closest_nominal: Option<Closest>,
    closest_executed: Option<Closest>,
    met: bool,
    robots: Vec<RobotOut>,
}

/// A closest approach in map metres.
#[derive(Serialize)]
struct Closest {
    distance: f64,
    step: usize,
    robots: [String; 2],
}

#[derive(Serialize)]
struct RobotOut {
    name: String,
    generator: String,
    met: bool,
    nominal: TrajectoryFile,
    executed: TrajectoryFile,
}

/// What the team did, planned and executed on a fixed map or run on a changing one.
struct TeamRun {
    closest: Option<ClosestApproach>,
    success: bool,
    robots: Vec<RobotRun>,
}

/// One robot's part of a [`TeamRun`]: its executed trajectory and verdict (a line to print).
struct RobotRun {
    executed: Vec<[f64; 2]>,
    met: bool,
    verdict: String,
}

fn dynamics_of(entry: &RobotEntry, default: DynamicsArg) -> Result<DynamicsArg, CliError> {
    use clap::ValueEnum;
    match &entry.dynamics {
        None => Ok(default),
        Some(name) => DynamicsArg::from_str(name, true).map_err(|_| CliError::BadValue {
            flag: "robots",
            value: name.clone(),
            problem: format!("is no motion model (robot {}: di or uni)", entry.name),
        }),
    }
}

pub fn run(args: TeamArgs) -> Result<Exit, CliError> {
    let map = args.map.load()?;
    let file: TeamFile = parse_json(&read_input(&args.robots)?, &args.robots)?;
    let frame = map.frame;
    let members = file
        .robots
        .iter()
        .map(|r| {
            Ok(TeamMember {
                name: r.name.clone(),
                start: frame.to_local(r.start),
                formula: frame.localise(&parse_formula(&r.formula)?),
            })
        })
        .collect::<Result<Vec<_>, CliError>>()?;
    let vehicles = file
        .robots
        .iter()
        .map(|r| Ok(Vehicle::new(dynamics_of(r, args.dynamics)?.into())))
        .collect::<Result<Vec<_>, CliError>>()?;
    let separation = file.separation / frame.to_world_distance(1.0);
    let planner = TeamPlanner::new(
        stl_plan::Planner::for_pipeline(args.pipeline.into())?,
        TeamConfig::new(separation),
    );
    let robots: Vec<&dyn Robot> = vehicles.iter().map(|v| v as &dyn Robot).collect();
    let task = TeamTask {
        formula: match &file.team {
            Some(text) => Some(frame.localise(&parse_formula(text)?)),
            None => None,
        },
        exclusive: file.exclusive.clone(),
    };
    let (members, first) = with_team_task(&planner, &map.maze, members, &task, &args)?;
    let (plan, run) = match &args.events {
        None => on_fixed_map(&planner, &map.maze, &members, first, &robots, &frame)?,
        Some(path) => on_changing_map(&planner, &map.maze, &members, &robots, path, &args)?,
    };
    let done = Done {
        file: &file,
        members: &members,
        plan: &plan,
        run: &run,
        frame: &frame,
    };
    if !args.quiet {
        done.print(&args);
    }
    if let Some(path) = &args.out {
        let json = serde_json::to_string_pretty(&done.out(&vehicles)?).map_err(|e| {
            CliError::BadValue {
                flag: "out",
                value: path.display().to_string(),
                problem: e.to_string(),
            }
        })?;
        write_file(path, json)?;
    }
    if let Some(p) = &args.picture {
        crate::picture::write_picture(p, &done.picture(&map.maze))?;
    }
    Ok(if run.success { Exit::Met } else { Exit::NotMet })
}

/// A team planned and run: what `run` prints, writes and draws.
struct Done<'a> {
    file: &'a TeamFile,
    members: &'a [TeamMember],
    plan: &'a TeamPlan,
    run: &'a TeamRun,
    frame: &'a MapFrame,
}

impl Done<'_> {
    /// A closest approach in map metres, the robots by name.
    fn closest(&self, c: Option<ClosestApproach>) -> Option<Closest> {
        c.map(|c| Closest {
            distance: self.frame.to_world_distance(c.distance),
            step: c.step,
            robots: c.robots.map(|i| self.members[i].name.clone()),
        })
    }

    /// The summary: the plan, each robot's line, the closest approaches, the verdict.
    fn print(&self, args: &TeamArgs) {
        let (plan, frame) = (self.plan, self.frame);
        println!(
            "team of {} ({} pipeline), separation {} m: planned in {:.1} ms, {} order(s) tried",
            self.members.len(),
            args.pipeline,
            self.file.separation,
            plan.micros / 1e3,
            plan.rounds
        );
        for ((m, p), e) in self.members.iter().zip(&plan.plans).zip(&self.run.robots) {
            println!(
                "  {:<10} {:<11} nominal rho {:>7.3}  {}",
                m.name,
                p.parts.generator,
                frame.to_world_distance(p.nominal_robustness),
                e.verdict
            );
        }
        for (what, c) in [("nominal", plan.closest), ("executed", self.run.closest)] {
            if let Some(c) = self.closest(c) {
                println!(
                    "closest approach ({what}): {:.3} m, {} and {} at step {}",
                    c.distance, c.robots[0], c.robots[1], c.step
                );
            }
        }
        println!("team: {}", if self.run.success { "MET" } else { "NOT MET" });
    }

    /// What `--out` writes: each robot's trajectories in map coordinates, stamped with the
    /// step of its vehicle in `vehicles`.
    fn out(&self, vehicles: &[Vehicle]) -> Result<TeamOut, CliError> {
        let nominals = self.plan.nominals();
        let world = |pts: &[[f64; 2]]| self.frame.trajectory_to_world(pts);
        let robots = self
            .members
            .iter()
            .zip(&self.file.robots)
            .zip(nominals.iter().zip(&self.run.robots))
            .zip(&self.plan.plans)
            .zip(vehicles)
            .map(|((((m, entry), (nominal, e)), p), v)| {
                Ok(RobotOut {
                    name: m.name.clone(),
                    generator: p.parts.generator.clone(),
                    met: e.met,
                    nominal: TrajectoryFile::new(
                        TrajectoryKind::Nominal,
                        entry.formula.clone(),
                        &world(nominal),
                        v.dt(),
                    )?,
                    executed: TrajectoryFile::new(
                        TrajectoryKind::Executed,
                        entry.formula.clone(),
                        &world(&e.executed),
                        v.dt(),
                    )?,
                })
            })
            .collect::<Result<Vec<_>, CliError>>()?;
        Ok(TeamOut {
            separation: self.file.separation,
            closest_nominal: self.closest(self.plan.closest),
            closest_executed: self.closest(self.run.closest),
            met: self.run.success,
            robots,
        })
    }

    /// The picture: each robot in its own colour on `maze`, the closest approach ringed.
    fn picture(&self, maze: &Maze) -> String {
        let nominals = self.plan.nominals();
        let drawn: Vec<TeamTrack<'_>> = self
            .members
            .iter()
            .zip(&nominals)
            .zip(&self.run.robots)
            .map(|((m, nom), e)| (m.name.as_str(), nom.as_slice(), e.executed.as_slice()))
            .collect();
        render_team_svg(maze, self.frame, "stl-zero team", &drawn, self.run.closest)
    }
}

fn on_fixed_map(
    planner: &TeamPlanner,
    maze: &stl_maze::Maze,
    members: &[TeamMember],
    planned: Option<TeamPlan>,
    robots: &[&dyn Robot],
    frame: &stl_maze::MapFrame,
) -> Result<(TeamPlan, TeamRun), CliError> {
    let plan = match planned {
        Some(p) => p,
        None => planner.plan(maze, members)?,
    };
    let separation = planner.config().separation;
    let run = plan.execute(maze, robots, separation, &Default::default())?;
    let rho = |e: &stl_plan::Execution| frame.to_world_distance(e.executed_robustness);
    let run = TeamRun {
        closest: run.closest,
        success: run.success,
        robots: run
            .runs
            .into_iter()
            .map(|e| RobotRun {
                verdict: match (e.success, e.collision) {
                    (true, _) => format!("executed ({}) rho {:>7.3}  MET", e.robot, rho(&e)),
                    (false, Some(s)) => format!("executed ({}) COLLIDES at step {s}", e.robot),
                    (false, None) => {
                        format!("executed ({}) rho {:>7.3}  NOT MET", e.robot, rho(&e))
                    }
                },
                met: e.success,
                executed: e.executed,
            })
            .collect(),
    };
    Ok((plan, run))
}

/// Plans the team on `maze` and runs it while the events in `path` change the map.
fn on_changing_map(
    planner: &TeamPlanner,
    maze: &stl_maze::Maze,
    members: &[TeamMember],
    robots: &[&dyn Robot],
    path: &std::path::Path,
    args: &TeamArgs,
) -> Result<(TeamPlan, TeamRun), CliError> {
    let events: MapEvents = read_json(path)?;
    let options = SimulateOptions {
        on_robot: args.on_robot.into(),
        ..Default::default()
    };
    let sim = simulate_team(planner, maze, members, &events, robots, &options)?;
    let verdict = |r: &stl_plan::Simulation| {
        let outcome = match &r.outcome {
            SimulationOutcome::Met => "MET".to_string(),
            SimulationOutcome::Stopped { step, .. } => format!("STOPPED at step {step}"),
            SimulationOutcome::Violated => "NOT MET".to_string(),
        };
        format!(
            "{} replan(s), {} step(s) in closed cells  {outcome}",
            r.replans.len(),
            r.blocked_steps.len()
        )
    };
    let run = TeamRun {
        closest: sim.closest,
        success: sim.success,
        robots: sim
            .runs
            .iter()
            .map(|r| RobotRun {
                verdict: verdict(r),
                met: matches!(r.outcome, SimulationOutcome::Met),
                executed: r.executed.clone(),
            })
            .collect(),
    };
    Ok((sim.plan, run))
}

/// `members` with the parts of `task`'s team formula each carries added to its formula (the
/// assignments printed), and the team's plan for the task; `members` as they are without one.
fn with_team_task(
    planner: &TeamPlanner,
    maze: &stl_maze::Maze,
    members: Vec<TeamMember>,
    task: &TeamTask,
    args: &TeamArgs,
) -> Result<(Vec<TeamMember>, Option<TeamPlan>), CliError> {
    if *task == TeamTask::default() {
        return Ok((members, None));
    }
    if args.events.is_some() && !task.exclusive.is_empty() {
        return Err(CliError::BadValue {
            flag: "events",
            value: args.robots.display().to_string(),
            problem: "has exclusive regions, which a team run on a changing map does not keep when it replans".into(),
        });
    }
    let planned = planner.plan_task(maze, &members, task)?;
    if !args.quiet {
        for a in &planned.assignments {
            let names: Vec<&str> = a.robots.iter().map(|&i| members[i].name.as_str()).collect();
            println!("team part {} -> {}", a.part, names.join(", "));
        }
    }
    let assigned = members
        .iter()
        .zip(&planned.plan.plans)
        .map(|(m, p)| TeamMember {
            formula: p.formula.clone(),
            ..m.clone()
        })
        .collect();
    Ok((assigned, Some(planned.plan)))
}
