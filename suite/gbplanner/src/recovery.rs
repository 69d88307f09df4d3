//! The stuck root: when the robot stopped with every planning box touching occupied voxels,
//! the short straight move, yaw held, that takes it to the nearest pose a box is free at.
//!
//! The MPC tracks within 0.1-0.2 m and the map grows while a path is flown (a wall seen at a
//! grazing angle is hit only when the robot comes close), so a path end that was free when it
//! was planned can lie in the occupied margin when the robot reaches it. From there no local
//! graph has a root, every global edge is refused, and turning in place sweeps the corners of
//! the yawed body box through the wall. gbplanner1 has no answer for this pose; ours is to
//! translate out first, then plan from a free box as usual.

use glam::Vec3;
use voxmap::VoxelMap;

/// The move target: the nearest point within `reach_m` of `root`, on a lattice of `step_m`,
/// whose box is free for one of `halves` (tried in order, so the largest box wins when it
/// fits anywhere in reach) and that the box reaches from `root` in a straight move whose sweep
/// beyond the start box is free (the start box itself is where the robot physically is).
/// Ties go to the first offset in a fixed order. `None` when `root`'s box is already free for
/// the first half extents, or when nothing in reach qualifies.
pub fn recovery_target(
    map: &VoxelMap,
    root: Vec3,
    halves: &[Vec3],
    reach_m: f32,
    step_m: f32,
) -> Option<(Vec3, usize)> {
    if !(reach_m > 0.0 && step_m > 0.0 && root.is_finite()) {
        return None;
    }
    if halves.first().is_some_and(|h| map.box_free(root, *h)) {
        return None;
    }
    let reach = (reach_m / step_m).floor() as i32;
    let mut offsets: Vec<Vec3> = (-reach..=reach)
        .flat_map(|z| (-reach..=reach).flat_map(move |y| (-reach..=reach).map(move |x| (x, y, z))))
        .filter(|&(x, y, z)| (x, y, z) != (0, 0, 0))
        .map(|(x, y, z)| Vec3::new(x as f32, y as f32, z as f32) * step_m)
        .filter(|o| o.length() <= reach_m + 1e-6)
        .collect();
    // Stable sort: equal lengths keep the generation order (z, then y, then x).
    offsets.sort_by(|a, b| a.length_squared().total_cmp(&b.length_squared()));
    halves.iter().enumerate().find_map(|(level, half)| {
        offsets.iter().find_map(|o| {
            let p = root + *o;
            (map.box_free(p, *half) && map.segment_free_beyond_start(root, p, *half))
                .then_some((p, level))
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::IVec3;
    use proptest::prelude::*;
    use std::sync::OnceLock;
    use voxmap::{MapConfig, VoxelState};

    /// Free space x in [0, 20), y in [0, 4), z in [0, 3); everything around it occupied.
    fn corridor() -> &'static VoxelMap {
        static MAP: OnceLock<VoxelMap> = OnceLock::new();
        MAP.get_or_init(build_corridor)
    }

    fn build_corridor() -> VoxelMap {
        let mut map = VoxelMap::new(MapConfig::default()).expect("default config");
        for x in -5..105 {
            for y in -5..25 {
                for z in -5..20 {
                    let v = IVec3::new(x, y, z);
                    let inside =
                        (0..100).contains(&x) && (0..20).contains(&y) && (0..15).contains(&z);
                    map.set_state_at(
                        v,
                        if inside {
                            VoxelState::Free
                        } else {
                            VoxelState::Occupied
                        },
                    );
                }
            }
        }
        map
    }

    #[test]
    fn a_box_touching_the_wall_moves_straight_away_from_it() {
        let map = corridor();
        let half = Vec3::new(0.75, 0.75, 0.4);
        // 0.7 m from the y = 0 wall: the box reaches into the wall's voxels.
        let root = Vec3::new(10.0, 0.7, 1.5);
        assert!(!map.box_free(root, half));
        let (p, level) = recovery_target(map, root, &[half], 0.8, 0.2).expect("a target");
        assert_eq!(level, 0);
        assert!(map.box_free(p, half));
        // The nearest free pose: a short step in +y only.
        let d = p - root;
        assert!(d.x.abs() < 1e-5 && d.z.abs() < 1e-5 && d.y > 0.0, "{d:?}");
        assert!(d.y <= 0.4 + 1e-5, "{d:?}");
    }

    #[test]
    fn a_free_root_or_a_buried_one_has_no_move() {
        let map = corridor();
        let half = Vec3::new(0.75, 0.75, 0.4);
        assert!(recovery_target(map, Vec3::new(10.0, 2.0, 1.5), &[half], 0.8, 0.2).is_none());
        // Deep in the wall nothing within reach is free.
        assert!(recovery_target(map, Vec3::new(10.0, -1.5, 1.5), &[half], 0.8, 0.2).is_none());
        // Disabled.
        assert!(recovery_target(map, Vec3::new(10.0, 0.7, 1.5), &[half], 0.0, 0.2).is_none());
    }

    #[test]
    fn the_largest_box_that_fits_in_reach_wins() {
        let map = corridor();
        let big = Vec3::new(0.75, 0.75, 0.4);
        let small = Vec3::new(0.6, 0.6, 0.3);
        // 0.3 m from the wall: the big box is 0.8 m of travel away, beyond a 0.4 m reach.
        let root = Vec3::new(10.0, 0.3, 1.5);
        let (_, level) = recovery_target(map, root, &[big, small], 0.4, 0.2).expect("a target");
        assert_eq!(level, 1);
        let (_, level) = recovery_target(map, root, &[big, small], 0.8, 0.2).expect("a target");
        assert_eq!(level, 0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Whatever the start, a move found ends in a free box, within reach, and its sweep
        /// beyond the start box is free.
        #[test]
        fn a_move_found_is_short_and_lands_free(
            x in -0.5f32..20.5,
            y in -0.5f32..4.5,
            z in -0.5f32..3.5,
        ) {
            let map = corridor();
            let half = Vec3::new(0.75, 0.75, 0.4);
            let root = Vec3::new(x, y, z);
            if let Some((p, _)) = recovery_target(map, root, &[half], 0.8, 0.2) {
                prop_assert!(!map.box_free(root, half));
                prop_assert!(map.box_free(p, half));
                prop_assert!(p.distance(root) <= 0.8 + 1e-4);
                prop_assert!(map.segment_free_beyond_start(root, p, half));
            }
        }
    }
}
