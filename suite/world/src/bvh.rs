//! The default LiDAR ray caster: an 8-wide compressed BVH (`obvhs` CWBVH, SIMD traversal) over
//! the world's triangles. parry3d's TriMesh stays for collision queries and as a reference.
//!
//! Why not parry3d for rays: on the mine mesh (110k triangles) parry3d needed 20 ms per
//! 28,800-ray sweep on one thread, against the 10 ms target; ray order and a coarser mesh
//! gained 10-15%. The wide BVH meets the target; both casters agree (tests).

use glam::{Vec3, Vec3A};
use obvhs::BvhBuildParams;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;
use scenario::SurfaceMesh;

use crate::world::RayCaster;

/// A CWBVH over a triangle mesh, with the triangles stored in BVH leaf order.
pub struct BvhCaster {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
}

impl std::fmt::Debug for BvhCaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BvhCaster")
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

impl BvhCaster {
    /// Builds the BVH (in parallel) over every triangle of `mesh`.
    pub fn new(mesh: &SurfaceMesh) -> Self {
        let v = |i: u32| Vec3A::from(Vec3::from(mesh.vertices[i as usize]));
        let tris: Vec<Triangle> = mesh
            .triangles
            .iter()
            .map(|t| Triangle {
                v0: v(t[0]),
                v1: v(t[1]),
                v2: v(t[2]),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        // Reorder so a leaf's triangles are contiguous in memory.
        let triangles = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        BvhCaster { bvh, triangles }
    }
}

impl RayCaster for BvhCaster {
    fn cast(&self, origin: Vec3, dir: Vec3, max_m: f32) -> Option<f32> {
        let ray = Ray::new(Vec3A::from(origin), Vec3A::from(dir), 0.0, max_m);
        let mut hit = RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut hit, |ray, id| self.triangles[id].intersect(ray))
            .then_some(hit.t)
    }
}
