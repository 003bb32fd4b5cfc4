//! The 3D view of a push, in Foxglove's well-known schemas: the table, the goal, the tool and
//! the objects as scene entities, the TCP and every object as a frame, the measured force as an
//! arrow on the tool. Built from the task's scene and the plant's states and ground truth.
//!
//! States come at the plant's rate (1 kHz); a viewer needs far fewer frames, and a recording
//! far fewer bytes, so the view is brought up to date every [`VIEW_PERIOD_NS`] of plant time
//! (and at the plant's last state, so that the final pose is shown).

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3,
};
use shared_types::schema::{ResolvedTask, Shape};
use shared_types::{status, Frame, ObjectPoses, RobotState};

/// Plant time between two updates of the view, ns (50 per simulated second).
pub const VIEW_PERIOD_NS: u64 = 20_000_000;
/// The fixed frame: z up, origin on the table top.
pub const WORLD_FRAME: &str = "world";
/// The tool centre point, as the state measures it.
pub const TCP_FRAME: &str = "tcp";
/// Arrow length per newton of measured force, m.
const ARROW_M_PER_N: f64 = 0.005;
/// Forces below this draw no arrow, N.
const ARROW_MIN_N: f64 = 0.05;

const TABLE_COLOR: Color = rgba(0.62, 0.62, 0.6, 1.0);
const GOAL_COLOR: Color = rgba(0.1, 0.75, 0.25, 0.45);
const TOOL_COLOR: Color = rgba(0.2, 0.4, 0.9, 1.0);
const OBJECT_COLOR: Color = rgba(0.95, 0.55, 0.1, 0.9);
const FORCE_COLOR: Color = rgba(0.9, 0.1, 0.1, 1.0);

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The frame of object `name`.
pub fn object_frame(name: &str) -> String {
    format!("object/{name}")
}

/// A log time (UNIX epoch, ns) as Foxglove's timestamp.
pub fn timestamp(log_time_ns: u64) -> Timestamp {
    let sec = u32::try_from(log_time_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (log_time_ns % 1_000_000_000) as u32)
}

/// Whether plant time `stamp_ns` is due for an update after `next`, and when the one after is.
/// A stamp before the last update (a restarted plant) is due at once.
fn due(next: &mut Option<u64>, stamp_ns: u64) -> bool {
    let due = match *next {
        None => true,
        Some(at) => stamp_ns >= at || stamp_ns + VIEW_PERIOD_NS < at,
    };
    if due {
        *next = Some(stamp_ns + VIEW_PERIOD_NS);
    }
    due
}

/// The view of one run.
pub(crate) struct View {
    task: Option<ResolvedTask>,
    next_state: Option<u64>,
    next_objects: Option<u64>,
}

impl View {
    /// The view of `task`'s scene; without a task only the frames and the force are shown.
    pub(crate) fn new(task: Option<ResolvedTask>) -> Self {
        Self {
            task,
            next_state: None,
            next_objects: None,
        }
    }

    /// The scene and the TCP frame at `state`, if an update is due.
    pub(crate) fn on_state(
        &mut self,
        state: &RobotState,
        log_time: u64,
    ) -> Option<(SceneUpdate, FrameTransforms)> {
        let last = state.status & status::SHUTTING_DOWN != 0;
        if !due(&mut self.next_state, state.stamp_ns) && !last {
            return None;
        }
        let time = timestamp(log_time);
        let tcp = FrameTransform {
            timestamp: Some(time),
            parent_frame_id: WORLD_FRAME.to_string(),
            child_frame_id: TCP_FRAME.to_string(),
            translation: Some(vector(state.tcp_pose.position)),
            rotation: Some(quaternion(state.tcp_pose.orientation)),
        };
        let mut entities = self.scene_entities(time);
        entities.push(force_arrow(state, time));
        Some((
            SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
            FrameTransforms {
                transforms: vec![tcp],
            },
        ))
    }

    /// The objects' frames at `poses`, if an update is due.
    pub(crate) fn on_objects(
        &mut self,
        poses: &ObjectPoses,
        log_time: u64,
    ) -> Option<FrameTransforms> {
        if !due(&mut self.next_objects, poses.stamp_ns) {
            return None;
        }
        let time = timestamp(log_time);
        let count = (poses.count as usize).min(poses.poses.len());
        let transforms = poses.poses[..count]
            .iter()
            .enumerate()
            .map(|(index, pose)| FrameTransform {
                timestamp: Some(time),
                parent_frame_id: WORLD_FRAME.to_string(),
                child_frame_id: object_frame(&self.object_name(index)),
                translation: Some(vector(pose.position)),
                rotation: Some(quaternion(pose.orientation)),
            })
            .collect();
        Some(FrameTransforms { transforms })
    }

    /// Object `index`'s name in the scene, or its number where the scene is not known.
    fn object_name(&self, index: usize) -> String {
        self.task
            .as_ref()
            .and_then(|task| task.scene().objects.get(index))
            .map_or_else(|| index.to_string(), |object| object.name.clone())
    }

    /// The task's table, goal, tool and objects (none without a task).
    fn scene_entities(&self, time: Timestamp) -> Vec<SceneEntity> {
        let Some(task) = &self.task else {
            return Vec::new();
        };
        let scene = task.scene();
        let [x, y, z] = scene.table.size;
        let mut table = entity("table", WORLD_FRAME, time);
        table.cubes.push(CubePrimitive {
            pose: Some(pose([0.0, 0.0, -z / 2.0], 0.0)),
            size: Some(vector([x, y, z])),
            color: Some(TABLE_COLOR),
        });
        let goal = &task.task.goal;
        let mut goal_mark = entity("goal", WORLD_FRAME, time);
        let across = 2.0 * goal.position_tolerance;
        goal_mark.cylinders.push(CylinderPrimitive {
            // Just above the table top, so that the disc is not hidden in it.
            pose: Some(pose([goal.position[0], goal.position[1], 0.001], 0.0)),
            size: Some(vector([across, across, 0.002])),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(GOAL_COLOR),
        });
        let mut tool = entity("tool", TCP_FRAME, time);
        add_shapes(&mut tool, &scene.end_effector.shapes, TOOL_COLOR);
        let mut entities = vec![table, goal_mark, tool];
        for object in &scene.objects {
            let frame = object_frame(&object.name);
            let mut body = entity(&frame, &frame, time);
            add_shapes(&mut body, &object.shapes, OBJECT_COLOR);
            entities.push(body);
        }
        entities
    }
}

/// An entity that follows its frame between updates.
fn entity(id: &str, frame: &str, time: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp: Some(time),
        frame_id: frame.to_string(),
        id: id.to_string(),
        frame_locked: true,
        ..Default::default()
    }
}

fn add_shapes(entity: &mut SceneEntity, shapes: &[Shape], color: Color) {
    for shape in shapes {
        match *shape {
            Shape::Box {
                size,
                offset,
                yaw_deg,
            } => entity.cubes.push(CubePrimitive {
                pose: Some(pose(offset, yaw_deg.to_radians())),
                size: Some(vector(size)),
                color: Some(color),
            }),
            Shape::Sphere { radius, offset } => entity.spheres.push(SpherePrimitive {
                pose: Some(pose(offset, 0.0)),
                size: Some(vector([2.0 * radius; 3])),
                color: Some(color),
            }),
            Shape::Cylinder {
                radius,
                height,
                offset,
            } => entity.cylinders.push(CylinderPrimitive {
                pose: Some(pose(offset, 0.0)),
                size: Some(vector([2.0 * radius, 2.0 * radius, height])),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color),
            }),
        }
    }
}

/// The measured force as an arrow from the TCP, in the frame the wrench is expressed in. An
/// entity without an arrow replaces the last one when the force vanishes.
fn force_arrow(state: &RobotState, time: Timestamp) -> SceneEntity {
    let in_world = Frame::try_from(state.wrench_frame) == Ok(Frame::World);
    let (frame, origin) = if in_world {
        (WORLD_FRAME, state.tcp_pose.position)
    } else {
        (TCP_FRAME, [0.0; 3])
    };
    let mut arrow = entity("force", frame, time);
    let force = state.wrench.force;
    let magnitude = norm(force);
    if magnitude.is_finite() && magnitude >= ARROW_MIN_N {
        arrow.arrows.push(ArrowPrimitive {
            pose: Some(Pose {
                position: Some(vector(origin)),
                orientation: Some(x_axis_to(force.map(|c| c / magnitude))),
            }),
            shaft_length: magnitude * ARROW_M_PER_N,
            shaft_diameter: 0.004,
            head_length: 0.012,
            head_diameter: 0.01,
            color: Some(FORCE_COLOR),
        });
    }
    arrow
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

/// The rotation that turns +x onto the unit vector `u` (an arrow points along its +x).
fn x_axis_to(u: [f64; 3]) -> Quaternion {
    // Half-way between +x and u: q = (1 + x·u, x × u), normalised.
    let w = 1.0 + u[0];
    if w < 1e-9 {
        // u is -x: half a turn about z.
        return Quaternion {
            x: 0.0,
            y: 0.0,
            z: 1.0,
            w: 0.0,
        };
    }
    let (x, y, z) = (0.0, -u[2], u[1]);
    let n = (w * w + y * y + z * z).sqrt();
    Quaternion {
        x: x / n,
        y: y / n,
        z: z / n,
        w: w / n,
    }
}

fn vector([x, y, z]: [f64; 3]) -> Vector3 {
    Vector3 { x, y, z }
}

fn quaternion([x, y, z, w]: [f64; 4]) -> Quaternion {
    Quaternion { x, y, z, w }
}

/// A pose at `position` turned by `yaw` (rad) about z.
fn pose(position: [f64; 3], yaw: f64) -> Pose {
    let half = yaw / 2.0;
    Pose {
        position: Some(vector(position)),
        orientation: Some(quaternion([0.0, 0.0, half.sin(), half.cos()])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `q` applied to `v`.
    fn rotate(q: &Quaternion, v: [f64; 3]) -> [f64; 3] {
        let (w, x, y, z) = (q.w, q.x, q.y, q.z);
        let r = [
            [
                1.0 - 2.0 * (y * y + z * z),
                2.0 * (x * y - z * w),
                2.0 * (x * z + y * w),
            ],
            [
                2.0 * (x * y + z * w),
                1.0 - 2.0 * (x * x + z * z),
                2.0 * (y * z - x * w),
            ],
            [
                2.0 * (x * z - y * w),
                2.0 * (y * z + x * w),
                1.0 - 2.0 * (x * x + y * y),
            ],
        ];
        r.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2])
    }

    #[test]
    fn an_arrow_points_along_the_force() {
        for u in [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0],
            [0.6, -0.8, 0.0],
            [-0.48, 0.6, 0.64],
        ] {
            let turned = rotate(&x_axis_to(u), [1.0, 0.0, 0.0]);
            for (got, want) in turned.iter().zip(u) {
                assert!((got - want).abs() < 1e-12, "{u:?} -> {turned:?}");
            }
        }
    }

    fn task() -> ResolvedTask {
        shared_types::schema::default_task()
    }

    #[test]
    fn the_view_shows_the_task_s_scene_and_the_force_at_the_view_rate() {
        let mut view = View::new(Some(task()));
        let mut state = RobotState {
            wrench_frame: Frame::Tool as u32,
            ..Default::default()
        };
        state.wrench.force = [0.0, -4.0, 0.0];
        state.tcp_pose.position = [0.1, 0.2, 0.03];
        let (scene, frames) = view.on_state(&state, 1_700_000_000_123_456_789).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        let objects = task().scene().objects.len();
        assert_eq!(ids[..3], ["table", "goal", "tool"]);
        assert_eq!(ids.len(), 3 + objects + 1);
        assert_eq!(*ids.last().unwrap(), "force");
        let arrow = &scene.entities.last().unwrap().arrows[0];
        assert!((arrow.shaft_length - 4.0 * ARROW_M_PER_N).abs() < 1e-12);
        let tcp = &frames.transforms[0];
        assert_eq!(tcp.child_frame_id, TCP_FRAME);
        assert_eq!(tcp.translation.unwrap().y, 0.2);
        assert_eq!(
            tcp.timestamp,
            Some(Timestamp::new(1_700_000_000, 123_456_789))
        );
        // The next update is a view period of plant time later.
        state.stamp_ns = VIEW_PERIOD_NS - 1;
        assert!(view.on_state(&state, 0).is_none());
        state.stamp_ns = VIEW_PERIOD_NS;
        assert!(view.on_state(&state, 0).is_some());
        // The plant's last state is always shown.
        state.stamp_ns += 1;
        state.status = status::SHUTTING_DOWN;
        assert!(view.on_state(&state, 0).is_some());
    }

    #[test]
    fn objects_are_framed_by_name_and_a_vanished_force_draws_no_arrow() {
        let mut view = View::new(Some(task()));
        let mut poses = ObjectPoses {
            count: 1,
            ..Default::default()
        };
        poses.poses[0].position = [0.3, 0.1, 0.05];
        let frames = view.on_objects(&poses, 5).unwrap();
        let task = task();
        let name = &task.scene().objects[0].name;
        assert_eq!(frames.transforms.len(), 1);
        assert_eq!(frames.transforms[0].child_frame_id, object_frame(name));
        let (scene, _) = view.on_state(&RobotState::default(), 5).unwrap();
        assert!(scene.entities.last().unwrap().arrows.is_empty());
        // Without a task: frames and the force only, objects by number.
        let mut bare = View::new(None);
        let (scene, _) = bare.on_state(&RobotState::default(), 5).unwrap();
        assert_eq!(scene.entities.len(), 1);
        let frames = bare.on_objects(&poses, 5).unwrap();
        assert_eq!(frames.transforms[0].child_frame_id, "object/0");
    }
}
