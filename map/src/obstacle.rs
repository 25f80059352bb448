//! [`Obstacle`]: the declarative shape of an obstacle, static or moving, as scenario files and
//! plan requests carry it, and its checked conversion into a solid.
//!
//! A static obstacle's coordinates are world coordinates. A moving obstacle's shape is given
//! around its reference point (the point that follows its path): a disc centred on it
//! (`center = [0, 0]`), or a polygon whose vertices are offsets from it; [`Obstacle::at`] puts
//! it in the world.

use serde::{Deserialize, Serialize};

use crate::shape::{ObstacleShape, polygon_defect};
use crate::{Point, to_vector};

/// A disc or a simple polygon.
///
/// In TOML and JSON it is internally tagged (`shape = "circle"`, `center`, `radius` or
/// `shape = "polygon"`, `points`); in bincode, which cannot read internally tagged enums, it is
/// externally tagged. [`serde::Serializer::is_human_readable`] tells the two apart.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// A disc.
    Circle {
        /// Centre `[x, y]`.
        center: Point,
        /// Radius, > 0.
        radius: f64,
    },
    /// A simple polygon, convex or concave, in either orientation.
    Polygon {
        /// Vertices `[[x, y], ...]`, at least three, not closed (the last joins the first).
        points: Vec<Point>,
    },
}

/// Why an [`Obstacle`] is not a valid solid: the field (`center`, `radius` or `points`) and
/// the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShapeDefect {
    /// The field of the obstacle.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl std::fmt::Display for ShapeDefect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ShapeDefect {}

impl Obstacle {
    /// The obstacle as a parry2d solid, checked: finite coordinates, a radius > 0, a simple
    /// polygon.
    ///
    /// # Errors
    /// [`ShapeDefect`] naming the field and the reason.
    ///
    /// # Example
    /// ```
    /// use map::{Obstacle, Vector};
    ///
    /// let disc = Obstacle::Circle { center: [5.0, 0.0], radius: 1.0 };
    /// assert_eq!(disc.solid().unwrap().distance_to_point(Vector::new(8.0, 0.0)), 2.0);
    /// let bad = Obstacle::Circle { center: [5.0, 0.0], radius: f64::NAN };
    /// assert_eq!(bad.solid().unwrap_err().field, "radius");
    /// ```
    pub fn solid(&self) -> Result<ObstacleShape, ShapeDefect> {
        match self {
            Obstacle::Circle { center, radius } => {
                if let Some(i) = center.iter().position(|v| !v.is_finite()) {
                    return Err(ShapeDefect {
                        field: "center",
                        reason: format!("element {i} is {}, not a finite number", center[i]),
                    });
                }
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err(ShapeDefect {
                        field: "radius",
                        reason: format!("must be a finite number > 0, got {radius}"),
                    });
                }
                Ok(ObstacleShape::circle(to_vector(*center), *radius))
            }
            Obstacle::Polygon { points } => {
                let pts: Vec<_> = points.iter().copied().map(to_vector).collect();
                let defect = |reason| ShapeDefect {
                    field: "points",
                    reason,
                };
                if let Some(reason) = polygon_defect(&pts) {
                    return Err(defect(reason));
                }
                ObstacleShape::polygon(&pts).ok_or_else(|| {
                    defect("the polygon cannot be triangulated (is it simple?)".to_owned())
                })
            }
        }
    }

    /// The obstacle as a parry2d solid; `None` only for an invalid one (see [`Obstacle::solid`]).
    pub fn shape(&self) -> Option<ObstacleShape> {
        self.solid().ok()
    }

    /// The obstacle moved by `offset`: a moving obstacle's shape placed at its reference point.
    pub fn at(&self, offset: Point) -> Obstacle {
        match self {
            Obstacle::Circle { center, radius } => Obstacle::Circle {
                center: [center[0] + offset[0], center[1] + offset[1]],
                radius: *radius,
            },
            Obstacle::Polygon { points } => Obstacle::Polygon {
                points: points
                    .iter()
                    .map(|p| [p[0] + offset[0], p[1] + offset[1]])
                    .collect(),
            },
        }
    }

    /// The radius of the smallest circle around the origin that holds the obstacle: what a
    /// sensor reports for a moving obstacle given around its reference point.
    pub fn bounding_radius(&self) -> f64 {
        match self {
            Obstacle::Circle { center, radius } => center[0].hypot(center[1]) + radius,
            Obstacle::Polygon { points } => {
                points.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max)
            }
        }
    }

    /// The outline as a closed list of points (circles as 72-gons), for drawing.
    pub fn outline(&self) -> Vec<Point> {
        match self {
            Obstacle::Circle { center, radius } => (0..72)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 72.0;
                    [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
                })
                .collect(),
            Obstacle::Polygon { points } => points.clone(),
        }
    }
}

/// The human-readable form of [`Obstacle`] (and its JSON schema).
#[derive(Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
enum TaggedObstacle {
    Circle { center: Point, radius: f64 },
    Polygon { points: Vec<Point> },
}

/// The binary form of [`Obstacle`].
#[derive(Serialize, Deserialize)]
enum CompactObstacle {
    Circle { center: Point, radius: f64 },
    Polygon { points: Vec<Point> },
}

impl schemars::JsonSchema for Obstacle {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Obstacle".into()
    }

    /// The schema of its JSON form: internally tagged by `shape`.
    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        TaggedObstacle::json_schema(generator)
    }
}

impl Serialize for Obstacle {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match (self, serializer.is_human_readable()) {
            (Obstacle::Circle { center, radius }, true) => TaggedObstacle::Circle {
                center: *center,
                radius: *radius,
            }
            .serialize(serializer),
            (Obstacle::Polygon { points }, true) => TaggedObstacle::Polygon {
                points: points.clone(),
            }
            .serialize(serializer),
            (Obstacle::Circle { center, radius }, false) => CompactObstacle::Circle {
                center: *center,
                radius: *radius,
            }
            .serialize(serializer),
            (Obstacle::Polygon { points }, false) => CompactObstacle::Polygon {
                points: points.clone(),
            }
            .serialize(serializer),
        }
    }
}

impl<'de> Deserialize<'de> for Obstacle {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(if deserializer.is_human_readable() {
            match TaggedObstacle::deserialize(deserializer)? {
                TaggedObstacle::Circle { center, radius } => Obstacle::Circle { center, radius },
                TaggedObstacle::Polygon { points } => Obstacle::Polygon { points },
            }
        } else {
            match CompactObstacle::deserialize(deserializer)? {
                CompactObstacle::Circle { center, radius } => Obstacle::Circle { center, radius },
                CompactObstacle::Polygon { points } => Obstacle::Polygon { points },
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defects_name_the_field() {
        let e = Obstacle::Circle {
            center: [f64::INFINITY, 0.0],
            radius: 1.0,
        }
        .solid()
        .unwrap_err();
        assert_eq!(e.field, "center");
        let e = Obstacle::Polygon {
            points: vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]],
        }
        .solid()
        .unwrap_err();
        assert!(
            e.field == "points" && e.reason.contains("not simple"),
            "{e}"
        );
    }

    #[test]
    fn a_moving_shape_is_placed_at_its_reference_point() {
        let tri = Obstacle::Polygon {
            points: vec![[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0]],
        };
        assert!((tri.bounding_radius() - 2f64.sqrt()).abs() < 1e-12);
        let placed = tri.at([10.0, 0.0]).solid().expect("valid");
        assert_eq!(placed.distance_to_point(to_vector([10.0, 0.0])), 0.0);
        let disc = Obstacle::Circle {
            center: [0.0, 0.0],
            radius: 2.0,
        };
        assert_eq!(disc.bounding_radius(), 2.0);
    }

    #[test]
    fn json_is_tagged_and_round_trips() {
        let o = Obstacle::Polygon {
            points: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
        };
        let text = serde_json::to_string(&o).expect("json");
        assert!(text.contains("\"shape\":\"polygon\""), "{text}");
        assert_eq!(serde_json::from_str::<Obstacle>(&text).expect("back"), o);
    }
}
