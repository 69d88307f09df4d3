//! The projection kernel's arctangent steps (one division for both angles, the octant unfold)
//! on `planning::fast_atan`'s polynomial: |error| <= 1e-5 rad, far below a 4 deg cell.

use std::f32::consts::{FRAC_PI_2, PI};

pub(crate) use planning::fast_atan::atan_unit;
#[cfg(test)]
pub(crate) use planning::fast_atan::atan2;

/// `(atan(mn_a / mx_a), atan(mn_e / mx_e))` with a single division (the kernel's hot step).
#[inline(always)]
pub(crate) fn atan_unit_pair(mn_a: f32, mx_a: f32, mn_e: f32, mx_e: f32) -> (f32, f32) {
    let inv = 1.0 / (mx_a * mx_e);
    (atan_unit(mn_a * mx_e * inv), atan_unit(mn_e * mx_a * inv))
}

/// Folds `atan(min/max)` of `(|x|, |y|)` back to the full circle: `atan2(y, x)` in
/// `[-pi, pi]` (`y = -0.0` counts as positive, so straight behind gives +pi).
#[inline(always)]
pub(crate) fn unfold(a_unit: f32, x: f32, y: f32) -> f32 {
    let a = if y.abs() > x.abs() {
        FRAC_PI_2 - a_unit
    } else {
        a_unit
    };
    let a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { -a } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unfold_matches_atan2() {
        for (x, y) in [
            (1.0f32, 0.0f32),
            (0.0, 1.0),
            (-1.0, 0.5),
            (-1.0, -0.5),
            (0.3, -2.0),
        ] {
            let (ax, ay) = (x.abs(), y.abs());
            let a = atan_unit(ax.min(ay) / ax.max(ay));
            assert!((unfold(a, x, y) - atan2(y, x)).abs() < 1e-6, "{x} {y}");
            assert!((unfold(a, x, y) - y.atan2(x)).abs() < 2e-5, "{x} {y}");
        }
    }
}
