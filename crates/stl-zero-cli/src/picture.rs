//! Pictures of plans: the map, its regions, the nominal and executed trajectories and the
//! selected formula as the title, like the paper's Fig. 2.

use stl_maze::{MapFrame, Maze};

use stl_plan::{ClosestApproach, Execution, Plan};

use crate::error::CliError;

const WIDTH: f64 = 640.0;
const MARGIN: f64 = 20.0;
const TITLE: f64 = 44.0;
/// Room under the map for its extent in map metres.
const CAPTION: f64 = 16.0;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

const REGION_COLOURS: [&str; 6] = [
    "#4c9be8", "#f2a541", "#59b26a", "#c66ad1", "#e8574c", "#2bb3b1",
];

/// World to picture coordinates of a map's picture.
#[derive(Clone, Copy)]
struct View {
    scale: f64,
    height: f64,
}

impl View {
    fn of(maze: &Maze) -> Self {
        let [w, h] = maze.extent();
        View {
            scale: (WIDTH - 2.0 * MARGIN) / w.max(h),
            height: h,
        }
    }

    fn x(&self, v: f64) -> f64 {
        MARGIN + v * self.scale
    }

    fn y(&self, v: f64) -> f64 {
        TITLE + MARGIN + (self.height - v) * self.scale
    }

    fn polyline(&self, pts: &[[f64; 2]], style: &str) -> String {
        let coords: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", self.x(p[0]), self.y(p[1])))
            .collect();
        format!(
            "<polyline points=\"{}\" fill=\"none\" {style}/>\n",
            coords.join(" ")
        )
    }

    fn dot(&self, p: [f64; 2], r: f64, fill: &str) -> String {
        format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{r}\" fill=\"{fill}\" stroke=\"white\"/>\n",
            self.x(p[0]),
            self.y(p[1])
        )
    }
}

/// An SVG picture of `maze` with the plan's nominal trajectory (dashed), the executed one
/// (solid) and the start (a dot). World `y` points up, as in the paper's figures; the caption
/// gives the map's extent in map metres (`frame`), the subtitle the nominal and executed
/// `robustness` (map metres).
pub fn render_svg(
    maze: &Maze,
    frame: &MapFrame,
    plan: Option<&Plan>,
    execution: Option<&Execution>,
    title: &str,
    robustness: (f64, f64),
) -> String {
    let subtitle = match (plan, execution) {
        (Some(_), Some(e)) => Some(format!(
            "nominal rho {:.2} | executed ({}) rho {:.2} | {}",
            robustness.0,
            e.robot,
            robustness.1,
            if e.success { "success" } else { "failure" }
        )),
        _ => None,
    };
    let view = View::of(maze);
    let mut out = map_picture(maze, frame, title, subtitle.as_deref());
    if let Some(p) = plan {
        out.push_str(&view.polyline(
            &p.nominal,
            "stroke=\"#1f4fd1\" stroke-width=\"2\" stroke-dasharray=\"6 4\"",
        ));
    }
    if let Some(e) = execution {
        out.push_str(&view.polyline(&e.executed, "stroke=\"#d1421f\" stroke-width=\"2\""));
    }
    if let Some(first) = plan.and_then(|p| p.nominal.first()) {
        out.push_str(&view.dot(*first, 5.0, "#2a9d3a"));
    }
    out.push_str("</svg>\n");
    out
}

/// A closed-loop run on a changing map: the map after the last event, the cells the events
/// blocked (red cross) or freed (dashed outline), the reference the robot followed (dashed),
/// the executed path (solid), the start (green) and each replan point (orange: a new plan,
/// grey: the old plan kept, black: a stop).
pub fn render_simulation_svg(
    initial: &Maze,
    frame: &MapFrame,
    run: &stl_plan::Simulation,
    title: &str,
) -> String {
    let verdict = match &run.outcome {
        stl_plan::SimulationOutcome::Met => "met".to_string(),
        stl_plan::SimulationOutcome::Stopped { step, .. } => format!("stopped at step {step}"),
        stl_plan::SimulationOutcome::Violated => "violated".to_string(),
    };
    let subtitle = format!(
        "{} events | {} replans | {}",
        run.events.len(),
        run.replans.len(),
        verdict
    );
    let maze = &run.final_map;
    let view = View::of(maze);
    let mut out = map_picture(maze, frame, title, Some(&subtitle));
    let s = maze.cell_size() * view.scale;
    let half = maze.cell_size() / 2.0;
    for c in maze.cells() {
        let (was, is) = (initial.is_obstacle(c), maze.is_obstacle(c));
        if was == is {
            continue;
        }
        let [cx, cy] = maze.centre_of(c);
        let (x0, y0) = (view.x(cx - half), view.y(cy + half));
        if is {
            out.push_str(&format!(
                "<path d=\"M{x0:.1},{y0:.1} l{s:.1},{s:.1} M{:.1},{y0:.1} l-{s:.1},{s:.1}\" stroke=\"#e83a3a\" stroke-width=\"3\"/>\n",
                x0 + s
            ));
        } else {
            out.push_str(&format!(
                "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{s:.1}\" height=\"{s:.1}\" fill=\"none\" stroke=\"#3b3b3b\" stroke-dasharray=\"4 3\"/>\n"
            ));
        }
    }
    out.push_str(&view.polyline(
        &run.reference,
        "stroke=\"#1f4fd1\" stroke-width=\"1.5\" stroke-dasharray=\"6 4\"",
    ));
    out.push_str(&view.polyline(&run.executed, "stroke=\"#d1421f\" stroke-width=\"2\""));
    if let Some(first) = run.executed.first() {
        out.push_str(&view.dot(*first, 5.0, "#2a9d3a"));
    }
    for r in &run.replans {
        let p = run.executed[r.step.min(run.executed.len() - 1)];
        let colour = match r.result {
            stl_plan::ReplanResult::Planned { .. } => "#f28c28",
            stl_plan::ReplanResult::Kept { .. } => "#8a8a8a",
            stl_plan::ReplanResult::Stopped { .. } => "#111111",
        };
        out.push_str(&view.dot(p, 6.0, colour));
    }
    out.push_str("</svg>\n");
    out
}

/// The picture's frame, title, map cells and regions (the document is left open).
fn map_picture(maze: &Maze, frame: &MapFrame, title: &str, subtitle: Option<&str>) -> String {
    let [w, h] = maze.extent();
    let view = View::of(maze);
    let scale = view.scale;
    let (pw, ph) = (
        w * scale + 2.0 * MARGIN,
        h * scale + 2.0 * MARGIN + TITLE + CAPTION,
    );
    let x = |v: f64| view.x(v);
    let y = |v: f64| view.y(v);
    let s = maze.cell_size() * scale;
    let mut out = String::new();
    out.push_str(&format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{pw:.0}\" height=\"{ph:.0}\" viewBox=\"0 0 {pw:.1} {ph:.1}\" font-family=\"DejaVu Sans, sans-serif\">\n"
    ));
    out.push_str(&format!(
        "<rect width=\"{pw:.1}\" height=\"{ph:.1}\" fill=\"white\"/>\n"
    ));
    out.push_str(&format!(
        "<text x=\"{:.1}\" y=\"22\" font-size=\"14\" text-anchor=\"middle\">{}</text>\n",
        pw / 2.0,
        escape(title)
    ));
    if let Some(sub) = subtitle {
        out.push_str(&format!(
            "<text x=\"{:.1}\" y=\"38\" font-size=\"11\" text-anchor=\"middle\" fill=\"#555\">{}</text>\n",
            pw / 2.0,
            escape(sub)
        ));
    }
    out.push_str(&format!(
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#fafafa\" stroke=\"#333\"/>\n",
        x(0.0),
        y(h),
        w * scale,
        h * scale
    ));
    let (lo, hi) = (frame.to_world([0.0, 0.0]), frame.to_world([w, h]));
    out.push_str(&format!(
        "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"10\" fill=\"#555\">x {} .. {} m, y {} .. {} m (map frame)</text>\n",
        x(0.0),
        y(0.0) + 14.0,
        lo[0],
        hi[0],
        lo[1],
        hi[1]
    ));
    for c in maze.cells().filter(|c| maze.is_obstacle(*c)) {
        let [cx, cy] = maze.centre_of(c);
        let half = maze.cell_size() / 2.0;
        out.push_str(&format!(
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{s:.1}\" height=\"{s:.1}\" fill=\"#3b3b3b\"/>\n",
            x(cx - half),
            y(cy + half)
        ));
    }
    for (k, r) in maze.regions().iter().enumerate() {
        if let stl_core::Shape::Box { min, max } = maze.rect_shape(&r.rect) {
            let colour = REGION_COLOURS[k % REGION_COLOURS.len()];
            out.push_str(&format!(
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{colour}\" fill-opacity=\"0.35\" stroke=\"{colour}\"/>\n",
                x(min[0]),
                y(max[1]),
                (max[0] - min[0]) * scale,
                (max[1] - min[1]) * scale
            ));
            out.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{:.0}\" text-anchor=\"middle\" dominant-baseline=\"central\" fill=\"#222\">{}</text>\n",
                x((min[0] + max[0]) / 2.0),
                y((min[1] + max[1]) / 2.0),
                (s * 0.45).clamp(9.0, 28.0),
                escape(&r.name)
            ));
        }
    }
    out
}

/// Writes `svg` to `path`: rendered as PNG for a `.png` file, else as it is.
pub fn write_picture(path: &std::path::Path, svg: &str) -> Result<(), CliError> {
    let png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if png {
        crate::files::write_file(path, svg_to_png(svg)?)
    } else {
        crate::files::write_file(path, svg)
    }
}

/// Renders an SVG document to PNG bytes.
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, CliError> {
    let mut opt = resvg::usvg::Options::default();
    opt.fontdb_mut().load_system_fonts();
    let tree =
        resvg::usvg::Tree::from_str(svg, &opt).map_err(|e| CliError::Picture(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| CliError::Picture("empty picture".to_string()))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| CliError::Picture(e.to_string()))
}

/// One robot of a team picture: its name, nominal and executed trajectories.
pub type TeamTrack<'a> = (&'a str, &'a [[f64; 2]], &'a [[f64; 2]]);

/// The colours of a team's robots, in order (then again from the first).
const TEAM_COLOURS: [&str; 8] = [
    "#1f4fd1", "#d1421f", "#2a9d3a", "#9b30c8", "#d19a1f", "#1fa5b0", "#c81f78", "#6b6b6b",
];

/// A team's run on `maze`: each robot's executed path (solid) and start (dot) in its own
/// colour, its nominal path dashed, and the closest approach of any two robots marked (a ring
/// around each of the two positions, the distance in the subtitle, map metres).
pub fn render_team_svg(
    maze: &Maze,
    frame: &MapFrame,
    title: &str,
    robots: &[TeamTrack<'_>],
    closest: Option<ClosestApproach>,
) -> String {
    let subtitle = closest.map(|c| {
        format!(
            "{} robots | closest approach {:.2} m ({} and {}, step {})",
            robots.len(),
            frame.to_world_distance(c.distance),
            robots[c.robots[0]].0,
            robots[c.robots[1]].0,
            c.step
        )
    });
    let view = View::of(maze);
    let mut out = map_picture(maze, frame, title, subtitle.as_deref());
    for (k, (_, nominal, executed)) in robots.iter().enumerate() {
        let colour = TEAM_COLOURS[k % TEAM_COLOURS.len()];
        out.push_str(&view.polyline(
            nominal,
            &format!("stroke=\"{colour}\" stroke-width=\"1\" stroke-dasharray=\"4 4\""),
        ));
        out.push_str(&view.polyline(executed, &format!("stroke=\"{colour}\" stroke-width=\"2\"")));
        if let Some(first) = executed.first() {
            out.push_str(&view.dot(*first, 5.0, colour));
        }
    }
    if let Some(c) = closest {
        for k in c.robots {
            let path = robots[k].2;
            if let Some(p) = path.get(c.step).or(path.last()) {
                out.push_str(&format!(
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"9\" fill=\"none\" stroke=\"black\" stroke-width=\"2\"/>\n",
                    view.x(p[0]),
                    view.y(p[1])
                ));
            }
        }
    }
    out.push_str("</svg>\n");
    out
}
