//! The fleet as a 3D scene in Foxglove's well-known schemas: what a recording writes beside the
//! bus channels (`fleet run --record`, `fleet record`) and what the live view serves
//! (`--foxglove`), so that a run shows in Foxglove's 3D panel with no set-up.
//!
//! [`Scene`] turns the bus's messages into scene messages, all in the fixed frame
//! [`MAP_FRAME`] (the scenario's plane, z up):
//!
//! | topic | schema | from | what |
//! |---|---|---|---|
//! | [`MAP_TOPIC`] | `foxglove.SceneUpdate` | the scenario, again every [`MAP_EVERY`] s of fleet time | static obstacles (filled), the world's bounds |
//! | [`MOVERS_TOPIC`] | `foxglove.SceneUpdate` | `truth` | each moving obstacle in its true shape |
//! | [`TRACKS_TOPIC`] | `foxglove.SceneUpdate` | `tracks` | each track: its disc, a velocity arrow, its id |
//! | [`ROBOTS_TOPIC`] | `foxglove.SceneUpdate` | `robots/<id>/state`, one update a tick | each robot: footprint, heading arrow, id and mode, and the arc Morphin chose (eq. 8) while it avoids |
//! | `/robots/<id>/path` | `foxglove.PosesInFrame` | `robots/<id>/path` | the robot's global path, again after each replan |
//! | [`TF_TOPIC`] | `foxglove.FrameTransforms` | `robots/<id>/state`, one message a tick | `map` → `<id>` (position and heading) |
//!
//! The messages are protobuf-encoded, with Foxglove's own schemas (from the `foxglove`
//! crate). Every scene message is stamped with the wall-clock receive time of the bus message
//! it came from, the log time of the recording, so transforms and entities line up with
//! playback; the fleet-time stamp is in each entity's metadata (`stamp`).
//!
//! Tracks and movers are sent whole each time: an update first deletes every entity of its
//! topic, so a track that ended disappears.

use std::collections::{BTreeMap, HashMap};

use foxglove::Encode;
use foxglove::messages::{
    ArrowPrimitive, Color, CylinderPrimitive, FrameTransform, FrameTransforms, KeyValuePair,
    LinePrimitive, Point3, Pose, PosesInFrame, Quaternion, SceneEntity, SceneEntityDeletion,
    SceneUpdate, TextPrimitive, Timestamp, TriangleListPrimitive, Vector3, line_primitive,
    scene_entity_deletion,
};
use map::Obstacle;
use proto::codec::{self, WireEncoding};
use proto::keys::Topic;
use proto::msg::{GroundTruth, Plan, RobotMode, RobotState, TrackBatch};
use proto::scenario::Scenario;

/// The fixed frame: the scenario's plane.
pub const MAP_FRAME: &str = "map";
/// Static obstacles and the world's bounds.
pub const MAP_TOPIC: &str = "/scene/map";
/// Moving obstacles as they really are.
pub const MOVERS_TOPIC: &str = "/scene/movers";
/// The tracker's tracks.
pub const TRACKS_TOPIC: &str = "/scene/tracks";
/// The robots.
pub const ROBOTS_TOPIC: &str = "/scene/robots";
/// `map` → each robot.
pub const TF_TOPIC: &str = "/tf";
/// How often, in fleet seconds, the map is sent again (a viewer that joins late, a seek).
pub const MAP_EVERY: f64 = 1.0;

/// The height of the drawn solids (the plane is 2D).
const HEIGHT: f64 = 0.5;

/// The schema of a scene message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SceneSchema {
    /// `foxglove.SceneUpdate`.
    SceneUpdate,
    /// `foxglove.PosesInFrame`.
    PosesInFrame,
    /// `foxglove.FrameTransforms`.
    FrameTransforms,
}

impl SceneSchema {
    /// The schema (name, encoding `protobuf`, the file descriptor set).
    pub fn schema(self) -> foxglove::Schema {
        let schema = match self {
            SceneSchema::SceneUpdate => SceneUpdate::get_schema(),
            SceneSchema::PosesInFrame => PosesInFrame::get_schema(),
            SceneSchema::FrameTransforms => FrameTransforms::get_schema(),
        };
        // The foxglove crate has a schema for each of its well-known messages.
        schema.unwrap_or_else(|| foxglove::Schema::new(self.name(), "", Vec::new()))
    }

    /// The schema's name, e.g. `foxglove.SceneUpdate`.
    pub fn name(self) -> &'static str {
        match self {
            SceneSchema::SceneUpdate => "foxglove.SceneUpdate",
            SceneSchema::PosesInFrame => "foxglove.PosesInFrame",
            SceneSchema::FrameTransforms => "foxglove.FrameTransforms",
        }
    }
}

/// One scene message, encoded.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneMessage {
    /// Its topic.
    pub topic: String,
    /// Its schema.
    pub schema: SceneSchema,
    /// The protobuf message.
    pub data: Vec<u8>,
    /// Its log time: nanoseconds since the Unix epoch, wall clock.
    pub log_time: u64,
}

fn encoded<M: Encode>(topic: &str, schema: SceneSchema, m: &M, log_time: u64) -> SceneMessage {
    let mut data = Vec::with_capacity(m.encoded_len().unwrap_or(256));
    // Encoding into a growing Vec cannot run out of room.
    let _ = m.encode(&mut data);
    SceneMessage {
        topic: topic.to_owned(),
        schema,
        data,
        log_time,
    }
}

/// The scene of one fleet, updated message by message.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The map's entities (from the scenario; the bounds, the static obstacles).
    map: Vec<SceneEntity>,
    /// Moving obstacles' shapes around their reference points, by id.
    movers: HashMap<String, Obstacle>,
    /// Robot radii by id, for states that do not carry one.
    radii: HashMap<String, f64>,
    /// Robot colours by id (the order of the scenario, then of first appearance).
    colours: HashMap<String, usize>,
    /// Fleet time the map was last sent, if ever.
    map_sent: Option<f64>,
    /// The robots' entities and transforms not sent yet, by id (one per robot and tick).
    robots: BTreeMap<String, (SceneEntity, FrameTransform)>,
}

fn timestamp(log_time: u64) -> Option<Timestamp> {
    let sec = u32::try_from(log_time / 1_000_000_000).unwrap_or(u32::MAX);
    Some(Timestamp::new(sec, (log_time % 1_000_000_000) as u32))
}

fn colour(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

fn robot_colour(i: usize, a: f64) -> Option<Color> {
    let c = map::figure::colour(i);
    colour(
        f64::from(c.0) / 255.0,
        f64::from(c.1) / 255.0,
        f64::from(c.2) / 255.0,
        a,
    )
}

fn point(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

/// A pose at `(x, y, z)` turned `yaw` radians about z.
fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: (yaw / 2.0).sin(),
            w: (yaw / 2.0).cos(),
        }),
    })
}

fn disc(x: f64, y: f64, radius: f64, height: f64, color: Option<Color>) -> CylinderPrimitive {
    let d = 2.0 * radius.max(0.05);
    CylinderPrimitive {
        pose: pose(x, y, height / 2.0, 0.0),
        size: Some(Vector3 {
            x: d,
            y: d,
            z: height,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color,
    }
}

fn arrow(
    x: f64,
    y: f64,
    yaw: f64,
    length: f64,
    width: f64,
    color: Option<Color>,
) -> ArrowPrimitive {
    let head = (length * 0.3).min(width * 3.0);
    ArrowPrimitive {
        pose: pose(x, y, HEIGHT + 0.05, yaw),
        shaft_length: (length - head).max(0.0),
        shaft_diameter: width,
        head_length: head,
        head_diameter: width * 2.5,
        color,
    }
}

fn label(x: f64, y: f64, text: String) -> TextPrimitive {
    TextPrimitive {
        pose: pose(x, y, HEIGHT + 1.0, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: colour(1.0, 1.0, 1.0, 1.0),
        text,
    }
}

fn line(
    kind: line_primitive::Type,
    points: Vec<Point3>,
    thickness: f64,
    color: Option<Color>,
) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: pose(0.0, 0.0, 0.0, 0.0),
        thickness,
        scale_invariant: false,
        points,
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn entity(id: String, log_time: u64, stamp: Option<f64>) -> SceneEntity {
    SceneEntity {
        timestamp: timestamp(log_time),
        frame_id: MAP_FRAME.to_owned(),
        id,
        lifetime: None,
        frame_locked: false,
        metadata: stamp
            .map(|s| KeyValuePair {
                key: "stamp".to_owned(),
                value: format!("{s}"),
            })
            .into_iter()
            .collect(),
        ..SceneEntity::default()
    }
}

/// An obstacle (world coordinates) drawn into `e`: a disc, or a filled polygon with its
/// outline.
fn draw_obstacle(e: &mut SceneEntity, obstacle: &Obstacle, color: Option<Color>) {
    match obstacle {
        Obstacle::Circle { center, radius } => {
            e.cylinders
                .push(disc(center[0], center[1], *radius, HEIGHT, color));
        }
        Obstacle::Polygon { points } => {
            if let Some(shape) = obstacle.shape() {
                let triangles = shape
                    .triangles()
                    .iter()
                    .flat_map(|t| t.iter().map(|v| point(v.x, v.y, 0.0)))
                    .collect();
                e.triangles.push(TriangleListPrimitive {
                    pose: pose(0.0, 0.0, 0.0, 0.0),
                    points: triangles,
                    color,
                    ..TriangleListPrimitive::default()
                });
            }
            let outline = points.iter().map(|p| point(p[0], p[1], 0.01)).collect();
            e.lines.push(line(
                line_primitive::Type::LineLoop,
                outline,
                0.2,
                colour(0.1, 0.1, 0.1, 1.0),
            ));
        }
    }
}

fn delete_all(log_time: u64) -> SceneEntityDeletion {
    SceneEntityDeletion {
        timestamp: timestamp(log_time),
        r#type: scene_entity_deletion::Type::All as i32,
        id: String::new(),
    }
}

fn mode_colour(mode: RobotMode) -> Option<Color> {
    match mode {
        RobotMode::Avoiding => colour(1.0, 0.45, 0.0, 1.0),
        RobotMode::EarlyWarning => colour(1.0, 0.85, 0.0, 1.0),
        RobotMode::Stopped => colour(0.9, 0.0, 0.0, 1.0),
        RobotMode::Arrived => colour(0.0, 0.8, 0.2, 1.0),
        RobotMode::Yielding => colour(0.6, 0.3, 1.0, 1.0),
        RobotMode::Idle | RobotMode::Following => colour(1.0, 1.0, 1.0, 1.0),
    }
}

impl Scene {
    /// The scene of `scenario`'s fleet; without one (recording a fleet whose scenario is not
    /// at hand) there is no map, movers are drawn as discs and robots by the radius they send.
    pub fn new(scenario: Option<&Scenario>) -> Scene {
        let mut scene = Scene {
            map: Vec::new(),
            movers: HashMap::new(),
            radii: HashMap::new(),
            colours: HashMap::new(),
            map_sent: None,
            robots: BTreeMap::new(),
        };
        let Some(s) = scenario else {
            return scene;
        };
        let [x0, y0, x1, y1] = s.world.bounds;
        let mut bounds = entity("bounds".to_owned(), 0, None);
        let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)];
        bounds.lines.push(line(
            line_primitive::Type::LineLoop,
            corners.iter().map(|&(x, y)| point(x, y, 0.0)).collect(),
            0.3,
            colour(0.6, 0.6, 0.6, 1.0),
        ));
        scene.map.push(bounds);
        for (i, o) in s.obstacles.iter().enumerate() {
            let mut e = entity(format!("obstacle:{i}"), 0, None);
            draw_obstacle(&mut e, o, colour(0.47, 0.63, 0.86, 1.0));
            scene.map.push(e);
        }
        if !s.loaded.obstacles.is_empty() {
            // The map's blocked cells: one entity of many rectangles.
            let mut e = entity("map:blocked".to_owned(), 0, None);
            for o in s.loaded.obstacles.iter() {
                draw_obstacle(&mut e, o, colour(0.3, 0.3, 0.3, 1.0));
            }
            scene.map.push(e);
        }
        for m in &s.moving {
            scene.movers.insert(m.id.clone(), m.shape.clone());
        }
        for (i, r) in s.robots.iter().enumerate() {
            scene.radii.insert(r.id.clone(), r.radius);
            scene.colours.insert(r.id.clone(), i);
        }
        scene
    }

    /// The scene messages that a bus message on `key` (of topic `topic`) gives; none for a
    /// payload that does not decode (the recorder counts those).
    pub fn update(
        &mut self,
        topic: Topic,
        key: &str,
        payload: &[u8],
        encoding: WireEncoding,
        log_time: u64,
    ) -> Vec<SceneMessage> {
        match topic {
            Topic::Clock => match codec::decode::<proto::msg::Clock>(payload, encoding) {
                Ok(c) => {
                    let mut out = self.flush(log_time);
                    out.extend(self.map_if_due(c.stamp, log_time));
                    out
                }
                Err(_) => Vec::new(),
            },
            Topic::Truth => match codec::decode::<GroundTruth>(payload, encoding) {
                Ok(t) => vec![self.movers(&t, log_time)],
                Err(_) => Vec::new(),
            },
            Topic::Tracks => match codec::decode::<TrackBatch>(payload, encoding) {
                Ok(t) => vec![tracks(&t, log_time)],
                Err(_) => Vec::new(),
            },
            Topic::RobotState => match codec::decode::<RobotState>(payload, encoding) {
                Ok(s) => self.robot(&s, log_time),
                Err(_) => Vec::new(),
            },
            Topic::RobotPath => match codec::decode::<Plan>(payload, encoding) {
                Ok(p) => vec![path(key, &p, log_time)],
                Err(_) => Vec::new(),
            },
            Topic::Detections | Topic::PlanExchange | Topic::RobotCmd | Topic::RobotOdom => {
                Vec::new()
            }
        }
    }

    /// The map, if it has not been sent for [`MAP_EVERY`] fleet seconds (or ever).
    pub fn map_if_due(&mut self, stamp: f64, log_time: u64) -> Vec<SceneMessage> {
        if self.map.is_empty() || self.map_sent.is_some_and(|t| (stamp - t).abs() < MAP_EVERY) {
            return Vec::new();
        }
        self.map_sent = Some(stamp);
        vec![self.map_now(log_time)]
    }

    /// The map as it is, stamped `log_time` (empty without a scenario).
    pub fn map_now(&self, log_time: u64) -> SceneMessage {
        let entities = self
            .map
            .iter()
            .map(|e| SceneEntity {
                timestamp: timestamp(log_time),
                ..e.clone()
            })
            .collect();
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities,
        };
        encoded(MAP_TOPIC, SceneSchema::SceneUpdate, &update, log_time)
    }

    fn movers(&self, truth: &GroundTruth, log_time: u64) -> SceneMessage {
        let entities = truth
            .obstacles
            .iter()
            .map(|o| {
                let mut e = entity(format!("mover:{}", o.id), log_time, Some(truth.stamp));
                let shape = match self.movers.get(&o.id) {
                    Some(shape) => shape.at(o.position),
                    None => Obstacle::Circle {
                        center: o.position,
                        radius: o.radius,
                    },
                };
                draw_obstacle(&mut e, &shape, colour(0.85, 0.2, 0.2, 0.8));
                e
            })
            .collect();
        let update = SceneUpdate {
            deletions: vec![delete_all(log_time)],
            entities,
        };
        encoded(MOVERS_TOPIC, SceneSchema::SceneUpdate, &update, log_time)
    }

    fn robot(&mut self, s: &RobotState, log_time: u64) -> Vec<SceneMessage> {
        let next = self.colours.len();
        let index = *self.colours.entry(s.robot.clone()).or_insert(next);
        let radius = if s.radius > 0.0 {
            s.radius
        } else {
            self.radii.get(&s.robot).copied().unwrap_or(0.5)
        };
        let [x, y] = s.position;
        let mut e = entity(s.robot.clone(), log_time, Some(s.stamp));
        e.metadata.push(KeyValuePair {
            key: "mode".to_owned(),
            value: s.mode.as_str().to_owned(),
        });
        e.cylinders
            .push(disc(x, y, radius, HEIGHT, robot_colour(index, 0.9)));
        let length = (2.0 * radius).max(1.0);
        e.arrows.push(arrow(
            x,
            y,
            s.heading,
            length,
            (radius * 0.3).max(0.1),
            mode_colour(s.mode),
        ));
        e.texts
            .push(label(x, y, format!("{} {}", s.robot, s.mode.as_str())));
        if let Some([ax, ay]) = s.arc {
            e.lines.push(line(
                line_primitive::Type::LineStrip,
                vec![point(x, y, HEIGHT), point(ax, ay, HEIGHT)],
                0.25,
                mode_colour(RobotMode::Avoiding),
            ));
        }
        let tf = FrameTransform {
            timestamp: timestamp(log_time),
            parent_frame_id: MAP_FRAME.to_owned(),
            child_frame_id: s.robot.clone(),
            translation: Some(Vector3 { x, y, z: 0.0 }),
            rotation: pose(0.0, 0.0, 0.0, s.heading).and_then(|p| p.orientation),
        };
        // A robot's second state before a tick: the tick's states are complete (or there is
        // no clock on the keys heard).
        let out = if self.robots.contains_key(&s.robot) {
            self.flush(log_time)
        } else {
            Vec::new()
        };
        self.robots.insert(s.robot.clone(), (e, tf));
        out
    }

    /// The robots' states heard since the last flush, as one `SceneUpdate` and one
    /// `FrameTransforms` logged at `log_time`; nothing when there are none. A clock tick
    /// flushes them (the states of a tick come between two ticks), and so does the end of a
    /// recording.
    pub fn flush(&mut self, log_time: u64) -> Vec<SceneMessage> {
        if self.robots.is_empty() {
            return Vec::new();
        }
        let (entities, transforms) = std::mem::take(&mut self.robots).into_values().unzip();
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities,
        };
        vec![
            encoded(ROBOTS_TOPIC, SceneSchema::SceneUpdate, &update, log_time),
            encoded(
                TF_TOPIC,
                SceneSchema::FrameTransforms,
                &FrameTransforms { transforms },
                log_time,
            ),
        ]
    }
}

fn tracks(batch: &TrackBatch, log_time: u64) -> SceneMessage {
    let entities = batch
        .tracks
        .iter()
        .map(|t| {
            let [x, y] = t.position;
            let mut e = entity(format!("track:{}", t.id), log_time, Some(batch.stamp));
            e.cylinders.push(disc(
                x,
                y,
                t.radius,
                HEIGHT * 0.5,
                colour(0.95, 0.6, 0.1, 0.5),
            ));
            let [vx, vy] = t.velocity;
            let speed = vx.hypot(vy);
            if speed > 1e-6 {
                // One second ahead: where the track will be.
                e.arrows.push(arrow(
                    x,
                    y,
                    vy.atan2(vx),
                    speed,
                    0.15,
                    colour(0.95, 0.6, 0.1, 1.0),
                ));
            }
            e.texts.push(label(x, y, format!("track {}", t.id)));
            e
        })
        .collect();
    let update = SceneUpdate {
        deletions: vec![delete_all(log_time)],
        entities,
    };
    encoded(TRACKS_TOPIC, SceneSchema::SceneUpdate, &update, log_time)
}

/// The scene topic of robot `robot`'s global path: `/robots/<robot>/path`.
pub fn path_topic(robot: &str) -> String {
    format!("/robots/{robot}/path")
}

fn path(key: &str, plan: &Plan, log_time: u64) -> SceneMessage {
    let robot = if plan.robot.is_empty() {
        key.rsplit('/').nth(1).unwrap_or_default()
    } else {
        &plan.robot
    };
    let w = &plan.waypoints;
    let poses = w
        .iter()
        .enumerate()
        .map(|(i, p)| {
            // Each pose faces the next key point (the last, the one before it).
            let (a, b) = match (w.get(i + 1), i.checked_sub(1).and_then(|j| w.get(j))) {
                (Some(n), _) => (p, n),
                (None, Some(prev)) => (prev, p),
                (None, None) => (p, p),
            };
            let yaw = (b[1] - a[1]).atan2(b[0] - a[0]);
            pose(p[0], p[1], 0.0, yaw).unwrap_or_default()
        })
        .collect();
    let message = PosesInFrame {
        timestamp: timestamp(log_time),
        frame_id: MAP_FRAME.to_owned(),
        poses,
    };
    encoded(
        &path_topic(robot),
        SceneSchema::PosesInFrame,
        &message,
        log_time,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;
    use proto::msg::{PROTOCOL_VERSION, Track};

    fn scenario() -> Scenario {
        let text = r#"
            [world]
            bounds = [0.0, 0.0, 100.0, 100.0]
            [[obstacles]]
            shape = "circle"
            center = [50.0, 50.0]
            radius = 5.0
            [[obstacles]]
            shape = "polygon"
            points = [[10.0, 10.0], [20.0, 10.0], [20.0, 20.0]]
            [[robots]]
            id = "r1"
            start = [5.0, 5.0]
            goal = [95.0, 95.0]
            speed = 2.0
            radius = 1.5
        "#;
        Scenario::from_toml(text, "t.toml").expect("scenario")
    }

    #[test]
    fn the_map_is_sent_at_first_and_then_every_second_of_fleet_time() {
        let mut scene = Scene::new(Some(&scenario()));
        let first = scene.map_if_due(0.0, 7);
        assert_eq!(first.len(), 1);
        assert_eq!(first[0].topic, MAP_TOPIC);
        let update = SceneUpdate::decode(first[0].data.as_slice()).expect("decodes");
        let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["bounds", "obstacle:0", "obstacle:1"]);
        assert_eq!(update.entities[1].cylinders.len(), 1);
        assert_eq!(update.entities[2].triangles[0].points.len(), 3);
        assert!(scene.map_if_due(0.5, 8).is_empty());
        assert_eq!(scene.map_if_due(1.0, 9).len(), 1);
        assert!(
            Scene::new(None).map_if_due(0.0, 1).is_empty(),
            "no scenario, no map"
        );
    }

    #[test]
    fn a_state_gives_the_robot_its_arc_and_its_frame() {
        let mut scene = Scene::new(Some(&scenario()));
        let state = RobotState {
            mode: RobotMode::Avoiding,
            arc: Some([14.0, 9.0]),
            heading: std::f64::consts::FRAC_PI_2,
            ..RobotState::at("r1", 3.0, [10.0, 5.0])
        };
        let bytes = codec::encode(&state, WireEncoding::Bincode).expect("encodes");
        assert!(
            scene
                .update(
                    Topic::RobotState,
                    "fleet/t/robots/r1/state",
                    &bytes,
                    WireEncoding::Bincode,
                    41
                )
                .is_empty(),
            "held until the tick is complete"
        );
        // The robot's next state: the first one goes out.
        let out = scene.update(
            Topic::RobotState,
            "fleet/t/robots/r1/state",
            &bytes,
            WireEncoding::Bincode,
            42,
        );
        assert_eq!(out.len(), 2);
        let update = SceneUpdate::decode(out[0].data.as_slice()).expect("decodes");
        let robot = &update.entities[0];
        assert_eq!(robot.id, "r1");
        assert_eq!(robot.frame_id, MAP_FRAME);
        let size = robot.cylinders[0].size.expect("size");
        assert!((size.x - 3.0).abs() < 1e-12, "the scenario's radius 1.5");
        assert_eq!(robot.lines[0].points[1], point(14.0, 9.0, HEIGHT));
        let tf = FrameTransforms::decode(out[1].data.as_slice()).expect("decodes");
        let t = &tf.transforms[0];
        assert_eq!(
            (t.parent_frame_id.as_str(), t.child_frame_id.as_str()),
            ("map", "r1")
        );
        let q = t.rotation.expect("rotation");
        assert!((q.z - (0.5f64).sqrt()).abs() < 1e-12 && (q.w - (0.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(out[1].schema.schema().name, "foxglove.FrameTransforms");
        assert_eq!(out[1].schema.schema().encoding, "protobuf");
        // A tick sends the states heard since, every robot in one update.
        let r2 = codec::encode(&RobotState::at("r2", 3.0, [1.0, 1.0]), WireEncoding::Json)
            .expect("encodes");
        let key = "fleet/t/robots/r2/state";
        assert!(
            scene
                .update(Topic::RobotState, key, &r2, WireEncoding::Json, 44)
                .is_empty()
        );
        let clock = proto::msg::Clock {
            version: PROTOCOL_VERSION,
            tick: 31,
            stamp: 3.1,
        };
        let clock = codec::encode(&clock, WireEncoding::Bincode).expect("encodes");
        let out = scene.update(
            Topic::Clock,
            "fleet/t/clock",
            &clock,
            WireEncoding::Bincode,
            45,
        );
        let update = SceneUpdate::decode(out[0].data.as_slice()).expect("decodes");
        let ids: Vec<&str> = update.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["r1", "r2"]);
        let tf = FrameTransforms::decode(out[1].data.as_slice()).expect("decodes");
        assert_eq!(tf.transforms.len(), 2);
        assert_eq!(out[2].topic, MAP_TOPIC, "and the map, not sent yet");
        assert!(scene.flush(46).is_empty(), "nothing left");
        // Garbage gives no scene message.
        assert!(
            scene
                .update(
                    Topic::RobotState,
                    "k",
                    b"\xff\xff",
                    WireEncoding::Bincode,
                    43
                )
                .is_empty()
        );
    }

    #[test]
    fn tracks_replace_the_last_ones_and_paths_become_poses() {
        let mut scene = Scene::new(None);
        let batch = TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: 2.0,
            tracks: vec![Track {
                id: 4,
                position: [30.0, 30.0],
                velocity: [0.0, -1.0],
                radius: 2.0,
                covariance: None,
            }],
        };
        let bytes = codec::encode(&batch, WireEncoding::Json).expect("encodes");
        let out = scene.update(
            Topic::Tracks,
            "fleet/t/tracks",
            &bytes,
            WireEncoding::Json,
            5,
        );
        let update = SceneUpdate::decode(out[0].data.as_slice()).expect("decodes");
        assert_eq!(
            update.deletions[0].r#type,
            scene_entity_deletion::Type::All as i32
        );
        assert_eq!(update.entities[0].id, "track:4");
        assert_eq!(update.entities[0].arrows.len(), 1, "a velocity arrow");
        let plan = Plan {
            version: PROTOCOL_VERSION,
            robot: "r2".into(),
            algorithm: proto::Algorithm::Isahs,
            method: proto::msg::Method::VisibilityGraph,
            seed: 1,
            waypoints: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]],
            length: 20.0,
            length_raw: 20.0,
            cost: 20.0,
            feasible: true,
            iterations: 1,
            elapsed_ms: 0.0,
            min_clearance: None,
        };
        let bytes = codec::encode(&plan, WireEncoding::Bincode).expect("encodes");
        let out = scene.update(
            Topic::RobotPath,
            "fleet/t/robots/r2/path",
            &bytes,
            WireEncoding::Bincode,
            6,
        );
        assert_eq!(out[0].topic, "/robots/r2/path");
        let poses = PosesInFrame::decode(out[0].data.as_slice()).expect("decodes");
        assert_eq!(poses.poses.len(), 3);
        let last = poses.poses[2].orientation.expect("orientation");
        assert!(
            (last.z - (0.5f64).sqrt()).abs() < 1e-12,
            "faces along the last leg"
        );
    }
}
