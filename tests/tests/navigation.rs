//! Navigation smoke tests of the whole fleet: seeded random episodes of the project's
//! generator (`fleet scenario random`), the antipodal circle of 16 robots and the doorway
//! swap. Every robot arrives, with no contact of any kind and without touching a static
//! obstacle. The full benchmark (500 episodes, circles up to 100) is `fleet bench nav`.

use std::process::Command;

use serde_json::Value;
use tests::launcher::{num, run_ok};
use tests::{TempDir, binary, unique_namespace};

/// Asserts every robot of `report` arrived, no contact happened and no robot touched a
/// static obstacle (its boundary stayed at a distance > 0).
fn clean(report: &Value, name: &str) {
    let robots = report["robots"].as_array().expect("robots");
    for r in robots {
        assert_eq!(
            r["arrived"], true,
            "{name}: {} did not arrive: {report:#}",
            r["id"]
        );
        if let Some(c) = r["min_clearance_driven"].as_f64() {
            assert!(
                c > 0.0,
                "{name}: {} touched a static obstacle ({c})",
                r["id"]
            );
        }
    }
    let contacts = report["contacts"].as_array().expect("contacts");
    assert!(contacts.is_empty(), "{name}: contacts {contacts:?}");
    assert_eq!(report["success"], true, "{name}");
}

#[test]
fn ten_seeded_random_episodes_arrive_without_a_contact() {
    let dir = TempDir::new("nav-random");
    for seed in 1..=10u64 {
        let out = Command::new(binary("fleet", "fleet"))
            .args(["scenario", "random", "--seed", &seed.to_string()])
            .output()
            .expect("fleet scenario runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let file = dir.0.join(format!("random-{seed}.toml"));
        std::fs::write(&file, &out.stdout).expect("scenario written");
        let run = dir.0.join(format!("run-{seed}"));
        let ns = unique_namespace(&format!("nav{seed}"));
        let report = run_ok(file.to_str().expect("utf-8 path"), &run, &ns, &[]);
        clean(&report, &format!("seed {seed}"));
    }
}

#[test]
fn sixteen_robots_on_a_circle_all_cross_it() {
    let dir = TempDir::new("nav-circle");
    let ns = unique_namespace("circle");
    let report = run_ok(
        "scenarios/circle-16.toml",
        &dir.0.join("run"),
        &ns,
        &["--robots-per-agent", "8"],
    );
    clean(&report, "circle-16");
    // The symmetric meeting dissolves quickly: the last robot within 1.5 times the
    // straight-line time (the circle's diameter, 160, at speed 2).
    assert!(num(&report["fleet_time"]) <= 1.5 * 80.0, "{report:#}");
}

#[test]
fn two_groups_swap_sides_through_one_doorway() {
    let dir = TempDir::new("nav-doorway");
    let ns = unique_namespace("doorway");
    let report = run_ok("scenarios/doorway.toml", &dir.0.join("run"), &ns, &[]);
    clean(&report, "doorway");
}

/// On Nav2's warehouse map (a SLAM map, map_server YAML + PGM): 8 robots on random connected
/// pairs arrive, and no state of any touches a blocked cell of the grid itself (checked cell
/// by cell here, not against the rectangles the fleet plans on).
#[test]
fn a_fleet_on_a_warehouse_map_arrives_without_touching_a_blocked_cell() {
    let dir = TempDir::new("warehouse");
    let out = dir.0.join("run");
    let r = run_ok(
        "scenarios/warehouse-8.toml",
        &out,
        &unique_namespace("wh"),
        &[],
    );
    clean(&r, "warehouse-8");
    let scenario =
        proto::Scenario::load(tests::workspace_root().join("scenarios/warehouse-8.toml"))
            .expect("the scenario");
    let grid = scenario.loaded.grid.clone().expect("a map");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory");
    let mut states = 0;
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let radius = scenario.robot(f[1]).expect("a robot").radius;
        let p = map::Vector::new(f[2].parse().expect("x"), f[3].parse().expect("y"));
        assert!(
            !grid.disc_touches(p, radius),
            "{line} touches a blocked cell"
        );
        states += 1;
    }
    assert!(states > 1000, "{states} states");
}
