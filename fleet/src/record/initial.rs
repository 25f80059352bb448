//! The first row of the paper's Table 5: each robot's initial global path driven without
//! avoiding anything, and how close it would have come to each moving obstacle.

use std::collections::BTreeMap;

use proto::Scenario;
use proto::msg::Plan;

use crate::record::report::{Initial, InitialPath};

/// Lowers `map[id]` to `d`.
pub(crate) fn min_into(map: &mut BTreeMap<String, f64>, id: &str, d: f64) {
    match map.get_mut(id) {
        Some(e) => *e = e.min(d),
        None => {
            map.insert(id.to_owned(), d);
        }
    }
}

/// The initial paths `firsts` (robot id → its first plan) driven without avoiding for at most
/// `limit` seconds: per robot and per moving obstacle the smallest centre-to-boundary
/// distance, and per obstacle the smallest over the fleet.
pub fn initial_paths(scenario: &Scenario, firsts: &BTreeMap<&str, &Plan>, limit: f64) -> Initial {
    let mut initial = Initial {
        min_distance: BTreeMap::new(),
        robots: BTreeMap::new(),
    };
    let motions: Vec<_> = scenario.moving.iter().map(|m| m.motion()).collect();
    for (id, first) in firsts {
        let Some(robot) = scenario.robot(id) else {
            continue;
        };
        let driven = robot_agent::drive_without_avoiding(
            robot,
            scenario,
            &first.waypoints,
            first.min_clearance,
            limit,
        );
        let mut min = BTreeMap::new();
        for (stamp, p) in &driven {
            for (m, motion) in scenario.moving.iter().zip(&motions) {
                min_into(&mut min, &m.id, m.distance_with(motion, *p, *stamp));
            }
        }
        for (m, d) in &min {
            min_into(&mut initial.min_distance, m, *d);
        }
        initial.robots.insert(
            (*id).to_owned(),
            InitialPath {
                length: first.length,
                min_distance: min,
            },
        );
    }
    initial
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::{Method, PROTOCOL_VERSION};

    #[test]
    fn a_straight_path_through_a_standing_obstacle_touches_it() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"r1\"\nstart = [10.0, 50.0]\ngoal = [90.0, 50.0]\nspeed = 2.0\n\
             [[moving]]\nid = \"A\"\nradius = 2.0\npath = [[50.0, 50.0]]\nspeed = 0.0\n",
            "t.toml",
        )
        .expect("valid");
        let plan = Plan {
            version: PROTOCOL_VERSION,
            robot: "r1".into(),
            algorithm: proto::Algorithm::Isahs,
            method: Method::VisibilityGraph,
            seed: 1,
            waypoints: vec![[10.0, 50.0], [90.0, 50.0]],
            length: 80.0,
            length_raw: 80.0,
            cost: 72.0,
            feasible: true,
            iterations: 1,
            elapsed_ms: 0.0,
            min_clearance: None,
        };
        let firsts = BTreeMap::from([("r1", &plan)]);
        let initial = initial_paths(&scenario, &firsts, 100.0);
        let d = initial.robots["r1"].min_distance["A"];
        assert!(d <= -1.9, "through the centre of A: {d}");
        assert_eq!(initial.min_distance["A"], d);
        assert_eq!(initial.robots["r1"].length, 80.0);
    }
}
