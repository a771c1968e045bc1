//! A real map in, a timed trajectory out: load a ROS map_server map (`map.yaml` and its PGM),
//! coarsen it to 1 m planning cells for a robot of 0.3 m, add named regions given in map metres,
//! plan with the plain pipeline, execute with the unicycle, and write the executed trajectory
//! as CSV (`t,x,y,vx,vy,heading`, map metres). Run: `cargo run --example ros_map [OUT.csv]`.

use stl_zero::dynamics::TimedTrajectory;
use stl_zero::maze::{CoarsenOptions, RegionsFile, load_ros_map};
use stl_zero::{DynamicsKind, Pipeline, Planner, Vehicle, parse};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/data");
    let grid = load_ros_map(format!("{data}/warehouse.yaml").as_ref())?;
    let (mut maze, frame) = grid.coarsen(&CoarsenOptions::new(1.0, 0.3))?;
    let regions: RegionsFile = serde_json::from_str(&std::fs::read_to_string(format!(
        "{data}/warehouse-regions.json"
    ))?)?;
    regions.apply(&mut maze, &frame)?;
    println!(
        "map: {} x {} pixels of {} m -> {} x {} cells of {} m, origin {:?}",
        grid.width(),
        grid.height(),
        grid.resolution(),
        maze.rows(),
        maze.cols(),
        frame.to_world_distance(maze.cell_size()),
        frame.origin()
    );

    // The start and the formula are in map metres, as the user's other tools see them; the
    // frame moves both into the grid's own frame for the planner.
    let start = frame.to_local([-1.5, -0.5]);
    // Steps of 0.5 s; planned as the planner's 12 m cells, a 1 m cell's nominal cruise is
    // 1/6 m per step.
    let formula = parse("F[0,200] in(pick) & F[200,500] in(C1) & G[0,500] (!in(hall) & x > -4.5)")?;
    let planner = Planner::for_pipeline(Pipeline::Plain)?;
    let plan = planner.plan(&maze, start, &frame.localise(&formula))?;
    let vehicle = Vehicle::new(DynamicsKind::Unicycle);
    let run = planner.execute(&plan, &maze, &vehicle)?;
    println!("branch: {}", frame.globalise(&plan.branch));
    println!(
        "executed ({}): robustness {:.3} m, collision-free {}, success {}",
        run.robot,
        frame.to_world_distance(run.executed_robustness),
        run.collision_free(),
        run.success
    );

    let timed =
        TimedTrajectory::from_positions(&frame.trajectory_to_world(&run.executed), vehicle.dt())?;
    let mut csv = String::from("t,x,y,vx,vy,heading\n");
    for s in timed.samples() {
        csv.push_str(&format!(
            "{},{},{},{},{},{}\n",
            s.t, s.x, s.y, s.vx, s.vy, s.heading
        ));
    }
    match std::env::args().nth(1) {
        Some(path) => {
            std::fs::write(&path, csv)?;
            println!(
                "wrote {path} ({} samples, dt {} s)",
                timed.samples().len(),
                timed.dt
            );
        }
        None => print!(
            "{}",
            csv.lines().take(4).collect::<Vec<_>>().join("\n") + "\n..."
        ),
    }
    println!();
    if run.success {
        Ok(())
    } else {
        Err("the executed run does not meet the formula".into())
    }
}
