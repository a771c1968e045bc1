//! The scaling series on small sizes: the tasks are what they say, the series measure what they
//! say, and the tables and plots show every point.

use std::cell::Cell;

use stl_bench::scale::{
    MemoryProbe, NoProbe, disjunction_series, either_or_task, map_size_series, robustness_series,
    scale_svg, scale_table, sequence_task,
};
use stl_plan::Planner;

/// A probe that reports a fixed peak and counts its resets.
struct Counting(Cell<usize>);

impl MemoryProbe for Counting {
    fn reset(&self) {
        self.0.set(self.0.get() + 1);
    }
    fn peak_bytes(&self) -> u64 {
        3 << 20
    }
}

#[test]
fn the_tasks_have_the_shapes_they_promise() {
    let (maze, _, f) = sequence_task(17, 3).unwrap();
    assert_eq!((maze.rows(), maze.cols()), (17, 17));
    assert_eq!(f.to_string().matches("F[0,").count(), 3);
    for k in [1, 3, 9] {
        let (_, _, f) = either_or_task(k, 5).unwrap();
        assert_eq!(stl_branch::branch_count(&f), 1 << k);
    }
}

#[test]
fn the_series_plan_every_point_and_draw_every_line() {
    let plain = Planner::plain();
    let probe = Counting(Cell::new(0));
    let ticks = Cell::new(0);
    let tick = || ticks.set(ticks.get() + 1);
    let sizes = map_size_series(&[("plain", &plain)], &[9, 17], 2, &probe, &tick);
    assert_eq!(sizes.points.len(), 2);
    assert!(
        sizes
            .points
            .iter()
            .all(|p| p.note.ends_with(", geometric") && !p.note.contains("no plan")),
        "{sizes:?}"
    );
    assert!(sizes.points.iter().all(|p| p.peak_bytes == 3 << 20));
    let ors = disjunction_series(&[("plain", &plain)], &[2, 12], 1, &probe, &tick);
    assert!(
        ors.points[0].note.contains("enumerated"),
        "{:?}",
        ors.points[0]
    );
    assert!(
        ors.points[1].note.contains("ranked lazily"),
        "{:?}",
        ors.points[1]
    );
    let rob = robustness_series(false, &[1000, 10_000], 2, &NoProbe, &tick);
    assert_eq!(rob.points.len(), 6);
    assert!(
        rob.points
            .iter()
            .all(|p| p.per_unit_ns.is_some_and(|ns| ns > 0.0))
    );
    assert_eq!(ticks.get(), 2 + 2 + 6);
    assert_eq!(probe.0.get(), 4);

    let table = scale_table(&rob);
    assert_eq!(table.lines().count(), 2 + 6);
    assert!(table.contains("| 1000 | U |"), "{table}");
    let svg = scale_svg(&rob);
    assert_eq!(svg.matches("<polyline").count(), 3);
    assert_eq!(svg.matches("<circle").count(), 6);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
}
