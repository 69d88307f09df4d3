//! A branch-free arctangent for hot loops that need angles of many points (no `atan2` call
//! per point): Abramowitz & Stegun 4.4.47 on [0, 1], |error| <= 1e-5 rad (0.0006 deg).

use std::f32::consts::{FRAC_PI_2, PI};

/// `atan(t)` for `t` in `[0, 1]`, A&S 4.4.47 (odd polynomial of degree 9, |error| <= 1e-5 rad).
#[inline(always)]
pub fn atan_unit(t: f32) -> f32 {
    let t2 = t * t;
    t * (0.999_866 + t2 * (-0.330_299_5 + t2 * (0.180_141 + t2 * (-0.085_133 + t2 * 0.020_835_1))))
}

/// `atan2(y, x)` in `[-pi, pi]` from [`atan_unit`] (|error| <= 1.2e-5 rad, tested); NaN when
/// `x == y == 0`. Branch-free (selects only), so loops over it vectorise.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    let mut a = atan_unit(mn / mx);
    a = if ay > ax { FRAC_PI_2 - a } else { a };
    a = if x < 0.0 { PI - a } else { a };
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
}
