//! The rapier world of one episode: the hand as an articulation of impulse joints driven by
//! force-based joint motors, and the food object.
//!
//! The SDH's own low-level controller is a servo: in velocity mode it integrates the commanded
//! velocity into a reference angle and pushes toward it with a limited torque, which is how a
//! finger that meets an object squeezes harder the longer the command asks it to move. The
//! simulation does the same per physics sub-step: reference integration with anti-windup, and
//! a `MotorModel::ForceBased` position motor (stiffness, damping, torque limit) on the joint.

use crate::model::{HandModel, LinkModel};
use crate::sensing::{PadGeometry, spread_force, texel_distances, to_raw};
use crate::settings::{Placement, SimSettings};
use crate::soft::{PadContact, SoftFood};
use liftcell_core::food::{FoodSample, FoodShape};
use liftcell_core::hand::{FIRMWARE_TO_THESIS, JointMode, NUM_JOINTS, NUM_PADS, PadCalibration, pad_cells};
use rapier3d::dynamics::CoefficientCombineRule;
use rapier3d::dynamics::{
    GenericJointBuilder, ImpulseJointHandle, JointAxesMask, JointAxis, MotorModel, RigidBodyBuilder, RigidBodyHandle, SpringCoefficients,
};
use rapier3d::geometry::{ColliderBuilder, ColliderHandle, Group, InteractionGroups, InteractionTestMode};
use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::pipeline::{ActiveHooks, ContactModificationContext, PhysicsHooks, PhysicsWorld};

const HAND_GROUP: Group = Group::GROUP_1;
/// The joints a pinch grasp moves (thesis θ3…θ6); the others only hold the pre-grasp posture.
const PINCH_THESIS_JOINTS: [usize; 4] = [3, 4, 5, 6];
const OBJECT_GROUP: Group = Group::GROUP_2;

/// Pose of the palm in the world: the cell's mount ([`liftcell_core::kinematics::palm_mount`]).
pub fn palm_pose() -> Pose {
    Pose::from_parts(Vector::new(0.0, 0.0, liftcell_core::kinematics::PALM_HEIGHT_M as f32), Rotation::from_rotation_x(std::f32::consts::PI))
}

/// World pose of every link for joint angles `q` (thesis order, rad):
/// `child = parent · origin · R_axis(q)`, angles clamped to the joint limits.
fn link_poses(model: &HandModel, q: &[f64; NUM_JOINTS]) -> Vec<Pose> {
    let mut poses: Vec<Pose> = Vec::with_capacity(model.links.len());
    for link in &model.links {
        let pose = match (link.parent, &link.joint) {
            (Some(parent), Some(j)) => {
                let a = (q[FIRMWARE_TO_THESIS[j.firmware_axis]] as f32).clamp(j.lower, j.upper);
                poses[parent] * j.origin * Pose::from_rotation(Rotation::from_axis_angle(j.axis, a))
            }
            _ => palm_pose(),
        };
        poses.push(pose);
    }
    poses
}

/// Where to place an object of `radius` so the closing fingers meet it at the middle of the
/// distal pads (the placing protocol puts the object where the pinch will close, as the
/// thesis's real cell does with its support box): the proximal joints are swept closed from
/// the pre-grasp posture until the two distal pad faces are `2·radius` apart, and the object
/// goes midway between the pad centres there.
fn pinch_point(model: &HandModel, pregrasp: &[f64; NUM_JOINTS], radius: f32) -> Option<Vector> {
    let face = |poses: &[Pose], pad: usize| -> Option<Vector> {
        model.links.iter().enumerate().find_map(|(i, l)| {
            l.colliders.iter().find(|c| c.pad == Some(pad)).map(|c| {
                let sign = if c.pose.translation.x < 0.0 { -1.0 } else { 1.0 };
                (poses[i] * c.pose).transform_point(Vector::new(sign * c.half_extents.x, 0.0, 0.0))
            })
        })
    };
    let mut q = *pregrasp;
    for _ in 0..400 {
        let poses = link_poses(model, &q);
        let (l, r) = (face(&poses, 5)?, face(&poses, 1)?);
        if (l - r).length() <= 2.0 * radius {
            return Some((l + r) * 0.5);
        }
        q[3] += 0.0025;
        q[5] += 0.0025;
    }
    None
}

/// One simulated joint: its articulation handle, limits and servo state.
#[derive(Debug, Clone)]
struct Servo {
    handle: ImpulseJointHandle,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// Joint frame on the parent (x = rotation axis) and on the child.
    frame1: Pose,
    frame2: Pose,
    /// Joint angle at which the rapier joint reads 0 (the pre-grasp angle).
    q_offset: f32,
    firmware_axis: usize,
    lower: f32,
    upper: f32,
    max_torque: f32,
    max_velocity: f32,
    reference: f32,
    mode: JointMode,
}

/// Angle (rad) and rate (rad/s) of a servo's joint, from the two bodies' poses.
fn joint_angle(world: &PhysicsWorld, s: &Servo) -> (f32, f32) {
    let (Some(p), Some(c)) = (world.bodies.get(s.parent), world.bodies.get(s.child)) else { return (s.reference, 0.0) };
    let f1 = *p.position() * s.frame1;
    let f2 = *c.position() * s.frame2;
    let rel = f1.rotation.inverse() * f2.rotation;
    let mut angle = 2.0 * rel.x.atan2(rel.w);
    if angle > std::f32::consts::PI {
        angle -= std::f32::consts::TAU;
    } else if angle < -std::f32::consts::PI {
        angle += std::f32::consts::TAU;
    }
    let axis = f1.rotation * Vector::X;
    (angle + s.q_offset, (c.angvel() - p.angvel()).dot(axis))
}

/// Within this angle of a stop (rad), plus twice what the joint turns in a step at its present
/// rate, a joint's limit row goes to the solver: no finger closes or opens that far in one step
/// (1/60 s) without its rate saying so, so the row is there before the stop can be reached.
const STOP_MARGIN_RAD: f32 = 0.1;

/// Whether a joint at angle `q` turning at `rate` could reach a stop of `[lower, upper]` within
/// a step of `dt`.
fn near_stop(q: f32, rate: f32, dt: f32, lower: f32, upper: f32) -> bool {
    let reach = STOP_MARGIN_RAD + 2.0 * rate.abs() * dt;
    // A non-finite state keeps the stops (and lets rapier's quarantine see it).
    !(q - lower > reach && upper - q > reach)
}

/// A pad collider and its texel geometry.
#[derive(Debug, Clone)]
struct Pad {
    collider: ColliderHandle,
    geometry: PadGeometry,
    /// Pad frame (texel coordinates) relative to the collider's own frame.
    frame: Pose,
    force_accum: f64,
}

/// Lets each pad sink into a deformable object's rigid collider by the pad's indentation.
struct IndentHook {
    object: ColliderHandle,
    pads: [(ColliderHandle, f32); NUM_PADS],
}

impl PhysicsHooks for IndentHook {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let other = if ctx.collider1 == self.object {
            ctx.collider2
        } else if ctx.collider2 == self.object {
            ctx.collider1
        } else {
            return;
        };
        let Some(&(_, offset)) = self.pads.iter().find(|(c, _)| *c == other) else { return };
        if let Some(rigid) = ctx.rigid_mut() {
            rigid.solver_contacts.iter_mut().for_each(|c| c.dist += offset);
        }
    }
}

/// The physics of one episode.
pub struct SimWorld {
    world: PhysicsWorld,
    servos: Vec<Servo>,
    /// Joints fused at their pre-grasp angle: `(firmware axis, angle)`.
    locked: Vec<(usize, f32)>,
    pads: Vec<Pad>,
    /// The body carrying each link (URDF walk order) and the link frame in that body's frame.
    link_bodies: Vec<(RigidBodyHandle, Pose)>,
    object: Option<(RigidBodyHandle, ColliderHandle)>,
    settings: SimSettings,
    substeps: usize,
    gravity_on: bool,
    texel_scratch: Vec<f64>,
    /// The object's flesh compliance (widens the texel patch as it gives).
    object_compliance: Option<liftcell_core::food::Compliance>,
    /// Texel-to-object distances of each pad, and the tick they were computed for: the pad
    /// reading and the food-side pressure of one tick share them.
    distances: Vec<Vec<f32>>,
    distances_tick: Option<u64>,
    ticks: u64,
    /// The object's finite-element body, when it is deformable.
    soft: Option<SoftFood>,
    soft_error: Option<String>,
    /// The palm's pose at the end of each sub-step of the coming tick, when an arm carries it.
    palm_targets: Vec<Pose>,
    /// Every joint's limit row to the solver every step, not only near a stop (what the near-stop
    /// rule must give the same results as; tests).
    all_stop_rows: bool,
}

/// The crate's colliders: they touch the food only.
const CRATE_GROUP: Group = Group::GROUP_3;

/// The pose of `[x, y, z, qx, qy, qz, qw]` (cell frame, m).
fn pose7(p: &[f64; 7]) -> Pose {
    Pose::from_parts(Vector::new(p[0] as f32, p[1] as f32, p[2] as f32), Rotation::from_xyzw(p[3] as f32, p[4] as f32, p[5] as f32, p[6] as f32))
}

impl SimWorld {
    /// Builds the hand at the pre-grasp posture (thesis order, rad) and, if given, the object
    /// between the distal pads, weightless until [`SimWorld::set_gravity`].
    pub fn build(model: &HandModel, settings: &SimSettings, control_rate_hz: f64, pregrasp: &[f64; NUM_JOINTS], food: Option<&FoodSample>) -> Self {
        let mut world = Self::physics(settings);
        let substeps = (settings.physics_hz / control_rate_hz).round().max(1.0) as usize;
        let (servos, locked, pads, link_bodies) = Self::build_hand(&mut world, model, settings, pregrasp);
        let mut sim = Self {
            world,
            servos,
            locked,
            pads,
            link_bodies,
            object: None,
            settings: settings.clone(),
            substeps,
            gravity_on: false,
            texel_scratch: Vec::new(),
            object_compliance: None,
            distances: vec![Vec::new(); NUM_PADS],
            distances_tick: None,
            ticks: 0,
            soft: None,
            soft_error: None,
            palm_targets: Vec::new(),
            all_stop_rows: false,
        };
        sim.sync_collider_poses();
        if let Some(food) = food {
            let centre = sim.object_centre(model, pregrasp, food);
            sim.spawn_object(food, centre);
        }
        sim
    }

    /// An empty world with the solver set up for a pinch grasp (README, "The simulated
    /// hand").
    fn physics(settings: &SimSettings) -> PhysicsWorld {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -settings.gravity_m_s2 as f32);
        let ip = &mut world.integration_parameters;
        ip.dt = (1.0 / settings.physics_hz) as f32;
        ip.num_solver_iterations = settings.solver_iterations;
        // A sliding object must have its contacts found again every step: rapier's contact
        // recycling keeps a pair's old contact points until the bodies have moved by several
        // slops, and an object slipping along a pad then leans on a pad that is no longer
        // under it (it slid off the fingertip and still hung there).
        ip.contact_recycling = false;
        ip.length_unit = settings.length_unit_m as f32;
        ip.warmstart_joints = settings.warmstart_joints;
        // Friction in both solver passes: with soft contacts the pads' squeeze is carried by the
        // biased (penetration-correcting) pass, and friction solved only in the relax pass then
        // holds a fraction of what μ·N should (a pinched cylinder crept upward out of the
        // fingertips at 8 N; the parallel-pad minimum came out 8 % under m·g/(2μ)).
        ip.friction_in_bias_pass = true;
        ip.contact_softness = SpringCoefficients { natural_frequency: settings.contact_natural_frequency_hz as f32, damping_ratio: 1.0 };
        world
    }

    /// The hand's links as bodies (or fused into their parent's, `lock_idle_joints`), their
    /// colliders and pads, and a servoed revolute joint per moving link: `(servos, locked
    /// joints with their angle, pads, each link's body and its frame in it)`.
    #[allow(clippy::type_complexity)]
    fn build_hand(
        world: &mut PhysicsWorld,
        model: &HandModel,
        settings: &SimSettings,
        pregrasp: &[f64; NUM_JOINTS],
    ) -> (Vec<Servo>, Vec<(usize, f32)>, Vec<Pad>, Vec<(RigidBodyHandle, Pose)>) {
        let hand_groups = InteractionGroups::new(HAND_GROUP, OBJECT_GROUP, InteractionTestMode::And);
        let distal_radius = settings.distal_pad_radius_mm.map(|r| ((r * 1e-3) as f32, settings.distal_pad_dome));

        let mut bodies: Vec<RigidBodyHandle> = Vec::with_capacity(model.links.len());
        // Forward kinematics at the pre-grasp posture.
        let poses = link_poses(model, pregrasp);
        // Pose of each link's frame in the frame of the body that carries it (a locked link
        // rides on its parent's body).
        let mut offsets: Vec<Pose> = Vec::with_capacity(model.links.len());
        let mut servos = Vec::new();
        let mut locked = Vec::new();
        let mut pads = Vec::new();
        for (index, link) in model.links.iter().enumerate() {
            let pose = poses[index];
            let q0 = link.joint.as_ref().map_or(0.0, |j| (pregrasp[FIRMWARE_TO_THESIS[j.firmware_axis]] as f32).clamp(j.lower, j.upper));
            let lock = settings.lock_idle_joints && link.joint.as_ref().is_some_and(|j| !PINCH_THESIS_JOINTS.contains(&FIRMWARE_TO_THESIS[j.firmware_axis]));
            if let (true, Some(parent), Some(j)) = (lock, link.parent, &link.joint) {
                // Fused into the parent at its pre-grasp angle: no joint for the solver.
                let body = bodies[parent];
                let offset = offsets[parent] * poses[parent].inverse() * pose;
                bodies.push(body);
                offsets.push(offset);
                locked.push((j.firmware_axis, q0));
                Self::add_colliders(world, link, body, offset, hand_groups, distal_radius, &mut pads);
                continue;
            }
            let builder = if link.parent.is_none() { RigidBodyBuilder::fixed() } else { RigidBodyBuilder::dynamic() };
            let body = world.insert_body(builder.pose(pose).can_sleep(false).additional_mass_properties(MassProperties::new(
                link.com,
                link.mass.max(1e-3),
                link.inertia.max(Vector::splat(1e-7)) + Vector::splat(if link.parent.is_some() { settings.armature_kg_m2 as f32 } else { 0.0 }),
            )));
            bodies.push(body);
            offsets.push(Pose::IDENTITY);
            Self::add_colliders(world, link, body, Pose::IDENTITY, hand_groups, distal_radius, &mut pads);
            if let (Some(parent), Some(j)) = (link.parent, &link.joint) {
                servos.push(Self::servo(world, j, bodies[parent], offsets[parent], body, q0, settings));
            }
        }
        let link_bodies = bodies.into_iter().zip(offsets).collect();
        (servos, locked, pads, link_bodies)
    }

    /// The revolute joint of a link on its parent's body (which carries the parent link at
    /// `parent_offset`), starting at the pre-grasp angle `q0`, with its servo's state.
    fn servo(
        world: &mut PhysicsWorld,
        j: &crate::model::JointModel,
        parent: RigidBodyHandle,
        parent_offset: Pose,
        body: RigidBodyHandle,
        q0: f32,
        settings: &SimSettings,
    ) -> Servo {
        // Align the joint frame's x axis with the URDF axis: rapier revolutes about x.
        let align = Pose::from_rotation(Rotation::from_rotation_arc(Vector::X, j.axis));
        let frame1 = parent_offset * j.origin * align;
        // In the child frame the joint frame is rotated back by the pre-grasp angle, so
        // the joint starts at q0 without violating its constraint.
        let frame2 = Pose::from_rotation(Rotation::from_axis_angle(j.axis, -q0)) * align;
        let max_torque = j.effort.min(settings.max_joint_torque_nm as f32);
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame1)
            .local_frame2(frame2)
            .limits(JointAxis::AngX, [j.lower - q0, j.upper - q0])
            .motor_model(JointAxis::AngX, MotorModel::ForceBased)
            .motor_max_force(JointAxis::AngX, max_torque)
            .contacts_enabled(false)
            .build();
        let handle = world.insert_impulse_joint(parent, body, joint);
        Servo {
            handle,
            parent,
            child: body,
            frame1,
            frame2,
            q_offset: q0,
            firmware_axis: j.firmware_axis,
            lower: j.lower,
            upper: j.upper,
            max_torque,
            max_velocity: j.velocity,
            reference: q0,
            mode: JointMode::Position { position_rad: f64::from(q0) },
        }
    }

    /// Where the episode's object goes: midway between the distal pads as the placement says.
    fn object_centre(&self, model: &HandModel, pregrasp: &[f64; NUM_JOINTS], food: &FoodSample) -> Vector {
        let [_, width, _] = food.shape.extents_m();
        let pinch = match self.settings.placement {
            Placement::OpenHand => None,
            Placement::PinchPoint => pinch_point(model, pregrasp, (0.5 * width) as f32),
            Placement::ParallelPinch => model.kinematics.parallel_pinch(pregrasp, width).map(|p| {
                let [x, y, z] = p.centre_palm_m;
                palm_pose().transform_point(Vector::new(x as f32, y as f32, z as f32))
            }),
        };
        pinch.unwrap_or_else(|| {
            let (l, r) = (self.pad_pose(5).map_or(Vector::ZERO, |p| p.translation), self.pad_pose(1).map_or(Vector::ZERO, |p| p.translation));
            (l + r) * 0.5
        })
    }

    fn add_colliders(
        world: &mut PhysicsWorld,
        link: &LinkModel,
        body: RigidBodyHandle,
        offset: Pose,
        groups: InteractionGroups,
        distal_radius: Option<(f32, bool)>,
        pads: &mut Vec<Pad>,
    ) {
        for c in &link.colliders {
            let he = c.half_extents;
            // The sensing face is the one facing the palm centre: −x on fingers, +x on the
            // thumb (URDF convention). Pads are mounted on the flexion side of the link.
            let face_x = if c.pose.translation.x < 0.0 { -he.x } else { he.x };
            let curved = c.pad.filter(|i| i % 2 == 1).and(distal_radius);
            let curvature_radius = curved.map(|(r, _)| r);
            let dome = curved.is_some_and(|(_, d)| d);
            let (shape, local) = match curved {
                // A curved fingertip pad whose apex is the pad's face centre: a dome (a ball,
                // of which only the cap within the pad's outline is ever touched) or a
                // cylinder across the finger.
                Some((r, dome)) => (
                    if dome { ColliderBuilder::ball(r) } else { ColliderBuilder::cylinder(he.y, r) },
                    Pose::from_translation(Vector::new(face_x - face_x.signum() * r, 0.0, 0.0)),
                ),
                None => (ColliderBuilder::cuboid(he.x, he.y, he.z), Pose::IDENTITY),
            };
            let handle = world.insert_collider(shape.position(offset * c.pose * local).density(0.0).friction(1.0).collision_groups(groups).build(), Some(body));
            if let Some(index) = c.pad {
                let (cells_x, cells_y) = pad_cells(index);
                let geometry = PadGeometry {
                    cells_x,
                    cells_y,
                    face_x,
                    pitch_x: 2.0 * he.y / cells_x as f32,
                    pitch_y: 2.0 * he.z / cells_y as f32,
                    curvature_radius,
                    dome,
                };
                while pads.len() <= index {
                    pads.push(Pad { collider: ColliderHandle::invalid(), geometry, frame: Pose::IDENTITY, force_accum: 0.0 });
                }
                pads[index] = Pad { collider: handle, geometry, frame: local.inverse(), force_accum: 0.0 };
            }
        }
    }

    fn sync_collider_poses(&mut self) {
        let w = &mut self.world;
        for (_, body) in w.bodies.iter() {
            for &ch in body.colliders() {
                if let Some(c) = w.colliders.get_mut(ch)
                    && let Some(rel) = c.position_wrt_parent().copied()
                {
                    c.set_position(*body.position() * rel);
                }
            }
        }
    }

    /// World pose of pad `index`'s collider.
    pub fn pad_pose(&self, index: usize) -> Option<Pose> {
        let pad = self.pads.get(index)?;
        self.world.colliders.get(pad.collider).map(|c| *c.position() * pad.frame)
    }

    fn spawn_object(&mut self, food: &FoodSample, centre: Vector) {
        // The body's y axis is the object's length, laid along the world x axis (across the
        // pinch); body −x is the object's width (the pinch direction), z is up.
        let rotation = Rotation::from_rotation_z(-std::f32::consts::FRAC_PI_2);
        let body = self
            .world
            .insert_body(RigidBodyBuilder::dynamic().pose(Pose::from_parts(centre, rotation)).gravity_scale(0.0).can_sleep(false).linear_damping(0.0));
        let shape = match food.shape {
            FoodShape::Cylinder { radius_m, length_m } => ColliderBuilder::cylinder(0.5 * length_m as f32, radius_m as f32),
            FoodShape::Capsule { radius_m, length_m } => ColliderBuilder::capsule_y((0.5 * length_m - radius_m).max(0.0) as f32, radius_m as f32),
            FoodShape::Ellipsoid { length_m, width_m, height_m } => {
                // rapier has no ellipsoid: the convex hull of 24 × 48 points on its surface.
                let (a, b, c) = (0.5 * length_m as f32, 0.5 * width_m as f32, 0.5 * height_m as f32);
                let mut points = vec![Vector::new(0.0, a, 0.0), Vector::new(0.0, -a, 0.0)];
                for i in 1..24 {
                    let polar = std::f32::consts::PI * i as f32 / 24.0;
                    for j in 0..48 {
                        let azimuth = std::f32::consts::TAU * j as f32 / 48.0;
                        points.push(Vector::new(b * polar.sin() * azimuth.cos(), a * polar.cos(), c * polar.sin() * azimuth.sin()));
                    }
                }
                ColliderBuilder::convex_hull(&points).unwrap_or_else(|| ColliderBuilder::ball(b.min(c)))
            }
        };
        self.object_compliance = Some(food.compliance);
        // A deformable food: its mesh (built once per shape) and the hook that lets the pads
        // indent it. A mesh that cannot be built is reported by `soft_error` (the backend then
        // stops the study with it).
        self.soft = None;
        self.soft_error = None;
        if let Some(tissue) = &food.soft {
            match SoftFood::new(&food.shape.scaled(1.0 / food.scale), tissue, food.scale) {
                Ok(s) => self.soft = Some(s),
                Err(e) => self.soft_error = Some(e),
            }
        }
        let shape = if self.soft.is_some() { shape.active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS) } else { shape };
        self.world.integration_parameters.contact_softness.damping_ratio = food.compliance.damping_ratio as f32;
        let collider = self.world.insert_collider(
            shape
                .mass(food.mass_kg as f32)
                .friction(food.friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(InteractionGroups::new(OBJECT_GROUP, HAND_GROUP, InteractionTestMode::And))
                .build(),
            Some(body),
        );
        self.object = Some((body, collider));
    }

    /// Puts the palm on an arm: from now on it moves where [`SimWorld::carry_palm_through`]
    /// says (a position-driven kinematic body, which the fingers' joints follow), and the
    /// `boxes` (the crate's floor and walls, centre and full size, m) stand in the cell for
    /// the food to rest on.
    pub fn mount_on_arm(&mut self, boxes: &[([f64; 3], [f64; 3])]) {
        if let Some(&(palm, _)) = self.link_bodies.first()
            && let Some(body) = self.world.bodies.get_mut(palm)
        {
            body.set_body_type(rapier3d::dynamics::RigidBodyType::KinematicPositionBased, true);
        }
        let fixed = self.world.insert_body(RigidBodyBuilder::fixed());
        for (centre, size) in boxes {
            let c = ColliderBuilder::cuboid(0.5 * size[0] as f32, 0.5 * size[1] as f32, 0.5 * size[2] as f32)
                .position(Pose::from_translation(Vector::new(centre[0] as f32, centre[1] as f32, centre[2] as f32)))
                .friction(1.0)
                .collision_groups(InteractionGroups::new(CRATE_GROUP, OBJECT_GROUP, InteractionTestMode::And))
                .build();
            self.world.insert_collider(c, Some(fixed));
        }
        if let Some((_, obj)) = self.object
            && let Some(c) = self.world.colliders.get_mut(obj)
        {
            c.set_collision_groups(InteractionGroups::new(OBJECT_GROUP, HAND_GROUP | CRATE_GROUP, InteractionTestMode::And));
        }
    }

    /// Moves the whole hand, as it stands, so that its palm is at `palm` (cell frame,
    /// `[x, y, z, qx, qy, qz, qw]`): where the arm starts the episode. Only before the new
    /// world's first step (nothing moves, nothing touches yet).
    pub fn place_palm(&mut self, palm: &[f64; 7]) {
        let Some(&(palm_body, _)) = self.link_bodies.first() else { return };
        let Some(now) = self.world.bodies.get(palm_body).map(|b| *b.position()) else { return };
        let delta = pose7(palm) * now.inverse();
        // A link fused into its parent shares the parent's body: each body moves once.
        let mut bodies: Vec<_> = self.link_bodies.iter().map(|&(b, _)| b).collect();
        bodies.sort_by_key(|b| b.into_raw_parts());
        bodies.dedup();
        for body in bodies {
            if let Some(b) = self.world.bodies.get_mut(body) {
                let moved = delta * *b.position();
                b.set_position(moved, true);
                if body == palm_body {
                    b.set_next_kinematic_position(moved);
                }
            }
        }
    }

    /// The palm's pose (cell frame, `[x, y, z, qx, qy, qz, qw]`) at the end of each of the
    /// coming tick's sub-steps ([`SimWorld::substeps`] of them).
    pub fn carry_palm_through(&mut self, poses: &[[f64; 7]]) {
        self.palm_targets = poses.iter().map(pose7).collect();
    }

    /// Physics sub-steps per control tick.
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Switches gravity on the object on or off (the placing protocol).
    pub fn set_gravity(&mut self, on: bool) {
        if on == self.gravity_on {
            return;
        }
        self.gravity_on = on;
        if let Some((b, _)) = self.object
            && let Some(body) = self.world.bodies.get_mut(b)
        {
            body.set_gravity_scale(if on { 1.0 } else { 0.0 }, true);
        }
    }

    /// Takes this tick's commands (thesis order).
    ///
    /// A zero-velocity command arriving after motion means "stop here", as on the SDH: the
    /// servo reference snaps to the measured angle once, so a finger that was pushing stops
    /// pushing instead of holding on to its wound-up reference.
    pub fn command(&mut self, joints: &[JointMode; NUM_JOINTS]) {
        for s in &mut self.servos {
            let mode = joints[FIRMWARE_TO_THESIS[s.firmware_axis]];
            if mode == JointMode::HOLD && s.mode != JointMode::HOLD {
                let (q, _) = joint_angle(&self.world, s);
                s.reference = q.clamp(s.lower, s.upper);
            }
            s.mode = mode;
        }
    }

    /// Advances one control tick: servo updates and physics sub-steps, pad forces averaged.
    pub fn step_tick(&mut self) {
        let dt = self.world.integration_parameters.dt;
        let k = self.settings.servo_stiffness_nm_per_rad as f32;
        let d = self.settings.servo_damping_nms_per_rad as f32;
        let k_hold = self.settings.holding_stiffness_nm_per_rad as f32;
        let tau_hold = self.settings.holding_torque_nm as f32;
        self.pads.iter_mut().for_each(|p| p.force_accum = 0.0);
        let palm_targets = std::mem::take(&mut self.palm_targets);
        for step in 0..self.substeps {
            if let (Some(target), Some(&(palm, _))) = (palm_targets.get(step), self.link_bodies.first())
                && let Some(body) = self.world.bodies.get_mut(palm)
            {
                body.set_next_kinematic_position(*target);
            }
            // Full solver iterations only while the object touches the hand (or is about to:
            // rapier's predictive contacts appear ~2 mm before impact); a hand moving through
            // air needs few.
            let touching = self.object.is_some_and(|(_, obj)| self.world.narrow_phase.contact_pairs_with(obj).any(|p| p.has_any_active_contact()));
            self.world.integration_parameters.num_solver_iterations =
                if touching { self.settings.solver_iterations } else { self.settings.free_solver_iterations.clamp(1, self.settings.solver_iterations.max(1)) };
            for s in &mut self.servos {
                let (q, rate) = joint_angle(&self.world, s);
                // A joint told to stay put holds like the SDH's self-locking gears: stiffer and
                // with the holding torque, so a finger is not folded back by its own distal
                // motor's reaction.
                let (k, max_torque) = if s.mode == JointMode::HOLD { (k_hold, tau_hold.max(s.max_torque)) } else { (k, s.max_torque) };
                let (target_vel, reference) = match s.mode {
                    JointMode::Velocity { velocity_rad_s, .. } => {
                        let v = (velocity_rad_s as f32).clamp(-s.max_velocity, s.max_velocity);
                        // Anti-windup: the reference never runs further ahead of the joint than
                        // the torque limit can pull it.
                        let lead = max_torque / k;
                        let r = (s.reference + v * dt).clamp(q - lead, q + lead).clamp(s.lower, s.upper);
                        (v, r)
                    }
                    JointMode::Position { position_rad } => {
                        let target = (position_rad as f32).clamp(s.lower, s.upper);
                        let step = s.max_velocity * dt;
                        let r = s.reference + (target - s.reference).clamp(-step, step);
                        let v = if (target - r).abs() > 1e-6 { (target - r).signum() * s.max_velocity } else { 0.0 };
                        (v, r)
                    }
                };
                s.reference = reference;
                // The mechanical stops: rapier builds, linearises and solves a limit row for every
                // sub-step whatever the angle, and inside the limits that row is bounded to zero
                // impulse (it acts once the angle is past a stop), so it is handed to the solver
                // only within reach of a stop this step (README "The fourth round").
                let near_stop = self.all_stop_rows || near_stop(q, rate, dt, s.lower, s.upper);
                if let Some(j) = self.world.impulse_joints.get_mut(s.handle, true) {
                    j.data.set_motor(JointAxis::AngX, reference - s.q_offset, target_vel, k, d);
                    j.data.set_motor_max_force(JointAxis::AngX, max_torque);
                    j.data.limit_axes.set(JointAxesMask::ANG_X, near_stop);
                }
            }
            match (&self.soft, self.object) {
                (Some(soft), Some((_, obj))) => {
                    let mut pads = [(ColliderHandle::invalid(), 0.0f32); NUM_PADS];
                    for (i, p) in self.pads.iter().enumerate().take(NUM_PADS) {
                        pads[i] = (p.collider, soft.offset_m[i] as f32);
                    }
                    self.world.step_with_events(&IndentHook { object: obj, pads }, &());
                }
                _ => self.world.step(),
            }
            let mut step_force = [0.0f64; NUM_PADS];
            if let Some((_, obj)) = self.object {
                for (i, p) in self.pads.iter_mut().enumerate() {
                    if let Some(pair) = self.world.narrow_phase.contact_pair(p.collider, obj) {
                        let impulse: f32 = pair.solver_manifolds().iter().flat_map(|m| m.points.iter()).map(|c| c.data.impulse).sum();
                        let f = f64::from(impulse.max(0.0) / dt);
                        p.force_accum += f;
                        if i < NUM_PADS {
                            step_force[i] = f;
                        }
                    }
                }
            }
            self.solve_soft(&step_force);
        }
        let n = self.substeps as f64;
        self.pads.iter_mut().for_each(|p| p.force_accum /= n);
        if let Some(soft) = &mut self.soft {
            soft.account_damage();
        }
        self.ticks += 1;
    }

    /// The deformable object's contact problem at the pads' new poses, and the offsets for
    /// the next step from the forces the solver transmitted in this one.
    fn solve_soft(&mut self, step_force: &[f64; NUM_PADS]) {
        let (Some(soft), Some((_, obj))) = (self.soft.as_mut(), self.object) else { return };
        let Some(object_pose) = self.world.colliders.get(obj).map(|c| *c.position()) else { return };
        let mut contacts: Vec<PadContact<'_>> = Vec::with_capacity(NUM_PADS);
        for (i, p) in self.pads.iter().enumerate().take(NUM_PADS) {
            let near = step_force[i] > 0.0 || soft.offset_m[i] > 0.0 || self.world.narrow_phase.contact_pair(p.collider, obj).is_some();
            if let (true, Some(c)) = (near, self.world.colliders.get(p.collider)) {
                let bound = c.shape().compute_local_bounding_sphere();
                contacts.push(PadContact { index: i, shape: c.shape(), pose: *c.position(), bound_m: bound.center.length() + bound.radius });
            }
        }
        soft.solve(&object_pose, &contacts);
        soft.update_offsets(step_force);
    }

    /// The deformable object's state (`None` for a rigid one).
    pub fn soft(&self) -> Option<&SoftFood> {
        self.soft.as_ref()
    }

    /// Why the object is rigid although its food asked for a soft body, if it is.
    pub fn soft_error(&self) -> Option<&str> {
        self.soft_error.as_deref()
    }

    /// Joint angles and velocities, thesis order.
    pub fn joint_state(&self) -> ([f64; NUM_JOINTS], [f64; NUM_JOINTS]) {
        let mut q = [0.0; NUM_JOINTS];
        let mut v = [0.0; NUM_JOINTS];
        for s in &self.servos {
            let t = FIRMWARE_TO_THESIS[s.firmware_axis];
            let (angle, rate) = joint_angle(&self.world, s);
            q[t] = f64::from(angle);
            v[t] = f64::from(rate);
        }
        for &(axis, angle) in &self.locked {
            q[FIRMWARE_TO_THESIS[axis]] = f64::from(angle);
        }
        (q, v)
    }

    /// Forgets this tick's texel-to-object distances, so the next reading computes them again
    /// (benchmarks measure the whole per-tick cost with it).
    pub fn forget_sensing(&mut self) {
        self.distances_tick = None;
    }

    /// Texel-to-object distances of every loaded pad for the last tick (computed once).
    fn update_distances(&mut self) {
        if self.distances_tick == Some(self.ticks) {
            return;
        }
        self.distances_tick = Some(self.ticks);
        let object = self.object.and_then(|(_, c)| self.world.colliders.get(c)).map(|c| (c.shape(), *c.position()));
        for (i, pad) in self.pads.iter().enumerate().take(NUM_PADS) {
            let d = &mut self.distances[i];
            d.clear();
            let Some(pose) = self.world.colliders.get(pad.collider).map(|c| *c.position() * pad.frame) else { continue };
            if let (Some((shape, obj_pose)), true) = (object, pad.force_accum > 0.0) {
                texel_distances(&pad.geometry, &pose, shape, &obj_pose, d);
            }
        }
    }

    /// The six pads' raw texels from the last tick's contact forces.
    pub fn read_texels(&mut self, cal: &PadCalibration, out: &mut [Vec<u16>; NUM_PADS]) {
        self.update_distances();
        let skin = (self.settings.pad_skin_mm * 1e-3) as f32;
        let object_pose = self.object.and_then(|(_, c)| self.world.colliders.get(c)).map(|c| *c.position());
        for (i, pad) in self.pads.iter().enumerate().take(NUM_PADS) {
            if pad.force_accum > 0.0 && !self.distances[i].is_empty() {
                let soft_spread = match (&self.soft, object_pose, self.world.colliders.get(pad.collider)) {
                    (Some(soft), Some(obj), Some(c)) => {
                        soft_texels(soft, &obj, i, &pad.geometry, &(*c.position() * pad.frame), pad.force_accum, &mut self.texel_scratch)
                    }
                    _ => false,
                };
                if !soft_spread {
                    spread_force(&pad.geometry, &self.distances[i], pad.force_accum, skin, &mut self.texel_scratch);
                }
                to_raw(&self.texel_scratch, cal, &mut out[i]);
            } else {
                out[i].iter_mut().for_each(|v| *v = 0);
            }
        }
    }

    /// The highest pressure the pads put on the food over the last tick, kPa. The solver
    /// treats the object as rigid; its flesh gives `F/k` under a pad force `F` (stiffness
    /// `k`), so the food carries the load over the pad's skin widened by that give — a soft
    /// food under a firm pinch spreads the load wider, with a lower peak. This is what bruises
    /// it; the texels report the pad's own, unwidened reading.
    pub fn food_peak_pressure_kpa(&mut self, cal: &PadCalibration) -> f64 {
        if let Some(soft) = &self.soft {
            return soft.peak_pressure_kpa();
        }
        self.update_distances();
        let skin = self.settings.pad_skin_mm * 1e-3;
        let stiffness = self.object_compliance.map_or(f64::INFINITY, |c| c.stiffness_n_per_m);
        let mut peak: f64 = 0.0;
        for (i, pad) in self.pads.iter().enumerate().take(NUM_PADS) {
            if pad.force_accum.is_nan() || pad.force_accum <= 0.0 || self.distances[i].is_empty() {
                continue;
            }
            let give = (pad.force_accum / stiffness).min(0.02);
            spread_force(&pad.geometry, &self.distances[i], pad.force_accum, (skin + give) as f32, &mut self.texel_scratch);
            peak = peak.max(self.texel_scratch.iter().copied().fold(0.0, f64::max));
        }
        peak / cal.texel_area_m2() * 1e-3
    }

    /// The physical normal force on pad `index` over the last tick, N.
    pub fn pad_force_n(&self, index: usize) -> f64 {
        self.pads.get(index).map_or(0.0, |p| p.force_accum)
    }

    /// Normal force on the object from hand colliders that are not pads (the link boxes), N,
    /// over the last sub-step: a held object should touch the pads only.
    pub fn non_pad_contact_n(&self) -> f64 {
        let Some((_, obj)) = self.object else { return 0.0 };
        let dt = self.world.integration_parameters.dt;
        let is_pad = |c: ColliderHandle| self.pads.iter().any(|p| p.collider == c);
        self.world
            .narrow_phase
            .contact_pairs_with(obj)
            .filter(|pair| !is_pad(if pair.collider1 == obj { pair.collider2 } else { pair.collider1 }))
            .flat_map(|pair| pair.manifolds().iter().flat_map(|m| m.points.iter()))
            .map(|p| f64::from(p.data.impulse.max(0.0) / dt))
            .sum()
    }

    /// Every model link's world pose as the physics has it, `[x, y, z, qx, qy, qz, qw]`, in
    /// the model's link order (a fused link rides on its parent's body).
    pub fn link_poses(&self) -> Vec<[f64; 7]> {
        self.link_bodies
            .iter()
            .filter_map(|&(b, offset)| self.world.bodies.get(b).map(|body| *body.position() * offset))
            .map(|p| {
                let (t, r) = (p.translation, p.rotation);
                [t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f64::from)
            })
            .collect()
    }

    /// The object's world pose, `[x, y, z, qx, qy, qz, qw]` (m; body y along its length).
    pub fn object_pose(&self) -> Option<[f64; 7]> {
        let b = self.object.and_then(|(b, _)| self.world.bodies.get(b))?;
        let (t, r) = (b.translation(), b.rotation());
        Some([t.x, t.y, t.z, r.x, r.y, r.z, r.w].map(f64::from))
    }

    /// The object's world position, m.
    pub fn object_position(&self) -> Option<Vector> {
        self.object.and_then(|(b, _)| self.world.bodies.get(b)).map(|b| b.translation())
    }

    /// Angle between the two distal pads' sensing normals and the horizontal, rad: 0 when the
    /// pads are parallel to gravity, positive when they cradle the object.
    pub fn distal_pad_tilt_rad(&self) -> Option<f64> {
        let l = self.pad_pose(5)?;
        let r = self.pad_pose(1)?;
        let tilt = |p: Pose| {
            let n = p.rotation * Vector::new(-1.0, 0.0, 0.0);
            f64::from(n.z.asin())
        };
        Some(0.5 * (tilt(l) + tilt(r)))
    }
}

/// Per-texel forces of pad `index` from the deformable object's contact pressure: the mesh's
/// nodal pressure interpolated at every texel centre, times the texel's area, scaled so the
/// texels sum to the pad's contact force. `false` if no texel lies under a pressed node
/// (the caller then spreads the force geometrically).
fn soft_texels(soft: &SoftFood, object_pose: &Pose, index: usize, pad: &PadGeometry, pad_pose: &Pose, force_n: f64, out: &mut Vec<f64>) -> bool {
    out.clear();
    let area = f64::from(pad.pitch_x * pad.pitch_y);
    for iy in 0..pad.cells_y {
        for ix in 0..pad.cells_x {
            let p = pad_pose.transform_point(pad.texel_centre(ix, iy));
            out.push(soft.pressure_at(object_pose, index, p) * area);
        }
    }
    let total: f64 = out.iter().sum();
    if total > 0.0 {
        let k = force_n / total;
        out.iter_mut().for_each(|v| *v *= k);
        true
    } else {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use liftcell_core::hand::JointMode;

    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};
    const PRE: [f64; 7] = [FRAC_PI_2, -FRAC_PI_2, 0.0, -FRAC_PI_4, FRAC_PI_6, -FRAC_PI_4, FRAC_PI_6];

    fn model() -> HandModel {
        HandModel::from_urdf(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/sdh/sdh.urdf"))).unwrap()
    }

    fn lettuce() -> FoodSample {
        FoodSample {
            type_name: "cyl".into(),
            type_index: 0,
            scale: 1.0,
            shape: FoodShape::Cylinder { radius_m: 0.035, length_m: 0.14 },
            mass_kg: 0.5,
            friction: 0.5,
            compliance: liftcell_core::food::Compliance { stiffness_n_per_m: 4000.0, damping_ratio: 1.0 },
            damage_pressure_kpa: 60.0,
            soft: None,
        }
    }

    #[test]
    fn the_palm_hangs_upside_down_and_the_pregrasp_is_reached() {
        let w = SimWorld::build(&model(), &SimSettings::default(), 30.0, &PRE, None);
        let (q, _) = w.joint_state();
        for i in 0..7 {
            assert!((q[i] - PRE[i]).abs() < 1e-5, "joint {i}: {} vs {}", q[i], PRE[i]);
        }
        // Distal pads below the palm (fingers point down), mirrored about the pinch plane.
        let l = w.pad_pose(5).unwrap().translation;
        let r = w.pad_pose(1).unwrap().translation;
        assert!(l.z < 0.4 && r.z < 0.4);
        assert!((l.y + r.y).abs() < 1e-5 && l.y.abs() > 0.05);
    }

    #[test]
    fn raw_texels_add_up_to_the_physical_pad_force() {
        let mut w = SimWorld::build(&model(), &SimSettings::default(), 30.0, &PRE, Some(&lettuce()));
        let mut checked = 0;
        squeeze_checking_texels(&mut w, |_, _, raw| {
            assert!(raw.iter().filter(|&&v| v > 0).count() >= 2, "a patch, not a point");
            checked += 1;
        });
        assert!(checked > 10, "the fingers never squeezed the object ({checked} loaded samples)");
    }

    #[test]
    fn a_soft_object_is_indented_and_its_texels_add_up_to_the_contact_force() {
        let tissue =
            liftcell_core::food::SoftBody { young_modulus_kpa: 150.0, poisson_ratio: 0.25, yield_stress_kpa: 20.0, bruise_volume_mm3: 500.0, cell_mm: 10.0 };
        let food = FoodSample { soft: Some(tissue), ..lettuce() };
        // A moderate steady squeeze (the closing servos' torque capped so the grip settles
        // near 10 N per pad, the force a head is held with; at the full 6 N·m the armature-
        // laden drives crush it with 40 N).
        let settings = SimSettings { max_joint_torque_nm: 1.5, ..SimSettings::default() };
        let mut w = SimWorld::build(&model(), &settings, 30.0, &PRE, Some(&food));
        assert!(w.soft().is_some(), "{:?}", w.soft_error());
        // (pad force, loaded texels, indentation, mesh push-back) of every loaded sample.
        let mut samples = Vec::new();
        squeeze_checking_texels(&mut w, |w, pad, raw| {
            let soft = w.soft().unwrap();
            samples.push((w.pad_force_n(pad), raw.iter().filter(|&&v| v > 0).count(), soft.offset_m[pad], soft.fem_force_n(pad)));
        });
        assert!(samples.len() > 20, "the fingers never squeezed the object ({} loaded samples)", samples.len());
        // The mesh pushes back with the force the solver transmits (the last 20 samples: a
        // steady squeeze), and the pads sink into the food.
        let tail = &samples[samples.len() - 20..];
        let (solver, mesh): (f64, f64) = tail.iter().fold((0.0, 0.0), |(a, b), s| (a + s.0, b + s.3));
        assert!((mesh - solver).abs() <= 0.05 * solver, "mesh {mesh} N vs solver {solver} N over the steady squeeze");
        assert!(tail.iter().all(|s| s.2 > 0.5e-3), "the pads did not indent the food: {tail:?}");
        // The patch widens as the food gives.
        let light = samples.iter().filter(|s| s.0 < 5.0).map(|s| s.1).min();
        let firm = samples.iter().filter(|s| s.0 > 10.0).map(|s| s.1).max();
        let (Some(light), Some(firm)) = (light, firm) else { panic!("no light and firm samples: {samples:?}") };
        assert!(firm > light, "loaded texels: {light} under a light touch, {firm} under a firm one");
    }

    #[test]
    fn the_stops_go_to_the_solver_near_them_only_and_nothing_moves_for_it() {
        let sample = lettuce();
        let mut lean = SimWorld::build(&model(), &SimSettings::default(), 30.0, &PRE, Some(&sample));
        let mut full = SimWorld::build(&model(), &SimSettings::default(), 30.0, &PRE, Some(&sample));
        full.all_stop_rows = true;
        // Squeeze the object, then drive the proximal joints onto their lower stops (opening)
        // and the distal ones onto their upper stops.
        let squeeze = closing_command();
        let mut onto_stops = squeeze;
        for (j, stop) in [(3, -FRAC_PI_2), (5, -FRAC_PI_2), (4, FRAC_PI_2), (6, FRAC_PI_2)] {
            onto_stops[j] = JointMode::Position { position_rad: stop };
        }
        let mut closest = f64::INFINITY;
        for tick in 0..240 {
            let cmd = if tick < 60 { &squeeze } else { &onto_stops };
            lean.command(cmd);
            full.command(cmd);
            lean.step_tick();
            full.step_tick();
            let (q, v) = lean.joint_state();
            let (fq, fv) = full.joint_state();
            assert_eq!((q.map(f64::to_bits), v.map(f64::to_bits)), (fq.map(f64::to_bits), fv.map(f64::to_bits)), "tick {tick}: the joints moved apart");
            for pad in 0..NUM_PADS {
                assert_eq!(lean.pad_force_n(pad).to_bits(), full.pad_force_n(pad).to_bits(), "tick {tick}: pad {pad}'s force");
            }
            for j in [3, 4, 5, 6] {
                closest = closest.min(FRAC_PI_2 - q[j].abs());
            }
            // A stop holds: no joint goes past one by more than the solver's give.
            assert!(q.iter().all(|a| a.abs() <= FRAC_PI_2 + 0.01), "tick {tick}: past a stop: {q:?}");
        }
        // The joints did come within the margin, so the rows were handed over and taken back.
        assert!(closest < f64::from(STOP_MARGIN_RAD) / 4.0, "no joint came near its stop (closest {closest} rad)");
    }

    #[test]
    fn a_joint_turning_fast_keeps_its_stop_from_further_away() {
        let dt = 1.0 / 60.0;
        assert!(!near_stop(0.0, 0.0, dt, -1.0, 1.0));
        assert!(near_stop(0.95, 0.0, dt, -1.0, 1.0));
        assert!(near_stop(-0.95, 0.0, dt, -1.0, 1.0));
        // 0.3 rad from the stop, at 9 rad/s: 0.1 + 2 · 0.15 rad of reach.
        assert!(!near_stop(0.7, 0.0, dt, -1.0, 1.0));
        assert!(near_stop(0.7, 9.0, dt, -1.0, 1.0));
        assert!(near_stop(f32::NAN, 0.0, dt, -1.0, 1.0));
        assert!(near_stop(0.0, f32::NAN, dt, -1.0, 1.0));
    }

    /// The closing phase's command: the proximal joints close at 0.4 rad/s, the distal ones
    /// hold, the rest stay at the pre-grasp.
    fn closing_command() -> [JointMode; 7] {
        let mut cmd: [JointMode; 7] = std::array::from_fn(|j| JointMode::Position { position_rad: PRE[j] });
        let close = JointMode::Velocity { velocity_rad_s: 0.4, acceleration_rad_s2: None };
        cmd[3] = close;
        cmd[5] = close;
        cmd[4] = JointMode::HOLD;
        cmd[6] = JointMode::HOLD;
        cmd
    }

    /// Closes the fingers on the object for 120 ticks; every tick a distal pad carries more
    /// than 1 N its raw texels must add up to its contact force within 1 %, and `loaded` sees
    /// the world, the pad and its raw texels.
    fn squeeze_checking_texels(w: &mut SimWorld, mut loaded: impl FnMut(&SimWorld, usize, &[u16])) {
        let cal = PadCalibration::default();
        let cmd = closing_command();
        let mut frame: [Vec<u16>; 6] = TactileFrameBuf::default().0;
        for _ in 0..120 {
            w.command(&cmd);
            w.step_tick();
            w.read_texels(&cal, &mut frame);
            for pad in [1, 5] {
                let physical = w.pad_force_n(pad);
                if physical > 1.0 {
                    let from_texels = cal.pad_force_n(&frame[pad]);
                    assert!((from_texels - physical).abs() <= 0.01 * physical, "pad {pad}: texels {from_texels} N vs contact {physical} N");
                    loaded(w, pad, &frame[pad]);
                }
            }
        }
    }

    struct TactileFrameBuf([Vec<u16>; 6]);
    impl Default for TactileFrameBuf {
        fn default() -> Self {
            Self(liftcell_core::hand::TactileFrame::default().pads)
        }
    }
}
