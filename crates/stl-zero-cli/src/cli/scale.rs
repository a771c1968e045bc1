//! `stl-zero scale`: the scaling series (map size, disjunctions, signal length, window) as
//! Markdown tables and SVG plots.

use std::path::PathBuf;

use clap::Args;
use stl_bench::scale::{
    ScaleSeries, disjunction_series, map_size_series, robustness_series, scale_svg, scale_table,
};
use stl_plan::{Pipeline, Planner};

use super::progress::bar;
use crate::error::CliError;
use crate::peak_alloc::ALLOCATOR;

/// Arguments of `stl-zero scale`.
#[derive(Args)]
pub struct ScaleArgs {
    /// Folder for the plots (`scale-<series>.svg`) and the points (`scale.json`).
    #[arg(long)]
    out: PathBuf,
    /// Timed runs per point (after one warm-up run, which is the one whose memory is measured).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Also time the default pipeline (learned times and Transformer with their fallbacks)
    /// beside the plain one, where this build has the learned models.
    #[arg(long)]
    with_default: bool,
    /// Smaller sizes and fewer points (a smoke run).
    #[arg(long)]
    quick: bool,
    /// Also write each plot as PNG.
    #[arg(long)]
    png: bool,
}

pub fn run(args: ScaleArgs) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out)?;
    let plain = Planner::plain();
    let default = if args.with_default {
        Some(super::plan::planner_parts(Pipeline::Learned, &Default::default())?.build())
    } else {
        None
    };
    let mut planners: Vec<(&str, &Planner)> = vec![("plain", &plain)];
    if let Some(d) = &default {
        planners.push(("default", d));
    }
    let (sizes, counts, lengths, windows): (&[usize], &[usize], &[usize], &[usize]) = if args.quick
    {
        (&[9, 17], &[1, 10], &[1_000, 10_000], &[10, 100])
    } else {
        (
            &[9, 17, 33, 65, 128, 256],
            &[1, 2, 5, 8, 10, 20, 30, 40],
            &[1_000, 10_000, 100_000, 1_000_000, 10_000_000],
            &[10, 100, 1_000, 10_000],
        )
    };
    let total = (sizes.len() + counts.len()) * planners.len() + 3 * (lengths.len() + windows.len());
    let pb = bar(total as u64, "points");
    let tick = || pb.inc(1);
    let series: Vec<ScaleSeries> = vec![
        map_size_series(&planners, sizes, args.repeats, &ALLOCATOR, &tick),
        disjunction_series(&planners, counts, args.repeats, &ALLOCATOR, &tick),
        robustness_series(false, lengths, args.repeats, &ALLOCATOR, &tick),
        robustness_series(true, windows, args.repeats, &ALLOCATOR, &tick),
    ];
    pb.finish_and_clear();
    for s in &series {
        let path = args.out.join(format!("scale-{}.svg", s.name));
        let svg = scale_svg(s);
        if args.png {
            std::fs::write(
                path.with_extension("png"),
                crate::picture::svg_to_png(&svg)?,
            )?;
        }
        std::fs::write(&path, svg)?;
        println!(
            "### {}\n\n{}\n![{}]({})\n",
            s.title,
            scale_table(s),
            s.name,
            path.display()
        );
    }
    std::fs::write(
        args.out.join("scale.json"),
        serde_json::to_string_pretty(&series)?,
    )?;
    Ok(())
}
