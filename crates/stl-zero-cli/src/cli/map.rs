//! `stl-zero map`: load a map as `plan` would, say what the planner sees, and write it as text,
//! JSON or a picture.

use std::path::PathBuf;

use clap::Args;

use super::plan::OutputArgs;
use crate::error::{CliError, Exit};
use crate::files::write_file;
use crate::map_file::MapArgs;
use crate::picture::render_svg;

/// Arguments of `stl-zero map`.
#[derive(Args)]
pub struct MapCommandArgs {
    #[command(flatten)]
    map: MapArgs,
    /// Write the planning grid as text (`#` obstacle, `.` free, row 0 first as text maps are, so
    /// it loads back with `--map`; regions are left out: `--json-out` keeps them).
    #[arg(long)]
    text: Option<PathBuf>,
    /// Write the planning grid with its regions as the JSON map form (which `--map` reads).
    #[arg(long)]
    json_out: Option<PathBuf>,
    #[command(flatten)]
    output: OutputArgs,
}

pub fn run(args: MapCommandArgs) -> Result<Exit, CliError> {
    let loaded = args.map.load()?;
    let (maze, frame) = (&loaded.maze, &loaded.frame);
    if !args.output.quiet {
        let (lo, hi) = (frame.to_world([0.0, 0.0]), frame.to_world(maze.extent()));
        println!(
            "grid:     {} rows x {} columns of {} m ({} m to the planner), {} cells free",
            maze.rows(),
            maze.cols(),
            frame.to_world_distance(maze.cell_size()),
            maze.cell_size(),
            maze.free_cells().count()
        );
        println!(
            "extent:   x {} .. {} m, y {} .. {} m (map frame)",
            lo[0], hi[0], lo[1], hi[1]
        );
        for r in maze.regions() {
            let lo = frame.to_world(maze.centre_of(r.rect.min()));
            let hi = frame.to_world(maze.centre_of(r.rect.max()));
            println!(
                "region:   {} ({}): {} cells, centres ({}, {}) .. ({}, {})",
                r.name,
                r.label,
                r.rect.cells().count(),
                lo[0],
                lo[1],
                hi[0],
                hi[1]
            );
        }
    }
    if let Some(path) = &args.text {
        let rows: Vec<String> = (0..maze.rows())
            .map(|i| {
                (0..maze.cols())
                    .map(|j| {
                        if maze.is_obstacle(stl_maze::Cell::new(i, j)) {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect();
        write_file(path, rows.join("\n") + "\n")?;
    }
    if let Some(path) = &args.json_out {
        write_file(path, serde_json::to_string(maze)? + "\n")?;
    }
    args.output
        .write_pictures(|| render_svg(maze, frame, None, None, "the planning grid", (0.0, 0.0)))?;
    Ok(Exit::Met)
}
