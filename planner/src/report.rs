//! SVG pictures: an environment with its obstacles and the best path of each algorithm
//! (Fig. 6 left), and the convergence curves (Fig. 5 / Fig. 6 right).

use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use proto::{Obstacle, Scenario};

use crate::Error;
use crate::experiments::PathRow;

const COLOURS: [RGBColor; 5] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

fn report_error(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Report {
        path: path.to_owned(),
        message,
    }
}

/// A chart of the scenario plane, drawn into an SVG.
pub type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart of `scenario`'s world under `title`, with axes and the static obstacles drawn.
///
/// # Errors
/// The drawing backend's message.
pub fn map_chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    title: &str,
    scenario: &Scenario,
) -> Result<Chart<'a, 'b>, String> {
    let [x0, y0, x1, y1] = scenario.world.bounds;
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .draw()
        .map_err(|e| e.to_string())?;
    let area = chart.plotting_area().clone();
    for o in &scenario.obstacles {
        area.draw(&Polygon::new(outline(o), RGBColor(120, 160, 220).filled()))
            .map_err(|e| e.to_string())?;
    }
    Ok(chart)
}

/// Draws the legend and writes the file.
fn finish<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    root: &DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    err: &impl Fn(String) -> Error,
) -> Result<(), Error> {
    legend_and_present(chart, root).map_err(err)
}

/// Draws the chart's legend and writes the file.
///
/// # Errors
/// The drawing backend's message.
pub fn legend_and_present<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    root: &DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// The outline of an obstacle as a closed list of points (circles as 72-gons).
pub fn outline(obstacle: &Obstacle) -> Vec<(f64, f64)> {
    match obstacle {
        Obstacle::Circle { center, radius } => (0..72)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 72.0;
                (center[0] + radius * a.cos(), center[1] + radius * a.sin())
            })
            .collect(),
        Obstacle::Polygon { points } => points.iter().map(|p| (p[0], p[1])).collect(),
    }
}

/// Draws `scenario`'s obstacles, start and goal, and each row's best path into `path`.
///
/// # Errors
/// [`Error::Report`] when the file cannot be written.
pub fn environment_svg(path: &Path, scenario: &Scenario, rows: &[PathRow]) -> Result<(), Error> {
    let err = report_error(path);
    let root = SVGBackend::new(path, (720, 720)).into_drawing_area();
    let title = rows
        .first()
        .map(|r| r.environment.clone())
        .unwrap_or_default();
    let mut chart = map_chart(
        &root,
        &format!("{title}: best path of each algorithm"),
        scenario,
    )
    .map_err(&err)?;
    let area = chart.plotting_area().clone();
    for (i, r) in rows.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                r.best_path.iter().map(|p| (p[0], p[1])),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(format!("{} (f = {:.2})", r.algorithm, r.best))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    if let Some(robot) = scenario.robots.first() {
        for (p, label) in [(robot.start, "S"), (robot.goal, "G")] {
            area.draw(&Circle::new((p[0], p[1]), 5, BLACK.filled()))
                .map_err(|e| err(e.to_string()))?;
            area.draw(&Text::new(
                label,
                (p[0] + 3.0, p[1] + 3.0),
                ("sans-serif", 16),
            ))
            .map_err(|e| err(e.to_string()))?;
        }
    }
    finish(&mut chart, &root, &err)
}

/// Plots each row's convergence curve (best f against evaluations) into `path`.
///
/// # Errors
/// [`Error::Report`] when the file cannot be written.
pub fn convergence_svg(path: &Path, title: &str, rows: &[PathRow]) -> Result<(), Error> {
    let err = report_error(path);
    let max_x = rows
        .iter()
        .flat_map(|r| r.curve.last().map(|p| p.evaluations))
        .max()
        .unwrap_or(1) as f64;
    let finals: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.curve.last().map(|p| p.best))
        .collect();
    let lo = finals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo * 0.98, (hi * 1.6).max(lo * 1.2))
    } else {
        (0.0, 1.0)
    };
    let root = SVGBackend::new(path, (800, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{title}: convergence (best f of the best run)"),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..max_x, lo..hi)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("evaluations")
        .y_desc("f")
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, r) in rows.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                r.curve
                    .iter()
                    .map(|p| (p.evaluations as f64, p.best.min(hi))),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(r.algorithm.name())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    finish(&mut chart, &root, &err)
}
