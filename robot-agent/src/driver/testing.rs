//! What the driver's tests share: scenarios, surroundings and driving robots together.

use super::*;

pub(crate) fn tracks(movers: &[Mover]) -> Around {
    Around {
        tracks: movers.to_vec(),
        robots: Vec::new(),
    }
}

pub(crate) fn peers(robots: Vec<Peer>) -> Around {
    Around {
        tracks: Vec::new(),
        robots,
    }
}

pub(crate) const OPEN: &str = r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[robots]]
id = "r1"
start = [10.0, 50.0]
goal = [90.0, 50.0]
speed = 2.0
"#;

pub(crate) fn open() -> (Scenario, Driver) {
    let s = Scenario::from_toml(OPEN, "open.toml").expect("valid");
    let d = Driver::new(&s.robots[0], &s, DriverSettings::default());
    (s, d)
}

/// Drives `drivers` together on straight paths to their goals, each seeing the others,
/// until all arrive or `until` seconds pass: the time and the smallest gap between two
/// robots' boundaries.
pub(crate) fn drive_together(drivers: &mut [Driver], until: f64) -> (f64, f64) {
    let (mut t, mut closest) = (0.0, f64::INFINITY);
    while t < until && !drivers.iter().all(Driver::arrived) {
        let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
        for d in drivers.iter_mut() {
            let others = all.iter().filter(|p| p.id != d.id).cloned().collect();
            simulate_tick(d, t, 0.1, &peers(others), true);
        }
        for (i, a) in drivers.iter().enumerate() {
            for b in &drivers[i + 1..] {
                let gap = (a.position() - b.position()).length() - a.radius - b.radius;
                closest = closest.min(gap);
            }
        }
        t += 0.1;
    }
    (t, closest)
}

/// A driver for each of `s`'s robots, on the straight path to its goal (which keeps 0.2).
pub(crate) fn straight_drivers(s: &Scenario) -> Vec<Driver> {
    s.robots
        .iter()
        .map(|r| {
            let mut d = Driver::new(r, s, DriverSettings::default());
            d.set_path(&[r.start, r.goal()], Some(0.2));
            d
        })
        .collect()
}

/// Asserts that every driver arrived and no two touched.
pub(crate) fn all_through(drivers: &[Driver], t: f64, closest: f64) {
    assert!(
        drivers.iter().all(Driver::arrived),
        "not all arrived after {t:.1} s: {:?}",
        drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
    );
    assert!(closest > 0.0, "they touched: {closest}");
}
