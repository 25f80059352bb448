//! `run.svg`, in the style of the paper's Fig. 10: the static obstacles, each moving
//! obstacle's sweep (its path, dashed, and its outline at a few times), each robot's initial
//! global path (black, dashed) and the path it drove (coloured, solid).

use std::path::Path;

use map::figure::{colour, legend_and_present, map_chart};
use plotters::prelude::*;
use proto::{Point, Scenario};

use crate::FleetError;

/// Draws the run into `path` under `title`: `paths` holds, per robot, its id, its initial path and the
/// positions it drove; `until` is the fleet time the sweeps are drawn to.
///
/// # Errors
/// [`FleetError::Figure`] when the file cannot be written.
pub fn run_svg(
    path: &Path,
    title: &str,
    scenario: &Scenario,
    paths: &[(String, Vec<Point>, Vec<Point>)],
    until: f64,
) -> Result<(), FleetError> {
    let err = |e: String| FleetError::Figure {
        path: path.to_owned(),
        message: e,
    };
    let root = SVGBackend::new(path, (760, 760)).into_drawing_area();
    let obstacles: Vec<proto::Obstacle> = scenario.all_obstacles().cloned().collect();
    let mut chart = map_chart(&root, title, scenario.world.bounds, &obstacles).map_err(err)?;
    let area = chart.plotting_area().clone();
    let blue = RGBColor(31, 119, 180);
    for m in &scenario.moving {
        let sweep: Vec<(f64, f64)> = m.path.iter().map(|p| (p[0], p[1])).collect();
        if sweep.len() > 1 {
            chart
                .draw_series(DashedLineSeries::new(sweep, 6, 4, blue.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?;
        }
        // The outline every 10 s.
        let shots = ((until / 10.0).ceil() as usize).clamp(1, 60);
        for k in 0..=shots {
            let t = k as f64 * until / shots as f64;
            let outline = map::figure::outline(&m.shape_at(t));
            let mut closed = outline;
            if let Some(&first) = closed.first() {
                closed.push(first);
            }
            area.draw(&PathElement::new(closed, blue.mix(0.5).stroke_width(1)))
                .map_err(|e| err(e.to_string()))?;
        }
        if let Some(p) = m.path.first() {
            area.draw(&Text::new(
                m.id.clone(),
                (p[0] + 2.0, p[1] + 2.0),
                ("sans-serif", 16).into_font().color(&blue),
            ))
            .map_err(|e| err(e.to_string()))?;
        }
    }
    // Beyond a dozen robots a legend would cover the map: each robot's id is written at its
    // start instead.
    let legend = paths.len() <= LEGEND_ROBOTS;
    for (i, (id, initial, driven)) in paths.iter().enumerate() {
        let colour = colour(i);
        if initial.len() > 1 {
            chart
                .draw_series(DashedLineSeries::new(
                    initial.iter().map(|p| (p[0], p[1])),
                    5,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(e.to_string()))?;
        }
        let series = chart
            .draw_series(LineSeries::new(
                driven.iter().map(|p| (p[0], p[1])),
                colour.stroke_width(2),
            ))
            .map_err(|e| err(e.to_string()))?;
        if legend {
            series.label(id.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
        if let Some(robot) = scenario.robot(id) {
            if !legend {
                area.draw(&Text::new(
                    id.clone(),
                    (robot.start[0], robot.start[1]),
                    ("sans-serif", 10).into_font().color(&colour),
                ))
                .map_err(|e| err(e.to_string()))?;
            }
            for (p, filled) in [(robot.start, false), (robot.goal(), true)] {
                let style = if filled {
                    colour.filled()
                } else {
                    colour.stroke_width(2)
                };
                area.draw(&Circle::new((p[0], p[1]), 4, style))
                    .map_err(|e| err(e.to_string()))?;
            }
        }
    }
    if legend {
        legend_and_present(&mut chart, &root).map_err(err)
    } else {
        root.present().map_err(|e| err(e.to_string()))
    }
}

/// The most robots `run.svg` lists in a legend.
pub const LEGEND_ROBOTS: usize = 12;

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(n: usize) -> String {
        let scenario =
            proto::Scenario::from_toml(&crate::bench::lanes(n), "lanes.toml").expect("scenario");
        let paths: Vec<(String, Vec<Point>, Vec<Point>)> = scenario
            .robots
            .iter()
            .map(|r| {
                (
                    r.id.clone(),
                    vec![r.start, r.goal()],
                    vec![r.start, r.goal()],
                )
            })
            .collect();
        let file = std::env::temp_dir().join(format!("run-svg-{n}-{}.svg", std::process::id()));
        run_svg(&file, "t", &scenario, &paths, 10.0).expect("drawn");
        let svg = std::fs::read_to_string(&file).expect("svg");
        let _ = std::fs::remove_file(&file);
        svg
    }

    #[test]
    fn beyond_a_dozen_robots_ids_go_at_the_starts_not_in_a_legend() {
        // The legend's box is white at 0.8 opacity.
        let legend = r#"opacity="0.8""#;
        let few = draw(LEGEND_ROBOTS);
        assert!(few.contains(legend), "a legend");
        let many = draw(40);
        assert!(!many.contains(legend), "no legend");
        for i in 1..=40 {
            assert!(many.contains(&format!("\nr{i}\n")), "r{i} labelled");
        }
    }
}
