//! Figures of the map (feature `figure`): an SVG chart of the world with its static obstacles,
//! the one palette every figure of the fleet uses, and the legend.
//!
//! The planner's reports (Fig. 6) and the launcher's `run.svg` (Fig. 10) both start from
//! [`map_chart`] and end with [`legend_and_present`].

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::Obstacle;

/// The colours of paths, robots and algorithms, in order (cycled past the end).
pub const PALETTE: [RGBColor; 9] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
];

/// The fill of static obstacles.
pub const OBSTACLE_FILL: RGBColor = RGBColor(120, 160, 220);

/// The `i`-th colour of [`PALETTE`], cycling.
pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A chart of the scenario plane, drawn into an SVG.
pub type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The root drawing area of an SVG figure.
pub type Root<'b> = DrawingArea<SVGBackend<'b>, plotters::coord::Shift>;

/// A chart of the world `bounds` (`[xmin, ymin, xmax, ymax]`) under `title`, with axes and the
/// static `obstacles` drawn.
///
/// # Errors
/// The drawing backend's message.
pub fn map_chart<'a, 'b>(
    root: &'a Root<'b>,
    title: &str,
    bounds: [f64; 4],
    obstacles: &[Obstacle],
) -> Result<Chart<'a, 'b>, String> {
    let [x0, y0, x1, y1] = bounds;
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
    for o in obstacles {
        area.draw(&Polygon::new(outline(o), OBSTACLE_FILL.filled()))
            .map_err(|e| e.to_string())?;
    }
    Ok(chart)
}

/// The outline of an obstacle as plotters points.
pub fn outline(obstacle: &Obstacle) -> Vec<(f64, f64)> {
    obstacle
        .outline()
        .into_iter()
        .map(|p| (p[0], p[1]))
        .collect()
}

/// Draws the chart's legend and writes the file.
///
/// # Errors
/// The drawing backend's message.
pub fn legend_and_present<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    root: &Root<'b>,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}
