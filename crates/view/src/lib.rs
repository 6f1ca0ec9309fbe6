//! 3D recordings for the [rerun](https://rerun.io) viewer: human skeletons, robot motions (the
//! robot's own meshes posed by forward kinematics) and policy rollouts, side by side on one
//! timeline, written as one `.rrd` file that `rerun FILE.rrd` opens.
//!
//! Entities: `world` (Z up), `world/NAME/...` per motion. A robot motion logs each visual mesh
//! once (static, in its body's frame) and one transform per body per frame; a human motion logs
//! its joints as points and its bones as line segments per frame. Every motion is on the `time`
//! timeline (seconds from its first frame), so clips of different frame rates stay in step.
//!
//! The file is written next to its destination and renamed into place by [`Recording::finish`],
//! so a failed or interrupted recording leaves no half-written `.rrd`.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::MjtGeomBase;
use understudy_motion::{HumanMotion, Quat, RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("cannot write the recording {path}: {message}")]
    Write { path: PathBuf, message: String },
    #[error("a recording has no motion named {0:?} twice: each motion needs its own name")]
    DuplicateName(String),
}

impl ViewError {
    pub fn hint(&self) -> String {
        match self {
            Self::Write { .. } => "check that the folder exists and is writable".into(),
            Self::DuplicateName(_) => "give each file a different stem, or pass them one at a time".into(),
        }
    }
}

/// An RGBA colour, 0–255.
pub type Rgba = [u8; 4];

/// Colours the recordings use: reference motions grey, policies orange, humans blue.
pub mod palette {
    use super::Rgba;
    pub const REFERENCE: Rgba = [170, 176, 186, 255];
    pub const POLICY: Rgba = [240, 140, 40, 255];
    pub const HUMAN: Rgba = [60, 120, 220, 255];
}

/// A recording being written. Log motions into it, then [`Recording::finish`].
pub struct Recording {
    stream: rerun::RecordingStream,
    partial: PathBuf,
    path: PathBuf,
    names: Vec<String>,
    finished: bool,
}

fn write_error(path: &Path, e: impl std::fmt::Display) -> ViewError {
    ViewError::Write { path: path.to_path_buf(), message: e.to_string() }
}

impl Recording {
    /// Starts a recording that [`Recording::finish`] will leave at `path`; `application` names it
    /// in the viewer.
    pub fn create(path: &Path, application: &'static str) -> Result<Self, ViewError> {
        let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let partial = path.with_file_name(format!(".{file_name}.partial"));
        let stream =
            rerun::RecordingStreamBuilder::new(application).save(&partial).map_err(|e| write_error(path, e))?;
        stream.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(|e| write_error(path, e))?;
        Ok(Self { stream, partial, path: path.to_path_buf(), names: Vec::new(), finished: false })
    }

    /// The entity path of a new motion (under `world/`) or curve (under `curves/`).
    fn claim(&mut self, root: &str, name: &str) -> Result<String, ViewError> {
        let entity = format!("{root}/{name}");
        if self.names.contains(&entity) {
            return Err(ViewError::DuplicateName(name.to_owned()));
        }
        self.names.push(entity.clone());
        Ok(entity)
    }

    /// Logs a curve, `(step, value)` points on the `timeline` sequence (e.g. training iterations),
    /// as one plot line under `curves/NAME`. Non-finite values leave a gap.
    pub fn curve(
        &mut self,
        name: &str,
        timeline: &'static str,
        points: impl IntoIterator<Item = (i64, f64)>,
    ) -> Result<(), ViewError> {
        let entity = self.claim("curves", name)?;
        for (step, value) in points.into_iter().filter(|p| p.1.is_finite()) {
            self.stream.set_time_sequence(timeline, step);
            self.check(self.stream.log(entity.as_str(), &rerun::Scalars::single(value)))?;
        }
        Ok(())
    }

    fn check<T, E: std::fmt::Display>(&self, result: Result<T, E>) -> Result<T, ViewError> {
        result.map_err(|e| write_error(&self.path, e))
    }

    /// Logs a robot motion as the robot's meshes, `offset` metres from where the motion puts it.
    pub fn robot(
        &mut self,
        name: &str,
        robot: &Robot,
        motion: &RobotMotion,
        offset: Vec3,
        color: Rgba,
    ) -> Result<(), ViewError> {
        let entity = self.claim("world", name)?;
        let meshes = robot_meshes(robot);
        for mesh in &meshes {
            let path = format!("{entity}/{}/mesh{}", robot.body_names()[mesh.body], mesh.geom);
            let transform = rerun::Transform3D::from_translation_rotation(
                to_f32(&mesh.pos),
                rerun::Quaternion::from_xyzw(xyzw(&mesh.quat)),
            );
            self.check(self.stream.log_static(path.clone(), &transform))?;
            let rendered = rerun::Mesh3D::new(mesh.vertices.iter().copied())
                .with_triangle_indices(mesh.triangles.iter().copied())
                .with_vertex_normals(mesh.normals.iter().copied())
                .with_albedo_factor(rerun::Rgba32::from_unmultiplied_rgba(color[0], color[1], color[2], color[3]));
            self.check(self.stream.log_static(path, &rendered))?;
        }
        let bodies: Vec<String> = robot.body_names().iter().map(|b| format!("{entity}/{b}")).collect();
        let mut kinematics = Kinematics::new(robot);
        let dt = motion.fps().frame_time_secs();
        for frame in 0..motion.frames() {
            self.stream.set_duration_secs("time", frame as f64 * dt);
            kinematics.set_configuration(
                &(motion.root_pos()[frame] + offset),
                &motion.root_quat()[frame],
                motion.joint_pos_at(frame),
            );
            kinematics.forward();
            for (body, path) in bodies.iter().enumerate() {
                let transform = rerun::Transform3D::from_translation_rotation(
                    to_f32(&kinematics.body_pos(body)),
                    rerun::Quaternion::from_xyzw(xyzw(&kinematics.body_quat(body))),
                );
                self.check(self.stream.log(path.as_str(), &transform))?;
            }
        }
        Ok(())
    }

    /// Logs a human motion as joints and bones, `offset` metres from where the motion puts it.
    pub fn human(&mut self, name: &str, human: &HumanMotion, offset: Vec3, color: Rgba) -> Result<(), ViewError> {
        let entity = self.claim("world", name)?;
        let skeleton = human.skeleton();
        let bones: Vec<(usize, usize)> =
            skeleton.joints().iter().enumerate().filter_map(|(j, joint)| joint.parent.map(|p| (p, j))).collect();
        let rgba = rerun::Color::from_unmultiplied_rgba(color[0], color[1], color[2], color[3]);
        let (joints_path, bones_path) = (format!("{entity}/joints"), format!("{entity}/bones"));
        let dt = human.fps().frame_time_secs();
        for frame in 0..human.frames() {
            self.stream.set_duration_secs("time", frame as f64 * dt);
            let at = |j: usize| to_f32(&(human.position(frame, j) + offset));
            let joints =
                rerun::Points3D::new((0..skeleton.joints().len()).map(at)).with_radii([0.02]).with_colors([rgba]);
            self.check(self.stream.log(joints_path.as_str(), &joints))?;
            let segments = rerun::LineStrips3D::new(bones.iter().map(|&(p, c)| [at(p), at(c)]))
                .with_radii([0.01])
                .with_colors([rgba]);
            self.check(self.stream.log(bones_path.as_str(), &segments))?;
        }
        Ok(())
    }

    /// Flushes the recording and moves it into place; returns its path.
    pub fn finish(mut self) -> Result<PathBuf, ViewError> {
        self.stream.flush_blocking().map_err(|e| write_error(&self.path, e))?;
        // Closing the file sink writes the footer; only then is the file complete.
        self.stream.disconnect();
        std::fs::rename(&self.partial, &self.path).map_err(|e| write_error(&self.path, e))?;
        self.finished = true;
        Ok(self.path.clone())
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        if !self.finished {
            // An error on the way: leave nothing behind.
            self.stream.disconnect();
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// One visual mesh of a robot, in its body's frame.
pub struct BodyMesh {
    pub body: usize,
    pub geom: usize,
    pub pos: Vec3,
    pub quat: Quat,
    pub vertices: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: Vec<[f32; 3]>,
}

/// The visual meshes of a robot (geoms that collide with nothing) as its compiled model holds
/// them, with area-weighted vertex normals.
pub fn robot_meshes(robot: &Robot) -> Vec<BodyMesh> {
    let model = robot.model();
    let mut meshes = Vec::new();
    for geom in 0..model.ffi().ngeom as usize {
        let owner = model.geom_bodyid()[geom] as usize;
        let visual = model.geom_contype()[geom] == 0 && model.geom_conaffinity()[geom] == 0;
        let mesh = model.geom_dataid()[geom];
        if owner == 0 || !visual || model.geom_type()[geom] != MjtGeomBase::mjGEOM_MESH || mesh < 0 {
            continue;
        }
        let mesh = mesh as usize;
        let (vert_at, vert_count) = (model.mesh_vertadr()[mesh] as usize, model.mesh_vertnum()[mesh] as usize);
        let (face_at, face_count) = (model.mesh_faceadr()[mesh] as usize, model.mesh_facenum()[mesh] as usize);
        let vertices: Vec<[f32; 3]> = model.mesh_vert()[vert_at..vert_at + vert_count].to_vec();
        let triangles: Vec<[u32; 3]> =
            model.mesh_face()[face_at..face_at + face_count].iter().map(|f| f.map(|i| i.max(0) as u32)).collect();
        let normals = vertex_normals(&vertices, &triangles);
        let [w, x, y, z] = model.geom_quat()[geom];
        meshes.push(BodyMesh {
            body: owner - 1,
            geom,
            pos: Vec3::from(model.geom_pos()[geom]),
            quat: Quat::from_quaternion(nalgebra::Quaternion::new(w, x, y, z)),
            vertices,
            triangles,
            normals,
        });
    }
    meshes
}

/// Area-weighted vertex normals (a face's cross product is twice its area along its normal).
fn vertex_normals(vertices: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let v = |i: u32| nalgebra::Vector3::from(vertices[i as usize]);
    let mut normals = vec![nalgebra::Vector3::<f32>::zeros(); vertices.len()];
    for t in triangles {
        let face = (v(t[1]) - v(t[0])).cross(&(v(t[2]) - v(t[0])));
        for &i in t {
            normals[i as usize] += face;
        }
    }
    normals.iter().map(|n| n.try_normalize(1e-12).unwrap_or_else(nalgebra::Vector3::z).into()).collect()
}

fn to_f32(v: &Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn xyzw(q: &Quat) -> [f32; 4] {
    let q = q.quaternion();
    [q.i as f32, q.j as f32, q.k as f32, q.w as f32]
}
