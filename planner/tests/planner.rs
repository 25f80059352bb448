//! API tests of the planner: the complete planner's guarantees, determinism, and ISAHS against HS.

use map::CollisionWorld;
use parry2d_f64::math::Vector;
use planner::functions::Function;
use planner::optim::{self, Params, RunSetup};
use planner::path::PathModel;
use planner::plan::{self, PlanMode, PlanOptions};
use proto::msg::{Method, Plan};
use proto::{Algorithm, PlannerSettings, Scenario};

fn scenario(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(&path).expect("shipped scenario loads")
}

/// The first robot's start and goal, and how to plan.
struct Request {
    start: Vector,
    goal: Vector,
    options: PlanOptions,
}

fn request(s: &Scenario, settings: PlannerSettings, seed: u64, mode: PlanMode) -> Request {
    let r = &s.robots[0];
    Request {
        start: map::to_vector(r.start),
        goal: map::to_vector(r.goal()),
        options: PlanOptions {
            mode,
            ..PlanOptions::new(settings, seed)
        },
    }
}

fn go(world: &CollisionWorld, r: &Request) -> Result<Plan, planner::Error> {
    plan::plan(world, r.start, r.goal, &r.options).map(|p| p.plan)
}

fn quick() -> PlannerSettings {
    PlannerSettings {
        iterations: 3000,
        restarts: 2,
        ..PlannerSettings::default()
    }
}

fn all_free(world: &CollisionWorld, waypoints: &[[f64; 2]]) -> bool {
    waypoints
        .windows(2)
        .all(|w| world.segment_free(Vector::new(w[0][0], w[0][1]), Vector::new(w[1][0], w[1][1])))
}

#[test]
fn the_complete_planner_is_feasible_and_near_shortest_on_every_environment() {
    for env in ["env1", "env2", "env3"] {
        let s = scenario(env);
        let world = s.collision_world(0.0);
        let r = &s.robots[0];
        let (a, b) = (map::to_vector(r.start), map::to_vector(r.goal()));
        let shortest =
            PathModel::length(&plan::reference_shortest(&world, a, b).expect("a path exists"));
        for algorithm in Algorithm::ALL {
            for seed in 1..=3 {
                let settings = PlannerSettings {
                    algorithm,
                    ..quick()
                };
                let p = go(&world, &request(&s, settings, seed, PlanMode::Complete)).expect("plan");
                assert!(p.feasible, "{env} {algorithm} seed {seed}");
                assert!(
                    all_free(&world, &p.waypoints),
                    "{env} {algorithm}: feasible means collision-free"
                );
                assert_ne!(p.method, Method::Infeasible);
                assert!(
                    p.length <= shortest * 1.01,
                    "{env} {algorithm}: {} vs {shortest}",
                    p.length
                );
                assert_eq!(p.waypoints.first(), Some(&r.start));
                assert_eq!(p.waypoints.last(), Some(&r.goal()));
            }
        }
    }
}

#[test]
fn plans_are_reproducible_from_the_seed() {
    let s = scenario("env2");
    let world = s.collision_world(0.0);
    for mode in [PlanMode::Raw, PlanMode::Complete] {
        let a = go(&world, &request(&s, quick(), 7, mode)).expect("plan");
        let b = go(&world, &request(&s, quick(), 7, mode)).expect("plan");
        assert_eq!(a.waypoints, b.waypoints);
        assert_eq!(a.cost, b.cost);
        if mode == PlanMode::Raw {
            // A complete plan polishes the graph's path when there is one: its best is that
            // path's, whatever the seed of the restarts.
            let c = go(&world, &request(&s, quick(), 8, mode)).expect("plan");
            assert_ne!(a.cost, c.cost, "another seed explores differently");
        }
    }
}

#[test]
fn a_complete_plan_polishes_the_graphs_path_on_a_share_of_the_budget() {
    let s = scenario("env2");
    let world = s.collision_world(0.0);
    let raw = go(&world, &request(&s, quick(), 3, PlanMode::Raw)).expect("plan");
    assert_eq!(
        raw.iterations, 3000,
        "the paper's optimizer runs its whole T"
    );
    let complete = go(&world, &request(&s, quick(), 3, PlanMode::Complete)).expect("plan");
    // The graph found a path: each restart runs T / 36, and the plan is no longer than the
    // graph's path tightened.
    assert_eq!(complete.iterations, 3000 / 36);
    let graph = planner::visibility::shortest_path(
        &world,
        map::to_vector(s.robots[0].start),
        map::to_vector(s.robots[0].goal()),
        Default::default(),
    )
    .expect("a path");
    let tightened = planner::visibility::tighten(&world, &graph);
    assert!(complete.length <= planner::path::PathModel::length(&tightened) + 1e-9);
    assert!(complete.feasible && complete.length < raw.length);
}

#[test]
fn raw_plans_report_the_truth_about_collisions() {
    let s = scenario("env1");
    let world = s.collision_world(0.0);
    let settings = PlannerSettings {
        iterations: 200,
        ..quick()
    };
    for seed in 0..10 {
        let p = go(&world, &request(&s, settings.clone(), seed, PlanMode::Raw)).expect("plan");
        assert_eq!(p.feasible, all_free(&world, &p.waypoints), "seed {seed}");
        assert_eq!(
            p.method,
            if p.feasible {
                Method::Raw
            } else {
                Method::Infeasible
            }
        );
        assert_eq!(p.waypoints.len(), settings.key_points + 2);
        assert!((p.length - p.length_raw).abs() < 1e-9);
    }
}

#[test]
fn a_walled_in_goal_gives_an_infeasible_plan_not_a_false_claim() {
    let text = r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[obstacles]]
shape = "polygon"
points = [[-5.0, 50.0], [105.0, 50.0], [105.0, 55.0], [-5.0, 55.0]]
[[robots]]
id = "r1"
start = [10.0, 10.0]
goal = [90.0, 90.0]
"#;
    let s = Scenario::from_toml(text, "wall.toml").expect("valid");
    let world = s.collision_world(0.0);
    let p = go(&world, &request(&s, quick(), 1, PlanMode::Complete)).expect("plan");
    assert!(!p.feasible);
    assert_eq!(p.method, Method::Infeasible);
    assert!(!all_free(&world, &p.waypoints));
}

#[test]
fn blocked_end_points_are_errors() {
    let s = scenario("env3");
    let world = s.collision_world(0.0);
    let mut r = request(&s, quick(), 1, PlanMode::Complete);
    r.start = Vector::new(60.0, 55.0);
    assert!(matches!(
        go(&world, &r),
        Err(planner::Error::StartBlocked { .. })
    ));
    r.start = Vector::new(30.0, 30.0);
    r.goal = Vector::new(f64::NAN, 1.0);
    assert!(matches!(
        go(&world, &r),
        Err(planner::Error::GoalBlocked { .. })
    ));
    r.goal = Vector::new(300.0, 1.0);
    assert!(matches!(
        go(&world, &r),
        Err(planner::Error::GoalBlocked { .. })
    ));
}

#[test]
fn a_path_that_must_first_move_away_from_the_goal_is_found() {
    // A cup around the start opening away from the goal: outside the monotone model of eq. (1).
    let text = r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[obstacles]]
shape = "polygon"
points = [[20.0, 20.0], [80.0, 20.0], [80.0, 80.0], [20.0, 80.0], [20.0, 74.0], [74.0, 74.0], [74.0, 26.0], [20.0, 26.0]]
[[robots]]
id = "r1"
start = [60.0, 50.0]
goal = [95.0, 50.0]
"#;
    let s = Scenario::from_toml(text, "cup.toml").expect("valid");
    let world = s.collision_world(0.0);
    let p = go(&world, &request(&s, quick(), 1, PlanMode::Complete)).expect("plan");
    assert!(p.feasible && all_free(&world, &p.waypoints));
    assert_eq!(p.method, Method::VisibilityGraph);
}

#[test]
fn a_robot_radius_keeps_the_path_clear() {
    let s = scenario("env3");
    let world = s.collision_world(2.0);
    let p = go(&world, &request(&s, quick(), 1, PlanMode::Complete)).expect("plan");
    assert!(p.feasible);
    for w in p.waypoints.windows(2) {
        for k in 0..=50 {
            let t = k as f64 / 50.0;
            let q = Vector::new(
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            );
            assert!(
                world.clearance(q) >= 2.0 - 1e-6,
                "{q:?} is {} from an obstacle",
                world.clearance(q)
            );
        }
    }
}

#[test]
fn isahs_beats_hs_on_sphere() {
    let sphere = Function::Sphere.objective(10);
    let mean = |a: Algorithm| {
        (0..5)
            .map(|seed| {
                let opts = RunSetup {
                    iterations: 90_000,
                    population: 60,
                    seed,
                    curve_stride: 0,
                    initial: &[],
                    deadline: None,
                };
                optim::run(&Params::paper(a), &sphere, &opts).best_f
            })
            .sum::<f64>()
            / 5.0
    };
    let (isahs, hs) = (mean(Algorithm::Isahs), mean(Algorithm::Hs));
    assert!(
        isahs < 1e-100,
        "ISAHS reaches the paper's magnitude: {isahs:e}"
    );
    assert!(isahs < hs * 1e-50, "{isahs:e} vs {hs:e}");
}

#[test]
fn isahs_beats_hs_on_env1() {
    let s = scenario("env1");
    let world = s.collision_world(0.0);
    let mean = |algorithm: Algorithm| {
        let settings = PlannerSettings {
            algorithm,
            ..PlannerSettings::default()
        };
        (1..=10)
            .map(|seed| {
                go(&world, &request(&s, settings.clone(), seed, PlanMode::Raw))
                    .expect("plan")
                    .cost
            })
            .sum::<f64>()
            / 10.0
    };
    let (isahs, hs) = (mean(Algorithm::Isahs), mean(Algorithm::Hs));
    assert!(isahs < hs, "mean f: ISAHS {isahs} vs HS {hs}");
}

#[test]
fn a_passed_deadline_stops_the_plan_and_none_changes_nothing() {
    let s = scenario("env2");
    let world = s.collision_world(0.0);
    let mut r = request(&s, quick(), 5, PlanMode::Complete);
    let free = go(&world, &r).expect("plan");
    // A deadline far ahead: the same plan as with none.
    r.options.deadline = Some(std::time::Instant::now() + std::time::Duration::from_secs(3600));
    let mut ahead = go(&world, &r).expect("plan");
    ahead.elapsed_ms = free.elapsed_ms;
    assert_eq!(ahead, free);
    // A deadline already passed: an error, for the complete planner and the raw optimizer.
    r.options.deadline = Some(std::time::Instant::now());
    for mode in [PlanMode::Complete, PlanMode::Raw] {
        r.options.mode = mode;
        assert!(
            matches!(go(&world, &r), Err(planner::Error::DeadlineExceeded { .. })),
            "{mode:?}"
        );
    }
}

/// A wall across a 100 × 100 world with a gap of `gap` at y = 50, a robot of radius 0.5
/// crossing it from (20, 30) to (80, 90): the straight line meets the wall.
fn gap_world(gap: f64) -> Scenario {
    let (lo, hi) = (50.0 - gap / 2.0, 50.0 + gap / 2.0);
    let text = format!(
        "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
         [[obstacles]]\nshape = \"polygon\"\npoints = [[48.0, 0.0], [52.0, 0.0], [52.0, {lo}], [48.0, {lo}]]\n\
         [[obstacles]]\nshape = \"polygon\"\npoints = [[48.0, {hi}], [52.0, {hi}], [52.0, 100.0], [48.0, 100.0]]\n\
         [[robots]]\nid = \"r\"\nstart = [20.0, 30.0]\ngoal = [80.0, 90.0]\nradius = 0.5\n"
    );
    Scenario::from_toml(&text, "gap.toml").expect("valid")
}

fn with_clearance(s: &Scenario, clearance: f64) -> Plan {
    let r = request(s, quick(), 3, PlanMode::Complete);
    let world_for = |m: f64| s.collision_world(0.5 + m);
    plan::plan_with_clearance(world_for, clearance, r.start, r.goal, &r.options)
        .expect("plans")
        .plan
}

fn path_clearance(s: &Scenario, plan: &Plan) -> f64 {
    let pts: Vec<Vector> = plan.waypoints.iter().copied().map(map::to_vector).collect();
    s.collision_world(0.0).path_clearance(&pts) - 0.5
}

#[test]
fn the_clearance_is_kept_where_the_gap_allows_it() {
    // A gap of 10: the robot's centre has 10 - 2 · (0.5 + 1) = 7 of room at clearance 1.
    let s = gap_world(10.0);
    let p = with_clearance(&s, 1.0);
    assert!(p.feasible);
    assert_eq!(p.min_clearance, Some(1.0));
    let kept = path_clearance(&s, &p);
    assert!(kept >= 1.0 - 1e-6, "the path keeps {kept}");
    // The same map at clearance 0: a path along the corners, shorter.
    let tight = with_clearance(&s, 0.0);
    assert_eq!(tight.min_clearance, Some(0.0));
    assert!(tight.length < p.length, "{} vs {}", tight.length, p.length);
    assert!(path_clearance(&s, &tight) < 0.5);
}

#[test]
fn a_narrower_gap_gets_a_smaller_margin_and_says_so() {
    // A gap of 3: at clearance 1 the robot needs 3 (touching counts); any margin under 1
    // passes, and the plan takes the widest the halvings find (1 - 1/32), through the
    // gap's middle.
    let s = gap_world(3.0);
    let p = with_clearance(&s, 1.0);
    assert!(p.feasible, "{p:?}");
    assert_eq!(p.min_clearance, Some(0.96875), "the widest margin found");
    assert!(path_clearance(&s, &p) >= 0.96875 - 1e-6);
    // A gap of 1.2 leaves 0.1 beyond the radius on each side: 3/32 of it.
    let s = gap_world(1.2);
    let p = with_clearance(&s, 1.0);
    assert!(p.feasible);
    assert_eq!(p.min_clearance, Some(0.09375));
    assert!(path_clearance(&s, &p) >= 0.09375 - 1e-6);
    // A gap of 1.02: under 1/32 to spare, the radius alone.
    let s = gap_world(1.02);
    let p = with_clearance(&s, 1.0);
    assert!(p.feasible);
    assert_eq!(p.min_clearance, Some(0.0));
    // Closed: no feasible path at any margin, and the plan says 0.
    let s = gap_world(0.8);
    let p = with_clearance(&s, 1.0);
    assert!(!p.feasible);
}

#[test]
fn a_start_close_to_a_wall_falls_back_instead_of_failing() {
    // The start 0.9 from the wall (boundary 0.4 from it): free for the radius, not at
    // clearance 1 or 0.5; the plan keeps the widest margin under 0.4 the halvings find.
    let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
         [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 40.0], [60.0, 40.0], [60.0, 60.0], [40.0, 60.0]]\n\
         [[robots]]\nid = \"r\"\nstart = [39.1, 50.0]\ngoal = [10.0, 90.0]\nradius = 0.5\n";
    let s = Scenario::from_toml(text, "wall.toml").expect("valid");
    let p = with_clearance(&s, 1.0);
    assert!(p.feasible);
    assert_eq!(p.min_clearance, Some(0.375));
}

/// On Nav2's depot map (a SLAM map): random connected pairs are planned feasibly, never touch
/// a blocked cell (checked on the grid, with the robot's radius) and are no longer than an
/// 8-connected grid A* path on the map inflated by radius + clearance. The full run is
/// `planner bench map`.
#[test]
fn paths_on_a_slam_map_touch_no_blocked_cell_and_beat_grid_a_star() {
    let map = concat!(env!("CARGO_MANIFEST_DIR"), "/../maps/depot.yaml");
    let text = format!("[map]\nimage = {map:?}\n[planner]\nclearance = 0.2\n");
    let scenario = proto::Scenario::from_toml(&text, "depot-bench.toml").expect("the depot map");
    let cfg = planner::experiments::MapBench {
        pairs: 12,
        seed: 5,
        radius: 0.3,
        clearance: 0.2,
        min_length: 2.0,
    };
    let rows = planner::experiments::bench_map(&cfg, &scenario).expect("a map");
    assert_eq!(rows.len(), 12);
    for r in &rows {
        assert!(r.feasible, "{r:?}");
        assert!(!r.touches, "{r:?}");
        assert!(r.length <= r.grid_length + 1e-9, "{r:?}");
    }
}
