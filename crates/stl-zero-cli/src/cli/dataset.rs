//! `stl-zero dataset`: generate offline trajectory data.

use std::io::BufWriter;
use std::path::PathBuf;
use std::time::Instant;

use crate::error::CliError;
use clap::Args;
use stl_dynamics::{DatasetConfig, DynamicsKind, generate_dataset, write_dataset};

use super::progress::bar;
use super::values::DynamicsArg;

/// Arguments of `stl-zero dataset`.
#[derive(Args)]
pub struct DatasetArgs {
    /// Map sizes (square, cells), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "5,7,9,11,13,15")]
    sizes: Vec<usize>,
    /// Number of maps.
    #[arg(long, default_value_t = 200)]
    maps: usize,
    /// Trajectories per map.
    #[arg(long, default_value_t = 8)]
    trajectories: usize,
    /// Goals visited per trajectory.
    #[arg(long, default_value_t = 3)]
    goals: usize,
    /// Motion models, comma separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "di,uni")]
    dynamics: Vec<DynamicsArg>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Building floors (warehouses, office floors, halls) after the other maps.
    #[arg(long, default_value_t = 0)]
    buildings: usize,
    /// The sides a building floor draws its rows and columns from (cells, each at least 9),
    /// comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = DatasetConfig::default().building_sizes)]
    building_sizes: Vec<usize>,
    /// Output file.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: DatasetArgs) -> Result<(), CliError> {
    let dynamics: Vec<DynamicsKind> = args.dynamics.iter().map(|&d| d.into()).collect();
    let config = DatasetConfig {
        sizes: args.sizes,
        maps: args.maps,
        trajectories_per_map: args.trajectories,
        goals_per_trajectory: args.goals,
        dynamics,
        seed: args.seed,
        buildings: args.buildings,
        building_sizes: args.building_sizes,
        ..DatasetConfig::default()
    };
    let pb = bar((config.maps + config.buildings) as u64, "maps");
    let started = Instant::now();
    let data = generate_dataset(&config, |done, _| pb.set_position(done as u64))?;
    pb.finish_and_clear();
    let file = std::fs::File::create(&args.out)?;
    write_dataset(&data, BufWriter::new(file))?;
    let bytes = std::fs::metadata(&args.out)?.len();
    println!(
        "{} maps, {} trajectories, {} steps in {:.2} s -> {} ({} bytes)",
        data.maps.len(),
        data.trajectories.len(),
        data.steps(),
        started.elapsed().as_secs_f64(),
        args.out.display(),
        bytes
    );
    if let (Some(p99), Some(top)) = (data.observed_speed(0.99), data.observed_speed(1.0)) {
        println!(
            "executed speed: 99th percentile {p99:.2} m/step, fastest {top:.2} m/step (a planner's speed bound, `planner.speed_bound` of `--config`, comes from the data or by hand)"
        );
    }
    Ok(())
}
