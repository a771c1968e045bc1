//! Scaling measurements: planning time against map size and against the number of
//! disjunctions, robustness cost against signal length and window, each with its peak heap
//! memory; a table and a plot (SVG) per series.
//!
//! The measuring is here, the memory probe is the caller's (the command line counts its
//! allocations; [`NoProbe`] reports nothing), so that the library installs no global allocator.

use std::time::Instant;

use serde::Serialize;
use stl_core::{Formula, Monitor, MonitorOptions, NoRegions, Signal, Workspace};
use stl_maze::{Cell, Maze, perfect_maze, place_regions};
use stl_plan::Planner;

/// Peak heap memory of a stretch of work.
pub trait MemoryProbe {
    /// Starts a new stretch: the peak becomes the memory in use now.
    fn reset(&self);
    /// Bytes above the memory in use at the last `reset`, at the peak since then.
    fn peak_bytes(&self) -> u64;
}

/// A probe that measures nothing (peaks read 0).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoProbe;

impl MemoryProbe for NoProbe {
    fn reset(&self) {}
    fn peak_bytes(&self) -> u64 {
        0
    }
}

/// One measurement of a series.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScalePoint {
    /// The line it belongs to (a pipeline, an operator).
    pub line: String,
    /// The parameter: map side, number of disjunctions, signal length or window.
    pub x: f64,
    /// Median wall time of one run, microseconds.
    pub median_us: f64,
    /// The median per unit (nanoseconds per sample for robustness), when that is the measure.
    pub per_unit_ns: Option<f64>,
    /// Peak heap memory of one run, bytes (0 without a probe).
    pub peak_bytes: u64,
    /// What else a reader needs (the formula's horizon, whether the DNF was ranked lazily).
    pub note: String,
}

/// A series of measurements over one parameter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScaleSeries {
    /// File-name stem, e.g. `map-size`.
    pub name: String,
    /// What the plot's title says.
    pub title: String,
    /// The parameter's name.
    pub x_label: String,
    /// The measure's name (the plot's y axis).
    pub y_label: String,
    /// The measurements.
    pub points: Vec<ScalePoint>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Times `f` `repeats` times after one untimed warm-up run, whose peak memory is measured.
fn measure<T>(repeats: usize, probe: &dyn MemoryProbe, mut f: impl FnMut() -> T) -> (f64, u64) {
    probe.reset();
    std::hint::black_box(f());
    let peak = probe.peak_bytes();
    let times = (0..repeats.max(1))
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    (median(times), peak)
}

/// A braided `n x n` maze with regions A, B, C at least `n / 4` cells apart and a three-visit
/// sequence `F[0,t1] in(A) & F[0,t2] in(B) & F[0,t3] in(C)` whose windows are 1.5 times each
/// leg's BFS time at the nominal cruise plus 10 steps: the large-map task of the scaling series.
/// `None` when the generator cannot place the regions.
pub fn sequence_task(n: usize, seed: u64) -> Option<(Maze, [f64; 2], Formula)> {
    let mut maze = perfect_maze(n, n, 12.0, 0.25, seed).ok()?;
    let start = maze.free_cells().next()?;
    place_regions(&mut maze, 3, (n / 4) as u32, &[start], seed).ok()?;
    let cell = |name: &str| maze.region(name).map(|r| r.rect.min());
    let dist = |a: Cell, b: Cell| maze.bfs(a).ok().and_then(|r| r.distance(b));
    let (a, b, c) = (cell("A")?, cell("B")?, cell("C")?);
    // Cells of 12 m at the nominal 2 m/step: 6 steps per cell.
    let legs = [dist(start, a)?, dist(a, b)?, dist(b, c)?];
    let mut t = 0;
    let mut parts = Vec::new();
    for (leg, name) in legs.iter().zip(["A", "B", "C"]) {
        t += (*leg as usize * 6) * 3 / 2 + 10;
        parts.push(format!("F[0,{t}] in({name})"));
    }
    let formula = stl_core::parse(&parts.join(" & ")).ok()?;
    Some((maze.clone(), maze.centre_of(start), formula))
}

/// A 17 x 17 braided maze with five regions and a mission of `k` stages, each "the charger C,
/// or the bay of this stage" (`F[2i, 2i+T] (in(C) | in(X_i))`, `X_i` cycling over A, B, D, E,
/// `T` enough for the farthest region at the nominal cruise): `2^k` DNF branches.
pub fn either_or_task(k: usize, seed: u64) -> Option<(Maze, [f64; 2], Formula)> {
    let mut maze = perfect_maze(17, 17, 12.0, 0.25, seed).ok()?;
    let start = maze.free_cells().next()?;
    place_regions(&mut maze, 5, 3, &[start], seed).ok()?;
    let reach = maze.bfs(start).ok()?;
    let far = ["A", "B", "C", "D", "E"]
        .iter()
        .filter_map(|n| maze.region(n).and_then(|r| reach.region_cost(r)))
        .max()?;
    let window = far as usize * 6 * 3 / 2 + 10;
    let bays = ["A", "B", "D", "E"];
    let parts: Vec<String> = (0..k)
        .map(|i| {
            format!(
                "F[{},{}] (in(C) | in({}))",
                2 * i,
                2 * i + window,
                bays[i % 4]
            )
        })
        .collect();
    let formula = stl_core::parse(&parts.join(" & ")).ok()?;
    Some((maze.clone(), maze.centre_of(start), formula))
}

/// Planning time against map size: the [`sequence_task`] on `n x n` maps, for each named
/// planner, each point's note naming the task's horizon and the generator that made the plan
/// (or "no plan"). Sizes whose task cannot be generated are skipped.
pub fn map_size_series(
    planners: &[(&str, &Planner)],
    sizes: &[usize],
    repeats: usize,
    probe: &dyn MemoryProbe,
    tick: &dyn Fn(),
) -> ScaleSeries {
    let mut points = Vec::new();
    for &n in sizes {
        let Some((maze, start, formula)) = sequence_task(n, 3) else {
            continue;
        };
        for (line, planner) in planners {
            // The generator of the plan (the same every run: planning is seeded).
            let mut made_by = None;
            let (us, peak) = measure(repeats, probe, || {
                made_by = planner
                    .plan(&maze, start, &formula)
                    .ok()
                    .map(|p| p.parts.generator);
            });
            points.push(ScalePoint {
                line: (*line).to_string(),
                x: n as f64,
                median_us: us,
                per_unit_ns: None,
                peak_bytes: peak,
                note: format!(
                    "horizon {}, {}",
                    formula.horizon(),
                    made_by.as_deref().unwrap_or("no plan")
                ),
            });
            tick();
        }
    }
    ScaleSeries {
        name: "map-size".into(),
        title: "Planning time against map size (3-visit sequence, braided mazes)".into(),
        x_label: "map side (cells)".into(),
        y_label: "planning time (ms)".into(),
        points,
    }
}

/// Planning time against the number of two-way disjunctions ([`either_or_task`]).
pub fn disjunction_series(
    planners: &[(&str, &Planner)],
    counts: &[usize],
    repeats: usize,
    probe: &dyn MemoryProbe,
    tick: &dyn Fn(),
) -> ScaleSeries {
    let mut points = Vec::new();
    for &k in counts {
        let Some((maze, start, formula)) = either_or_task(k, 5) else {
            continue;
        };
        for (line, planner) in planners {
            let mut note = String::new();
            let (us, peak) = measure(repeats, probe, || {
                match planner.plan(&maze, start, &formula) {
                    Ok(p) => {
                        note = match p.ranking.lazy {
                            Some(l) => format!("ranked lazily, {} nodes", l.nodes),
                            None => format!("{} branches enumerated", p.ranking.order.len()),
                        }
                    }
                    Err(e) => note = format!("no plan: {e}"),
                }
            });
            points.push(ScalePoint {
                line: (*line).to_string(),
                x: k as f64,
                median_us: us,
                per_unit_ns: None,
                peak_bytes: peak,
                note,
            });
            tick();
        }
    }
    ScaleSeries {
        name: "disjunctions".into(),
        title: "Planning time against two-way disjunctions (17x17, 2^k branches)".into(),
        x_label: "disjunctions k".into(),
        y_label: "planning time (ms)".into(),
        points,
    }
}

/// A deterministic, non-monotone signal of `n` samples over `x` and `y` (a cheap hash).
pub fn hash_signal(n: usize) -> Signal {
    let x = (0..n)
        .map(|i| ((i as u64).wrapping_mul(2654435761) % 1000) as f64 / 100.0 - 5.0)
        .collect();
    let y = (0..n)
        .map(|i| ((i as u64).wrapping_mul(40503) % 997) as f64 / 100.0 - 5.0)
        .collect();
    Signal::new(vec!["x".into(), "y".into()], vec![x, y]).expect("two equal columns")
}

fn operator_formula(op: &str, w: usize) -> Formula {
    let text = match op {
        "G" => format!("G[0,{w}] x > 0"),
        "F" => format!("F[0,{w}] x > 0"),
        _ => format!("x > -4 U[0,{w}] y > 4"),
    };
    stl_core::parse(&text).expect("a formula")
}

/// Robustness cost per sample of `G`, `F` and `U` against the signal length (window 100) or the
/// window (`n = 10^6`), with a reused workspace; the peak is the memory of one evaluation with a
/// fresh workspace (the buffers it needs), the signal not counted.
pub fn robustness_series(
    by_window: bool,
    values: &[usize],
    repeats: usize,
    probe: &dyn MemoryProbe,
    tick: &dyn Fn(),
) -> ScaleSeries {
    let mut points = Vec::new();
    let fixed_signal = by_window.then(|| hash_signal(1_000_000));
    for &v in values {
        let (n, w) = if by_window { (1_000_000, v) } else { (v, 100) };
        if w >= n {
            continue;
        }
        let owned;
        let s = match &fixed_signal {
            Some(s) => s,
            None => {
                owned = hash_signal(n);
                &owned
            }
        };
        for op in ["G", "F", "U"] {
            let m = Monitor::new(
                &operator_formula(op, w),
                &NoRegions,
                MonitorOptions::default(),
            )
            .expect("no regions needed");
            probe.reset();
            let mut ws = Workspace::default();
            let _ = m.robustness_trace_with(s, &mut ws);
            let peak = probe.peak_bytes();
            let (us, _) = measure(repeats, &NoProbe, || {
                m.robustness_trace_with(s, &mut ws).map(|t| t[0]).ok()
            });
            points.push(ScalePoint {
                line: op.to_string(),
                x: v as f64,
                median_us: us,
                per_unit_ns: Some(us * 1e3 / n as f64),
                peak_bytes: peak,
                note: format!("n = {n}, window {w}"),
            });
            tick();
        }
    }
    let (name, title, x_label) = if by_window {
        (
            "robustness-window",
            "Robustness cost against the window (n = 10^6)",
            "window w (samples)",
        )
    } else {
        (
            "robustness-length",
            "Robustness cost against signal length (window 100)",
            "signal length n (samples)",
        )
    };
    ScaleSeries {
        name: name.into(),
        title: title.into(),
        x_label: x_label.into(),
        y_label: "ns per sample".into(),
        points,
    }
}

fn bytes(b: u64) -> String {
    match b {
        0 => "-".into(),
        b if b < 1 << 20 => format!("{:.1} KiB", b as f64 / 1024.0),
        b => format!("{:.1} MiB", b as f64 / (1 << 20) as f64),
    }
}

/// The series as a Markdown table: one row per point (the per-unit column only where the
/// series measures per unit).
pub fn scale_table(s: &ScaleSeries) -> String {
    let per_unit = s.points.iter().any(|p| p.per_unit_ns.is_some());
    let mut out = if per_unit {
        format!(
            "| {} | line | median | {} | peak heap | note |\n|---|---|---|---|---|---|\n",
            s.x_label, s.y_label
        )
    } else {
        format!(
            "| {} | line | {} | peak heap | note |\n|---|---|---|---|---|\n",
            s.x_label, s.y_label
        )
    };
    for p in &s.points {
        let unit = match p.per_unit_ns {
            Some(ns) if per_unit => format!(" {ns:.2} |"),
            _ if per_unit => " - |".to_string(),
            _ => String::new(),
        };
        out.push_str(&format!(
            "| {} | {} | {:.3} ms |{} {} | {} |\n",
            p.x,
            p.line,
            p.median_us / 1e3,
            unit,
            bytes(p.peak_bytes),
            p.note
        ));
    }
    out
}

/// The series as an SVG line plot, both axes logarithmic, one line per `line`.
pub fn scale_svg(s: &ScaleSeries) -> String {
    let pts: Vec<(f64, f64)> = s
        .points
        .iter()
        .map(|p| (p.x, plotted(p)))
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && y.is_finite())
        .collect();
    let plot = LogPlot::around(&pts);
    let (w, h) = (plot.w, plot.h);
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         font-family=\"DejaVu Sans, sans-serif\" font-size=\"12\">\n<rect width=\"{w}\" height=\"{h}\" \
         fill=\"white\"/>\n<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
        w / 2.0,
        s.title
    );
    svg.push_str(&plot.y_grid());
    svg.push_str(&plot.x_ticks(&pts));
    svg.push_str(&plot.axes(&s.x_label, &s.y_label));
    svg.push_str(&plot.lines(&s.points));
    svg.push_str("</svg>\n");
    svg
}

/// The value a point is plotted at: its per-unit figure where it has one, else its median in
/// milliseconds.
fn plotted(p: &ScalePoint) -> f64 {
    p.per_unit_ns.unwrap_or(p.median_us / 1e3)
}

/// A log-log plot's frame: its size, margins and the decades its axes span.
struct LogPlot {
    w: f64,
    h: f64,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    /// The x axis, log10 of its ends.
    lx: (f64, f64),
    /// The y axis, whole decades.
    ly: (f64, f64),
}

impl LogPlot {
    /// A 640 x 400 frame around the points `pts` (positive x and y): x from the least to the
    /// largest, y from the decade below the least to the one above the largest.
    fn around(pts: &[(f64, f64)]) -> Self {
        let decade = |v: f64, up: bool| {
            let l = v.log10();
            if up { l.ceil() } else { l.floor() }
        };
        let (x0, x1) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), (x, _)| {
            (a.min(*x), b.max(*x))
        });
        let (y0, y1) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), (_, y)| {
            (a.min(*y), b.max(*y))
        });
        LogPlot {
            w: 640.0,
            h: 400.0,
            left: 70.0,
            right: 130.0,
            top: 40.0,
            bottom: 50.0,
            lx: (x0.log10(), x1.log10().max(x0.log10() + 1e-9)),
            ly: (
                decade(y0, false),
                decade(y1, true).max(decade(y0, false) + 1.0),
            ),
        }
    }

    fn px(&self, x: f64) -> f64 {
        let (lx0, lx1) = self.lx;
        self.left + (x.log10() - lx0) / (lx1 - lx0) * (self.w - self.left - self.right)
    }

    fn py(&self, y: f64) -> f64 {
        let (ly0, ly1) = self.ly;
        self.h - self.bottom - (y.log10() - ly0) / (ly1 - ly0) * (self.h - self.top - self.bottom)
    }

    /// The decade grid on y with its labels, lighter lines at 2 and 5 times a decade where
    /// they fit.
    fn y_grid(&self) -> String {
        let (left, w, right) = (self.left, self.w, self.right);
        // A grid line at `v` with its label; `text` is the label's extra attributes.
        let line = |v: f64, stroke: &str, text: &str| {
            let y = self.py(v);
            format!(
                "<line x1=\"{left}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{stroke}\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\"{text}>{}</text>\n",
                w - right,
                left - 6.0,
                y + 4.0,
                trim(v)
            )
        };
        let mut svg = String::new();
        let (mut d, ly1) = self.ly;
        while d <= ly1 + 1e-9 {
            svg.push_str(&line(10f64.powf(d), "#ddd", ""));
            if d + 1.0 <= ly1 + 1e-9 {
                for m in [2.0, 5.0] {
                    svg.push_str(&line(m * 10f64.powf(d), "#f0f0f0", " fill=\"#777\""));
                }
            }
            d += 1.0;
        }
        svg
    }

    /// The measured x values of `pts` as ticks under the x axis.
    fn x_ticks(&self, pts: &[(f64, f64)]) -> String {
        let mut xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        xs.into_iter()
            .map(|x| {
                format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
                    self.px(x),
                    self.h - self.bottom + 16.0,
                    trim(x)
                )
            })
            .collect()
    }

    /// The two axes and their labels.
    fn axes(&self, x_label: &str, y_label: &str) -> String {
        let (w, h, left, right, top, bottom) =
            (self.w, self.h, self.left, self.right, self.top, self.bottom);
        format!(
            "<line x1=\"{left}\" y1=\"{b:.1}\" x2=\"{r:.1}\" y2=\"{b:.1}\" stroke=\"black\"/>\
             <line x1=\"{left}\" y1=\"{top}\" x2=\"{left}\" y2=\"{b:.1}\" stroke=\"black\"/>\n\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n\
             <text x=\"16\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {:.1})\">{}</text>\n",
            (left + w - right) / 2.0,
            h - 12.0,
            x_label,
            (top + h - bottom) / 2.0,
            (top + h - bottom) / 2.0,
            y_label,
            b = h - bottom,
            r = w - right,
        )
    }

    /// One polyline with dots per line of `points`, in the order the lines first appear, each
    /// in its colour with a legend entry on the right.
    fn lines(&self, points: &[ScalePoint]) -> String {
        let colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
        let mut seen: Vec<&str> = Vec::new();
        for p in points {
            if !seen.contains(&p.line.as_str()) {
                seen.push(&p.line);
            }
        }
        let (w, right, top) = (self.w, self.right, self.top);
        let mut svg = String::new();
        for (k, l) in seen.iter().enumerate() {
            let c = colours[k % colours.len()];
            let path: Vec<String> = points
                .iter()
                .filter(|p| p.line == *l && p.x > 0.0 && plotted(p) > 0.0)
                .map(|p| format!("{:.1},{:.1}", self.px(p.x), self.py(plotted(p))))
                .collect();
            svg.push_str(&format!(
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"/>\n",
                path.join(" ")
            ));
            for xy in &path {
                let (x, y) = xy.split_once(',').unwrap_or(("0", "0"));
                svg.push_str(&format!(
                    "<circle cx=\"{x}\" cy=\"{y}\" r=\"3\" fill=\"{c}\"/>\n"
                ));
            }
            let ly = top + 10.0 + 18.0 * k as f64;
            svg.push_str(&format!(
                "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{c}\" \
                 stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{l}</text>\n",
                w - right + 10.0,
                w - right + 30.0,
                w - right + 36.0,
                ly + 4.0
            ));
        }
        svg
    }
}

/// A number for a tick label: `1000`, `0.01`, `1e+06`.
fn trim(v: f64) -> String {
    if (1e-3..1e5).contains(&v) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    #[test]
    fn tick_labels() {
        assert_eq!(trim(1000.0), "1000");
        assert_eq!(trim(0.25), "0.25");
        assert_eq!(trim(1e6), "1e6");
    }
}
