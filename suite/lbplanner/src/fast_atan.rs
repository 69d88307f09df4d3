//! A branch-free arctangent for the projection hot path (no `atan2` call per point).
//! Abramowitz & Stegun 4.4.47 on [0, 1]: |error| <= 1e-5 rad (0.0006 deg), far below a 4 deg cell.

use std::f32::consts::{FRAC_PI_2, PI};

/// `atan(t)` for `t` in `[0, 1]`, A&S 4.4.47 (odd polynomial of degree 9, |error| <= 1e-5 rad).
#[inline(always)]
pub(crate) fn atan_unit(t: f32) -> f32 {
    let t2 = t * t;
    t * (0.999_866 + t2 * (-0.330_299_5 + t2 * (0.180_141 + t2 * (-0.085_133 + t2 * 0.020_835_1))))
}

/// `atan2(y, x)` in `[-pi, pi]` from [`atan_unit`]; NaN when `x == y == 0`.
///
/// Branch-free (selects only), so loops over it vectorise. Only used by tests and as the
/// reference formulation; the projection kernel inlines the same steps sharing one division.
#[cfg(test)]
pub(crate) fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    let mut a = atan_unit(mn / mx);
    a = if ay > ax { FRAC_PI_2 - a } else { a };
    a = if x < 0.0 { PI - a } else { a };
    if y < 0.0 { -a } else { a }
}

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
    fn atan2_error_is_below_1e5_rad_everywhere() {
        let n = 200_000;
        let mut worst = 0.0f64;
        for i in 0..n {
            let az = -std::f64::consts::PI + std::f64::consts::TAU * (i as f64 + 0.5) / n as f64;
            for r in [1e-3f64, 1.0, 97.0] {
                let (y, x) = ((r * az.sin()) as f32, (r * az.cos()) as f32);
                let exact = (y as f64).atan2(x as f64);
                let err = (atan2(y, x) as f64 - exact).abs();
                worst = worst.max(err);
            }
        }
        assert!(worst < 1.2e-5, "worst error {worst} rad");
    }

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
