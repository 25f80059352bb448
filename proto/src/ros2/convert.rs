//! Fleet messages as ROS 2 messages and back: a robot's odometry (in its `map` or `odom`
//! frame), its velocity command, its global path, the robots and tracks as RViz markers, the
//! fleet clock; and a goal pose (RViz's "2D Goal Pose", Nav2's action goal) as a place.
//!
//! Times: a stamp is the fleet time; on a real-time clock that is UNIX time, which is what a
//! ROS 2 node stamps with (`use_sim_time` false); on a simulated clock the fleet publishes
//! `/clock` so that ROS tools follow it.

use map::motion::Pose;

use crate::codec::CodecError;
use crate::msg::{Odometry, RobotState, Track, VelocityCommand};
use crate::ros2::msgs;
use crate::settings::Ros2Frame;
use crate::validate::{self, Invalid};

/// The frame every map-frame message is stamped in.
pub const MAP_FRAME: &str = "map";
/// A ROS 2 robot's body frame (its twist's).
pub const BASE_FRAME: &str = "base_link";

/// `robot`'s odometry from its ROS 2 `odom` message. In the `odom` frame, (0, 0, 0) is
/// `origin`: where the robot stood at its start, facing its goal.
///
/// # Errors
/// [`CodecError::Invalid`] for a value that is not finite (NaN, ∞), naming the field.
pub fn odometry_from_ros(
    robot: &str,
    m: &msgs::Odometry,
    frame: Ros2Frame,
    origin: Pose,
) -> Result<Odometry, CodecError> {
    let invalid = |invalid: Invalid| CodecError::Invalid {
        message: "nav_msgs/msg/Odometry",
        invalid,
    };
    let p = &m.pose.pose;
    let t = &m.twist.twist;
    validate::all_finite([
        ("pose.pose.position.x", p.position.x),
        ("pose.pose.position.y", p.position.y),
        ("pose.pose.orientation.z", p.orientation.z),
        ("pose.pose.orientation.w", p.orientation.w),
        ("twist.twist.linear.x", t.linear.x),
        ("twist.twist.linear.y", t.linear.y),
        ("twist.twist.angular.z", t.angular.z),
    ])
    .map_err(invalid)?;
    let yaw = p.orientation.yaw();
    let pose = match frame {
        Ros2Frame::Map => Pose {
            x: p.position.x,
            y: p.position.y,
            heading: yaw,
        },
        Ros2Frame::Odom => {
            let (s, c) = origin.heading.sin_cos();
            Pose {
                x: origin.x + c * p.position.x - s * p.position.y,
                y: origin.y + s * p.position.x + c * p.position.y,
                heading: map::motion::wrap(origin.heading + yaw),
            }
        }
    };
    Ok(Odometry {
        version: crate::msg::PROTOCOL_VERSION,
        robot: robot.to_owned(),
        stamp: m.header.stamp.seconds(),
        pose: [pose.x, pose.y, pose.heading],
        linear: [t.linear.x, t.linear.y],
        angular: t.angular.z,
        pose_sigma: position_sigma(&m.pose.covariance),
    })
}

/// The σ of a pose's position from its covariance (row-major 6×6, x and y first): the
/// square root of the larger of the x and y variances; 0 when they are not finite numbers
/// ≥ 0 (many bases send zeros, or −1 for "unknown").
pub fn position_sigma(c: &msgs::Covariance) -> f64 {
    let (xx, yy) = (c.0[0], c.0[7]);
    if xx.is_finite() && yy.is_finite() && xx >= 0.0 && yy >= 0.0 {
        xx.max(yy).sqrt()
    } else {
        0.0
    }
}

/// The ROS 2 odometry a base in `frame` would send for `o` (what a stand-in robot and the
/// tests send).
pub fn odometry_to_ros(o: &Odometry, frame: Ros2Frame, origin: Pose) -> msgs::Odometry {
    let [x, y, h] = o.pose;
    let (x, y, h) = match frame {
        Ros2Frame::Map => (x, y, h),
        Ros2Frame::Odom => {
            let (s, c) = origin.heading.sin_cos();
            let (dx, dy) = (x - origin.x, y - origin.y);
            (
                c * dx + s * dy,
                -s * dx + c * dy,
                map::motion::wrap(h - origin.heading),
            )
        }
    };
    let frame_id = match frame {
        Ros2Frame::Map => MAP_FRAME,
        Ros2Frame::Odom => "odom",
    };
    msgs::Odometry {
        header: header(o.stamp, frame_id),
        child_frame_id: BASE_FRAME.into(),
        pose: msgs::PoseWithCovariance {
            pose: pose(x, y, h),
            covariance: {
                let mut c = msgs::Covariance::default();
                let v = o.pose_sigma * o.pose_sigma;
                (c.0[0], c.0[7]) = (v, v);
                c
            },
        },
        twist: msgs::TwistWithCovariance {
            twist: twist(o.linear, o.angular),
            covariance: msgs::Covariance::default(),
        },
    }
}

/// The `cmd_vel` of a command: body frame, as the fleet's.
pub fn twist_of(cmd: &VelocityCommand) -> msgs::Twist {
    twist(cmd.linear, cmd.angular)
}

/// The stamped `cmd_vel` of a command (frame `base_link`).
pub fn twist_stamped_of(cmd: &VelocityCommand) -> msgs::TwistStamped {
    msgs::TwistStamped {
        header: header(cmd.stamp, BASE_FRAME),
        twist: twist_of(cmd),
    }
}

/// A global path in the map frame, each way point heading to the next.
pub fn path_of(waypoints: &[[f64; 2]], stamp: f64) -> msgs::Path {
    let poses = waypoints
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let prev = i.checked_sub(1).and_then(|j| waypoints.get(j));
            let heading = match (waypoints.get(i + 1), prev) {
                (Some(n), _) if n != p => (n[1] - p[1]).atan2(n[0] - p[0]),
                (_, Some(prev)) => (p[1] - prev[1]).atan2(p[0] - prev[0]),
                _ => 0.0,
            };
            msgs::PoseStamped {
                header: header(stamp, MAP_FRAME),
                pose: pose(p[0], p[1], heading),
            }
        })
        .collect();
    msgs::Path {
        header: header(stamp, MAP_FRAME),
        poses,
    }
}

/// The robots for RViz: a cylinder of its radius and an arrow along its heading each, after
/// a `DELETEALL` (so that robots gone are gone).
pub fn robot_markers(states: &[RobotState], stamp: f64) -> msgs::MarkerArray {
    let mut markers = vec![delete_all(stamp, "robots")];
    for (i, s) in states.iter().enumerate() {
        let id = i as i32;
        let r = s.radius.max(0.05);
        let [x, y] = s.position;
        let blue = msgs::ColorRgba {
            r: 0.2,
            g: 0.4,
            b: 1.0,
            a: 0.9,
        };
        markers.push(marker(
            stamp,
            "robots",
            2 * id,
            msgs::CYLINDER,
            pose(x, y, s.heading),
            [2.0 * r, 2.0 * r, 0.2],
            blue,
        ));
        let mut arrow = marker(
            stamp,
            "robots",
            2 * id + 1,
            msgs::ARROW,
            pose(x, y, s.heading),
            [2.0 * r, 0.2 * r, 0.2 * r],
            blue,
        );
        arrow.text = s.robot.clone();
        markers.push(arrow);
    }
    msgs::MarkerArray { markers }
}

/// The tracks for RViz: a cylinder each (its radius), after a `DELETEALL`.
pub fn track_markers(tracks: &[Track], stamp: f64) -> msgs::MarkerArray {
    let orange = msgs::ColorRgba {
        r: 1.0,
        g: 0.5,
        b: 0.0,
        a: 0.8,
    };
    let mut markers = vec![delete_all(stamp, "tracks")];
    markers.extend(tracks.iter().map(|t| {
        let [x, y] = t.position;
        let heading = t.velocity[1].atan2(t.velocity[0]);
        let d = 2.0 * t.radius.max(0.05);
        let mut m = marker(
            stamp,
            "tracks",
            t.id as i32,
            msgs::CYLINDER,
            pose(x, y, heading),
            [d, d, 0.3],
            orange,
        );
        m.text = format!("track {}", t.id);
        m
    }));
    msgs::MarkerArray { markers }
}

/// `/clock` at fleet time `stamp`.
pub fn clock_of(stamp: f64) -> msgs::Clock {
    msgs::Clock {
        clock: msgs::Time::from_seconds(stamp),
    }
}

/// Where a goal pose (`geometry_msgs/msg/PoseStamped`) sends a robot, and its heading there:
/// the pose must be in frame `map` (an empty frame is taken as `map`, as RViz's fixed frame
/// usually is) and finite.
///
/// # Errors
/// A text naming the field: a frame other than `map`, or a position or orientation that is
/// not finite.
pub fn goal_of_pose(pose: &msgs::PoseStamped) -> Result<(crate::Point, f64), String> {
    let frame = pose.header.frame_id.trim_start_matches('/');
    if !(frame.is_empty() || frame == MAP_FRAME) {
        return Err(format!(
            "pose.header.frame_id: `{frame}`, the fleet's frame is `{MAP_FRAME}`"
        ));
    }
    let (p, q) = (pose.pose.position, pose.pose.orientation);
    if ![p.x, p.y, p.z].iter().all(|v| v.is_finite()) {
        return Err("pose.pose.position: not finite".into());
    }
    if ![q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite()) {
        return Err("pose.pose.orientation: not finite".into());
    }
    Ok(([p.x, p.y], q.yaw()))
}

fn header(stamp: f64, frame: &str) -> msgs::Header {
    msgs::Header {
        stamp: msgs::Time::from_seconds(stamp),
        frame_id: frame.into(),
    }
}

fn pose(x: f64, y: f64, heading: f64) -> msgs::Pose {
    msgs::Pose {
        position: msgs::Vector3 { x, y, z: 0.0 },
        orientation: msgs::Quaternion::from_yaw(heading),
    }
}

fn twist(linear: [f64; 2], angular: f64) -> msgs::Twist {
    msgs::Twist {
        linear: msgs::Vector3 {
            x: linear[0],
            y: linear[1],
            z: 0.0,
        },
        angular: msgs::Vector3 {
            x: 0.0,
            y: 0.0,
            z: angular,
        },
    }
}

fn delete_all(stamp: f64, ns: &str) -> msgs::Marker {
    msgs::Marker {
        header: header(stamp, MAP_FRAME),
        ns: ns.into(),
        action: msgs::DELETEALL,
        ..msgs::Marker::default()
    }
}

fn marker(
    stamp: f64,
    ns: &str,
    id: i32,
    kind: i32,
    pose: msgs::Pose,
    [sx, sy, sz]: [f64; 3],
    color: msgs::ColorRgba,
) -> msgs::Marker {
    msgs::Marker {
        header: header(stamp, MAP_FRAME),
        ns: ns.into(),
        id,
        kind,
        action: msgs::ADD,
        pose,
        scale: msgs::Vector3 {
            x: sx,
            y: sy,
            z: sz,
        },
        color,
        ..msgs::Marker::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::Twist;

    #[test]
    fn odometry_in_the_odom_frame_starts_at_the_robots_start() {
        let origin = Pose {
            x: 20.0,
            y: 100.0,
            heading: std::f64::consts::FRAC_PI_2,
        };
        // 1 m ahead in the odom frame: 1 m north of the start in the map.
        let fleet = Odometry::new(
            "r1",
            12.5,
            Pose {
                x: 20.0,
                y: 101.0,
                heading: std::f64::consts::FRAC_PI_2,
            },
            Twist {
                forward: 0.5,
                left: 0.0,
                angular: 0.1,
            },
        );
        let ros = odometry_to_ros(&fleet, Ros2Frame::Odom, origin);
        assert!((ros.pose.pose.position.x - 1.0).abs() < 1e-12);
        assert!(ros.pose.pose.position.y.abs() < 1e-12);
        assert!(ros.pose.pose.orientation.yaw().abs() < 1e-12);
        assert_eq!(
            ros.header.stamp,
            msgs::Time {
                sec: 12,
                nanosec: 500_000_000
            }
        );
        let back = odometry_from_ros("r1", &ros, Ros2Frame::Odom, origin).expect("valid");
        for (a, b) in back.pose.iter().zip(fleet.pose) {
            assert!((a - b).abs() < 1e-9, "{back:?}");
        }
        assert_eq!(back.linear, [0.5, 0.0]);
        // In the map frame it is taken as it is.
        let map = odometry_to_ros(&fleet, Ros2Frame::Map, origin);
        assert_eq!(map.pose.pose.position.y, 101.0);
    }

    #[test]
    fn the_pose_covariance_becomes_the_position_sigma_and_back() {
        let fleet = Odometry::new("r1", 1.0, Pose::default(), Twist::default()).with_sigma(0.03);
        let ros = odometry_to_ros(&fleet, Ros2Frame::Map, Pose::default());
        assert!((ros.pose.covariance.0[0] - 0.0009).abs() < 1e-12);
        let back = odometry_from_ros("r1", &ros, Ros2Frame::Map, Pose::default()).expect("valid");
        assert!((back.pose_sigma - 0.03).abs() < 1e-12);
        // The larger of x and y; "unknown" (−1) or NaN is no σ.
        let mut m = ros.clone();
        m.pose.covariance.0[7] = 0.04;
        assert!((position_sigma(&m.pose.covariance) - 0.2).abs() < 1e-12);
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            m.pose.covariance.0[0] = bad;
            assert_eq!(position_sigma(&m.pose.covariance), 0.0);
        }
    }

    #[test]
    fn odometry_with_nan_is_refused_naming_the_field() {
        let mut m = msgs::Odometry::default();
        m.twist.twist.angular.z = f64::NAN;
        let e = odometry_from_ros("r1", &m, Ros2Frame::Map, Pose::default()).expect_err("NaN");
        assert!(e.to_string().contains("angular.z"), "{e}");
    }

    #[test]
    fn a_path_points_each_pose_at_the_next() {
        let p = path_of(&[[0.0, 0.0], [0.0, 2.0], [2.0, 2.0]], 1.0);
        assert_eq!(p.poses.len(), 3);
        assert_eq!(p.header.frame_id, "map");
        let yaws: Vec<f64> = p.poses.iter().map(|s| s.pose.orientation.yaw()).collect();
        assert!((yaws[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(yaws[1].abs() < 1e-12 && yaws[2].abs() < 1e-12, "{yaws:?}");
    }
}
