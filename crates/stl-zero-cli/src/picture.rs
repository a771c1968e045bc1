//! Pictures of plans: the map, its regions, the nominal and executed trajectories and the
//! selected formula as the title, like the paper's Fig. 2.

use stl_maze::Maze;

use stl_plan::{Execution, Plan};

use crate::error::CliError;

const WIDTH: f64 = 640.0;
const MARGIN: f64 = 20.0;
const TITLE: f64 = 44.0;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

const REGION_COLOURS: [&str; 6] = [
    "#4c9be8", "#f2a541", "#59b26a", "#c66ad1", "#e8574c", "#2bb3b1",
];

/// An SVG picture of `maze` with the plan's nominal trajectory (dashed), the executed one
/// (solid) and the start (a dot). World `y` points up, as in the paper's figures.
pub fn render_svg(
    maze: &Maze,
    plan: Option<&Plan>,
    execution: Option<&Execution>,
    title: &str,
) -> String {
    let [w, h] = maze.extent();
    let scale = (WIDTH - 2.0 * MARGIN) / w.max(h);
    let (pw, ph) = (w * scale + 2.0 * MARGIN, h * scale + 2.0 * MARGIN + TITLE);
    let x = |v: f64| MARGIN + v * scale;
    let y = |v: f64| TITLE + MARGIN + (h - v) * scale;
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
    if let (Some(p), Some(e)) = (plan, execution) {
        out.push_str(&format!(
            "<text x=\"{:.1}\" y=\"38\" font-size=\"11\" text-anchor=\"middle\" fill=\"#555\">nominal rho {:.2} | executed ({}) rho {:.2} | {}</text>\n",
            pw / 2.0,
            p.nominal_robustness,
            e.robot,
            e.executed_robustness,
            if e.success { "success" } else { "failure" }
        ));
    }
    out.push_str(&format!(
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#fafafa\" stroke=\"#333\"/>\n",
        x(0.0),
        y(h),
        w * scale,
        h * scale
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
    let polyline = |pts: &[[f64; 2]], style: &str| {
        let coords: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.1},{:.1}", x(p[0]), y(p[1])))
            .collect();
        format!(
            "<polyline points=\"{}\" fill=\"none\" {style}/>\n",
            coords.join(" ")
        )
    };
    if let Some(p) = plan {
        out.push_str(&polyline(
            &p.nominal,
            "stroke=\"#1f4fd1\" stroke-width=\"2\" stroke-dasharray=\"6 4\"",
        ));
    }
    if let Some(e) = execution {
        out.push_str(&polyline(
            &e.executed,
            "stroke=\"#d1421f\" stroke-width=\"2\"",
        ));
    }
    if let Some(first) = plan.and_then(|p| p.nominal.first()) {
        out.push_str(&format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"5\" fill=\"#2a9d3a\" stroke=\"white\"/>\n",
            x(first[0]),
            y(first[1])
        ));
    }
    out.push_str("</svg>\n");
    out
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
