use std::time::Instant;
fn main() {
    let t = Instant::now();
    let s = proto::Scenario::load("/tmp/wh.toml").unwrap();
    println!("load {:?}", t.elapsed());
    let t = Instant::now();
    let w = s.collision_world(0.5);
    println!("world {:?} obstacles {}", t.elapsed(), w.obstacles().len());
    let (g, _) = w.grid().unwrap();
    let t = Instant::now();
    let _ = g.distance_field();
    println!("edt {:?}", t.elapsed());
    let (a, b) = (map::Vector::new(-12.0, -20.0), map::Vector::new(12.0, 20.0));
    let t = Instant::now();
    let p = planner::grid::shortest_path(&w, a, b, None).unwrap();
    println!("grid {:?} pts {}", t.elapsed(), p.len());
    let t = Instant::now();
    let q = planner::visibility::tighten(&w, &p);
    println!("tighten {:?} pts {}", t.elapsed(), q.len());
}
