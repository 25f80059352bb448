//! SVG pictures: an environment with its obstacles and the best path of each algorithm
//! (Fig. 6 left), and the convergence curves (Fig. 5 / Fig. 6 right).

use std::path::Path;

use map::figure::{Chart, colour, legend_and_present, map_chart};
use plotters::prelude::*;
use proto::Scenario;

use crate::Error;
use crate::experiments::PathRow;

fn report_error(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Report {
        path: path.to_owned(),
        message,
    }
}

/// Draws the legend and writes the file.
fn finish<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    root: &map::figure::Root<'b>,
    err: &impl Fn(String) -> Error,
) -> Result<(), Error> {
    legend_and_present(chart, root).map_err(err)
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
    let obstacles: Vec<proto::Obstacle> = scenario.all_obstacles().cloned().collect();
    let mut chart = map_chart(
        &root,
        &format!("{title}: best path of each algorithm"),
        scenario.world.bounds,
        &obstacles,
    )
    .map_err(&err)?;
    let area = chart.plotting_area().clone();
    for (i, r) in rows.iter().enumerate() {
        let colour = colour(i);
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
        for (p, label) in [(robot.start, "S"), (robot.goal(), "G")] {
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
        let colour = colour(i);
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
