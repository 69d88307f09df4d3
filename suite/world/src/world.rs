//! The ground-truth world: the scenario's surface as a parry3d `TriMesh` for ray casts, an
//! inside test, and the robot-box collision query. Only the harness uses it, never a planner.

use glam::{DVec3, Vec3};
use parry3d::math::Pose as ParryPose;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh};
use scenario::{Scenario, ScenarioError, SurfaceMesh};

use crate::bvh::BvhCaster;
use crate::lidar::{Lidar, Ranges};
use crate::raster::RasterCaster;
use planning::Pose;
pub use planning::RobotBox;

/// Anything that can answer "how far along this ray is the first surface?".
///
/// One required method; the LiDAR and the coverage grid are generic over it, so a faster
/// caster (Embree, a custom BVH) can be dropped in behind a cargo feature.
pub trait RayCaster: Sync {
    /// Distance [m] along the unit direction `dir` to the first surface within `max_m`.
    fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<f32>;

    /// One sweep of `lidar` from `pose`: the range of every ray, in
    /// [`Lidar::directions_body`] order (`None`: no surface within the maximum range), cast
    /// over rayon's threads when `parallel`. The default casts ray by ray
    /// ([`Lidar::cast_each`]); a caster that exploits the rays' shared origin overrides it
    /// with the same hits and misses, each within 1e-4 m of the ray-by-ray range.
    fn cast_sweep(&self, lidar: &Lidar, pose: &Pose, parallel: bool) -> Ranges {
        lidar.cast_each(self, pose, parallel)
    }
}

/// Why a world could not be built from a scenario.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The scenario itself (or its start pose) is wrong.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// parry3d refused the mesh.
    #[error("the world mesh is unusable: {0}")]
    Mesh(String),
}

/// The world surface with its acceleration structure.
pub struct World {
    mesh: TriMesh,
    rays: BvhCaster,
    sweeps: RasterCaster,
    surface: SurfaceMesh,
    lo: Vec3,
    hi: Vec3,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("triangles", &self.surface.triangles.len())
            .field("lo", &self.lo)
            .field("hi", &self.hi)
            .finish()
    }
}

/// Fixed, slightly tilted directions for parity tests, so rays never run along a wall.
const PARITY_DIRS: [[f32; 3]; 3] = [
    [0.012_345, 0.037_1, 0.999_237],
    [0.577_1, -0.031_7, 0.816_2],
    [-0.403_9, 0.691_3, -0.599_4],
];

impl World {
    /// A world from a surface mesh.
    pub fn new(surface: SurfaceMesh) -> Result<Self, WorldError> {
        let (lo, hi) = surface
            .bounds()
            .ok_or_else(|| WorldError::Mesh("the mesh has no vertices".into()))?;
        let vertices = surface.vertices.iter().map(|v| Vec3::from(*v)).collect();
        let mesh = TriMesh::new(vertices, surface.triangles.clone())
            .map_err(|e| WorldError::Mesh(format!("{e:?}")))?;
        Ok(World {
            mesh,
            rays: BvhCaster::new(&surface),
            sweeps: RasterCaster::new(&surface),
            surface,
            lo: Vec3::from(lo),
            hi: Vec3::from(hi),
        })
    }

    /// Builds the scenario's surface and checks that the start pose is inside a tunnel with
    /// room for the robot box.
    pub fn from_scenario(scenario: &Scenario, robot: &RobotBox) -> Result<Self, WorldError> {
        let world = World::new(scenario::geometry::surface_mesh(scenario)?)?;
        world.check_start(scenario, robot)?;
        Ok(world)
    }

    /// The start-pose check of [`World::from_scenario`].
    pub fn check_start(&self, scenario: &Scenario, robot: &RobotBox) -> Result<(), ScenarioError> {
        let start = Pose::new(
            DVec3::from(scenario.start.position_m),
            scenario.start.yaw_rad,
        );
        let bad = |message: String| {
            ScenarioError::invalid(
                &scenario.path,
                scenario.start_pos,
                "start.position_m",
                message,
            )
        };
        if !self.contains_point(start.position_m) {
            return Err(bad(format!(
                "the start position {:?} is outside the tunnels (in rock or outside the world)",
                scenario.start.position_m
            )));
        }
        if !self.robot_box_free(&start, robot) {
            return Err(bad(format!(
                "the robot box {:?} m at the start pose touches a wall; move the start or widen the tunnel",
                robot.size_m
            )));
        }
        Ok(())
    }

    /// The surface mesh (for logs and figures).
    pub fn surface(&self) -> &SurfaceMesh {
        &self.surface
    }

    /// Axis-aligned bounds of the surface [m].
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (self.lo, self.hi)
    }

    /// Number of triangles of the surface.
    pub fn triangle_count(&self) -> usize {
        self.surface.triangles.len()
    }

    /// Is `p` in free space (inside the closed surface)? Parity of crossings along three
    /// non-collinear rays, by majority: a single ray can miscount where it grazes a shared
    /// triangle edge (ray/triangle tests are not watertight there), two rarely do at once.
    pub fn contains_point(&self, p: DVec3) -> bool {
        let votes = PARITY_DIRS
            .iter()
            .filter(|d| self.odd_crossings(p.as_vec3(), Vec3::from(**d).normalize()))
            .count();
        votes >= 2
    }

    fn odd_crossings(&self, origin: Vec3, dir: Vec3) -> bool {
        let far = (self.hi - self.lo).length() + 1.0;
        self.crossings(origin, dir, far)
            .is_some_and(|c| c.len() % 2 == 1)
    }

    /// Distances [m] of every surface crossing along the unit ray `origin + t * dir`,
    /// `t < max_m`, in order. `None` if the walk cannot make progress (float precision far
    /// from the origin) or crosses absurdly often.
    pub fn crossings(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<Vec<f32>> {
        let mut out = Vec::new();
        let mut t0 = 0.0f32;
        // Step past each hit by more than the float spacing at this distance from the origin.
        let eps = 1e-4f32.max(origin.abs().max_element() * 4.0 * f32::EPSILON);
        while let Some(t) = self.cast(origin + dir * t0, dir, max_m - t0) {
            let next = t0 + t + eps;
            if !(next > t0) || out.len() > 10_000 {
                return None;
            }
            out.push(t0 + t);
            t0 = next;
            if t0 >= max_m {
                break;
            }
        }
        Some(out)
    }

    /// Does the yawed robot box at `pose` touch the surface? (The episode's collision test:
    /// a box that started inside cannot leave the free space without touching a wall.)
    pub fn robot_box_touches_wall(&self, pose: &Pose, robot: &RobotBox) -> bool {
        let half = (DVec3::from(robot.size_m) / 2.0).as_vec3();
        let cuboid = Cuboid::new(half);
        let box_pose = ParryPose::from_parts(
            pose.position_m.as_vec3(),
            glam::Quat::from_rotation_z(pose.yaw_rad as f32),
        );
        parry3d::query::intersection_test(&ParryPose::IDENTITY, &self.mesh, &box_pose, &cuboid)
            .map(|i| i.intersecting)
            // Unsupported cannot happen for a trimesh against a cuboid; count it as a collision.
            .unwrap_or(true)
    }

    /// Is the yawed robot box at `pose` entirely in free space (no wall contact, inside)?
    pub fn robot_box_free(&self, pose: &Pose, robot: &RobotBox) -> bool {
        !self.robot_box_touches_wall(pose, robot) && self.contains_point(pose.position_m)
    }
}

impl World {
    /// The same ray query answered by parry3d's TriMesh (the reference for the BVH caster).
    pub fn cast_parry(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<f32> {
        let ray = Ray::new(origin, dir);
        self.mesh.cast_local_ray(&ray, max_m, false)
    }
}

/// Single rays go through the wide BVH ([`crate::bvh`]), sweeps through the rasteriser
/// ([`crate::raster`]); they agree within 1e-4 m, in practice bit for bit (tests).
impl RayCaster for World {
    fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<f32> {
        self.rays.cast(origin, dir, max_m)
    }

    fn cast_sweep(&self, lidar: &Lidar, pose: &Pose, parallel: bool) -> Ranges {
        self.sweeps.cast_sweep(lidar, pose, parallel)
    }
}

impl World {
    /// The wide BVH alone (its sweeps cast ray by ray): the reference of the rasteriser.
    pub fn bvh(&self) -> &BvhCaster {
        &self.rays
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A closed axis-aligned box room `[0, size]`, triangles facing inwards.
    pub(crate) fn box_room(size: [f32; 3]) -> SurfaceMesh {
        let [x, y, z] = size;
        let vertices = vec![
            [0.0, 0.0, 0.0],
            [x, 0.0, 0.0],
            [x, y, 0.0],
            [0.0, y, 0.0],
            [0.0, 0.0, z],
            [x, 0.0, z],
            [x, y, z],
            [0.0, y, z],
        ];
        let quads = [
            [0, 1, 2, 3],
            [4, 7, 6, 5],
            [0, 4, 5, 1],
            [1, 5, 6, 2],
            [2, 6, 7, 3],
            [3, 7, 4, 0],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        SurfaceMesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn box_room_queries() {
        let world = World::new(box_room([10.0, 4.0, 3.0])).unwrap();
        let t = world
            .cast(Vec3::new(1.0, 2.0, 1.5), Vec3::X, 100.0)
            .unwrap();
        assert!((t - 9.0).abs() < 1e-5);
        assert!(world.contains_point(DVec3::new(5.0, 2.0, 1.5)));
        assert!(!world.contains_point(DVec3::new(-1.0, 2.0, 1.5)));
        assert!(!world.contains_point(DVec3::new(5.0, 2.0, 3.5)));
        let robot = RobotBox::default();
        assert!(world.robot_box_free(&Pose::new(DVec3::new(5.0, 2.0, 1.5), 0.3), &robot));
        // 0.6 m from the wall: the 1.4 m box (half 0.7) touches it; yawed 45 deg, even more so.
        assert!(!world.robot_box_free(&Pose::new(DVec3::new(5.0, 0.6, 1.5), 0.0), &robot));
        assert!(world.robot_box_free(&Pose::new(DVec3::new(5.0, 0.8, 1.5), 0.0), &robot));
        assert!(!world.robot_box_free(&Pose::new(DVec3::new(5.0, 0.8, 1.5), 0.785), &robot));
        assert!(!world.robot_box_free(&Pose::new(DVec3::new(50.0, 2.0, 1.5), 0.0), &robot));
    }
}
