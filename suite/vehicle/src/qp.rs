//! The MPC's quadratic program: where each block of variables and constraint rows sits
//! ([`QpLayout`]), and the constant Hessian, constraint matrix and bounds built from it.

use clarabel::algebra::CscMatrix;

use crate::mpc::MpcConfig;
use crate::quadrotor::QuadrotorLimits;

/// Index map of the sparse QP over a horizon of `n` steps, every block axis-major (x, y, z,
/// each `n` long).
///
/// Variables: inputs `u[0..n]`, positions `p[1..=n]`, velocities `v[1..=n]`. Rows: the
/// position and velocity dynamics (equalities), then the upper and lower input boxes and the
/// upper and lower speed boxes (inequalities `A x <= b`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct QpLayout {
    /// Horizon steps.
    pub n: usize,
}

impl QpLayout {
    /// Number of variables (`9 n`).
    pub fn variables(self) -> usize {
        9 * self.n
    }
    /// Equality rows, the dynamics (`6 n`).
    pub fn equality_rows(self) -> usize {
        6 * self.n
    }
    /// Inequality rows, the four boxes (`12 n`).
    pub fn inequality_rows(self) -> usize {
        12 * self.n
    }
    /// All constraint rows.
    pub fn rows(self) -> usize {
        self.equality_rows() + self.inequality_rows()
    }
    fn at(self, block: usize, axis: usize, r: usize) -> usize {
        (block * 3 + axis) * self.n + r
    }
    /// Variable of the input (acceleration) of step `r` on `axis`.
    pub fn input(self, axis: usize, r: usize) -> usize {
        self.at(0, axis, r)
    }
    /// Variable of the position after step `r` on `axis`.
    pub fn position(self, axis: usize, r: usize) -> usize {
        self.at(1, axis, r)
    }
    /// Variable of the velocity after step `r` on `axis`.
    pub fn velocity(self, axis: usize, r: usize) -> usize {
        self.at(2, axis, r)
    }
    /// Row `p[r+1] - p[r] - dt v[r] - dt^2/2 u[r] = 0` (`p[0]`, `v[0]` live in `b`).
    pub fn position_dynamics_row(self, axis: usize, r: usize) -> usize {
        self.at(0, axis, r)
    }
    /// Row `v[r+1] - v[r] - dt u[r] = 0`.
    pub fn velocity_dynamics_row(self, axis: usize, r: usize) -> usize {
        self.at(1, axis, r)
    }
    /// Row `u[r] <= a_max`.
    pub fn input_upper_row(self, axis: usize, r: usize) -> usize {
        self.at(2, axis, r)
    }
    /// Row `-u[r] <= a_max`.
    pub fn input_lower_row(self, axis: usize, r: usize) -> usize {
        self.at(3, axis, r)
    }
    /// Row `v[r+1] <= v_max`.
    pub fn speed_upper_row(self, axis: usize, r: usize) -> usize {
        self.at(4, axis, r)
    }
    /// Row `-v[r+1] <= v_max`.
    pub fn speed_lower_row(self, axis: usize, r: usize) -> usize {
        self.at(5, axis, r)
    }
}

/// The constant parts of the QP.
pub(crate) struct QpData {
    /// Position weight of each horizon step.
    pub wp: Vec<f64>,
    /// Velocity weight of each horizon step.
    pub wv: Vec<f64>,
    /// The diagonal Hessian.
    pub p: CscMatrix<f64>,
    /// The constraint matrix.
    pub a: CscMatrix<f64>,
    /// Constraint bounds; the dynamics rows of the first step are set per solve.
    pub b: Vec<f64>,
}

/// Builds the Hessian, constraint matrix and bounds for `cfg` and `limits` (see the
/// formulation in [`crate::mpc`]).
pub(crate) fn assemble(cfg: &MpcConfig, limits: &QuadrotorLimits) -> QpData {
    let n = cfg.horizon_steps;
    let l = QpLayout { n };
    let dt = cfg.step_s;
    let terminal = |r: usize| if r + 1 == n { cfg.terminal_weight } else { 1.0 };
    let wp: Vec<f64> = (0..n).map(|r| cfg.position_weight * terminal(r)).collect();
    let wv: Vec<f64> = (0..n).map(|r| cfg.velocity_weight * terminal(r)).collect();
    let nx = l.variables();
    let mut pdiag = Vec::with_capacity(nx);
    pdiag.extend(std::iter::repeat_n(cfg.accel_weight, 3 * n));
    for _ in 0..3 {
        pdiag.extend(&wp);
    }
    for _ in 0..3 {
        pdiag.extend(&wv);
    }
    let idx: Vec<usize> = (0..nx).collect();
    let p = CscMatrix::new_from_triplets(nx, nx, idx.clone(), idx, pdiag);
    let (mut ai, mut aj, mut av) = (Vec::new(), Vec::new(), Vec::new());
    let mut push = |i: usize, j: usize, v: f64| {
        ai.push(i);
        aj.push(j);
        av.push(v);
    };
    for axis in 0..3 {
        for r in 0..n {
            let (pos_row, vel_row) = (
                l.position_dynamics_row(axis, r),
                l.velocity_dynamics_row(axis, r),
            );
            push(pos_row, l.position(axis, r), 1.0);
            push(pos_row, l.input(axis, r), -0.5 * dt * dt);
            push(vel_row, l.velocity(axis, r), 1.0);
            push(vel_row, l.input(axis, r), -dt);
            if r > 0 {
                push(pos_row, l.position(axis, r - 1), -1.0);
                push(pos_row, l.velocity(axis, r - 1), -dt);
                push(vel_row, l.velocity(axis, r - 1), -1.0);
            }
            push(l.input_upper_row(axis, r), l.input(axis, r), 1.0);
            push(l.input_lower_row(axis, r), l.input(axis, r), -1.0);
            push(l.speed_upper_row(axis, r), l.velocity(axis, r), 1.0);
            push(l.speed_lower_row(axis, r), l.velocity(axis, r), -1.0);
        }
    }
    let a = CscMatrix::new_from_triplets(l.rows(), nx, ai, aj, av);
    let a_h = limits.max_horizontal_accel_m_s2() / std::f64::consts::SQRT_2;
    let a_max = [a_h, a_h, limits.max_vertical_accel_m_s2];
    let mut b = vec![0.0; l.rows()];
    for (axis, &a_max_m_s2) in a_max.iter().enumerate() {
        for r in 0..n {
            b[l.input_upper_row(axis, r)] = a_max_m_s2;
            b[l.input_lower_row(axis, r)] = a_max_m_s2;
            b[l.speed_upper_row(axis, r)] = limits.max_speed_m_s;
            b[l.speed_lower_row(axis, r)] = limits.max_speed_m_s;
        }
    }
    QpData { wp, wv, p, a, b }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_tile_the_variables_and_rows_exactly_once() {
        let l = QpLayout { n: 7 };
        let mut vars = vec![0u8; l.variables()];
        let mut rows = vec![0u8; l.rows()];
        for axis in 0..3 {
            for r in 0..l.n {
                for v in [l.input(axis, r), l.position(axis, r), l.velocity(axis, r)] {
                    vars[v] += 1;
                }
                for row in [
                    l.position_dynamics_row(axis, r),
                    l.velocity_dynamics_row(axis, r),
                    l.input_upper_row(axis, r),
                    l.input_lower_row(axis, r),
                    l.speed_upper_row(axis, r),
                    l.speed_lower_row(axis, r),
                ] {
                    rows[row] += 1;
                }
            }
        }
        assert!(vars.iter().all(|c| *c == 1) && rows.iter().all(|c| *c == 1));
        // The equalities come first: clarabel's zero cone covers rows 0..6n.
        assert!((0..3).all(|axis| {
            (0..l.n).all(|r| {
                l.velocity_dynamics_row(axis, r) < l.equality_rows()
                    && l.input_upper_row(axis, r) >= l.equality_rows()
            })
        }));
    }
}
