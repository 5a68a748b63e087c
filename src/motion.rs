//! Wall motion laws: a prescribed motion of a group of wall particles as a function of the
//! world's time, evaluated each step (no caller in the loop). A law gives each particle's
//! position relative to where it was at time 0 of the law (its anchor) and its velocity:
//!
//! - [`Motion::Sine`]: a translation d(t) = A (sin(2 pi t / T + phi) - sin phi), velocity
//!   A (2 pi / T) cos(2 pi t / T + phi): a sloshing tank's shaker, a piston wave maker;
//! - [`Motion::Table`]: a translation whose velocity is piecewise linear through rows
//!   (t, vx, vy), held at the first and last rows' values outside them; the displacement is
//!   its exact integral from t = 0;
//! - [`Motion::Rotate`]: a rotation about a centre by an angle theta(t) from a [`Turn`] law
//!   (a steady angular velocity, a sine of the angle, or a table of angular velocities), each
//!   particle at c + R(theta) (anchor - c) with velocity omega x (x - c).
//!
//! Positions come from the law itself, not from summing velocities, so a wall follows its law
//! to round-off however long it runs.

use crate::error::SphError;
use std::f64::consts::TAU;

/// A scalar law of time with its exact integral: a rate (velocity or angular velocity) and
/// the offset (displacement or angle) it accumulates from t = 0.
#[derive(Clone, Debug, PartialEq)]
pub enum Rate {
    /// A constant rate.
    Steady(f64),
    /// offset = A (sin(2 pi t / T + phi) - sin phi), rate = A (2 pi / T) cos(2 pi t / T + phi).
    Sine {
        /// Amplitude A of the offset.
        amplitude: f64,
        /// Period T.
        period: f64,
        /// Phase phi (radians).
        phase: f64,
    },
    /// The rate piecewise linear through (t_k, r_k), held at the end values outside.
    Table {
        /// Strictly increasing times.
        times: Vec<f64>,
        /// The rate at each time.
        rates: Vec<f64>,
    },
}

impl Rate {
    /// The rate at time `t`.
    pub fn rate(&self, t: f64) -> f64 {
        match self {
            Rate::Steady(r) => *r,
            Rate::Sine {
                amplitude,
                period,
                phase,
            } => amplitude * (TAU / period) * (TAU * t / period + phase).cos(),
            Rate::Table { times, rates } => Column::new(times, rates).rate(t),
        }
    }

    /// The rate's time derivative at `t` (a table's slope on the segment holding `t`, 0
    /// outside the table).
    pub fn slope(&self, t: f64) -> f64 {
        match self {
            Rate::Steady(_) => 0.0,
            Rate::Sine {
                amplitude,
                period,
                phase,
            } => {
                let w = TAU / period;
                -amplitude * w * w * (w * t + phase).sin()
            }
            Rate::Table { times, rates } => Column::new(times, rates).slope(t),
        }
    }

    /// The offset accumulated from t = 0 to `t` (negative before 0).
    pub fn offset(&self, t: f64) -> f64 {
        match self {
            Rate::Steady(r) => r * t,
            Rate::Sine {
                amplitude,
                period,
                phase,
            } => amplitude * ((TAU * t / period + phase).sin() - phase.sin()),
            Rate::Table { times, rates } => Column::new(times, rates).offset(t),
        }
    }

    /// The largest |rate| the law ever takes.
    pub fn peak(&self) -> f64 {
        match self {
            Rate::Steady(r) => r.abs(),
            Rate::Sine {
                amplitude, period, ..
            } => amplitude.abs() * TAU / period,
            Rate::Table { rates, .. } => rates.iter().fold(0.0, |m, r| m.max(r.abs())),
        }
    }
}

/// A piecewise-linear rate through points (t_k, r_k), held at the end values outside, read
/// in place: from a [`Rate::Table`]'s two vectors, or from one column of a
/// [`Motion::Table`]'s rows (no copy per step).
#[derive(Clone, Copy)]
enum Column<'a> {
    Split { times: &'a [f64], rates: &'a [f64] },
    Rows { rows: &'a [[f64; 3]], c: usize },
}

impl<'a> Column<'a> {
    fn new(times: &'a [f64], rates: &'a [f64]) -> Self {
        Column::Split { times, rates }
    }

    fn rows(rows: &'a [[f64; 3]], c: usize) -> Self {
        Column::Rows { rows, c }
    }

    fn len(&self) -> usize {
        match self {
            Column::Split { times, .. } => times.len(),
            Column::Rows { rows, .. } => rows.len(),
        }
    }

    fn t(&self, k: usize) -> f64 {
        match self {
            Column::Split { times, .. } => times[k],
            Column::Rows { rows, .. } => rows[k][0],
        }
    }

    fn r(&self, k: usize) -> f64 {
        match self {
            Column::Split { rates, .. } => rates[k],
            Column::Rows { rows, c } => rows[k][*c],
        }
    }

    /// The rate at `t`.
    fn rate(&self, t: f64) -> f64 {
        let n = self.len();
        let k = (0..n).take_while(|&k| self.t(k) <= t).count();
        if k == 0 {
            self.r(0)
        } else if k == n {
            self.r(k - 1)
        } else {
            let s = (t - self.t(k - 1)) / (self.t(k) - self.t(k - 1));
            self.r(k - 1) + s * (self.r(k) - self.r(k - 1))
        }
    }

    /// The rate's slope at `t`: that of the segment holding `t` (the later one at a row's
    /// time), 0 outside the rows.
    fn slope(&self, t: f64) -> f64 {
        let n = self.len();
        let k = (0..n).take_while(|&k| self.t(k) <= t).count();
        if k == 0 || k == n {
            0.0
        } else {
            (self.r(k) - self.r(k - 1)) / (self.t(k) - self.t(k - 1))
        }
    }

    /// The rate's integral from t = 0 to `t`.
    fn offset(&self, t: f64) -> f64 {
        self.integral_to(t) - self.integral_to(0.0)
    }

    /// The rate's integral from the first time to `t` (held values outside).
    fn integral_to(&self, t: f64) -> f64 {
        let n = self.len();
        if t <= self.t(0) {
            return self.r(0) * (t - self.t(0));
        }
        let mut sum = 0.0;
        for k in 1..n {
            if t <= self.t(k) {
                return sum + 0.5 * (t - self.t(k - 1)) * (self.r(k - 1) + self.rate(t));
            }
            sum += 0.5 * (self.t(k) - self.t(k - 1)) * (self.r(k - 1) + self.r(k));
        }
        sum + self.r(n - 1) * (t - self.t(n - 1))
    }
}

/// How a rotation's angle moves (see [`Motion::Rotate`]).
pub type Turn = Rate;

/// A wall motion law (module docs).
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// A sinusoidal translation of displacement amplitude `amplitude` (per axis), period and
    /// phase shared by both axes.
    Sine {
        /// Displacement amplitude (ax, ay).
        amplitude: [f64; 2],
        /// Period T.
        period: f64,
        /// Phase phi (radians).
        phase: f64,
    },
    /// A translation with a piecewise-linear velocity through rows (t, vx, vy).
    Table {
        /// The rows (t, vx, vy), t strictly increasing.
        rows: Vec<[f64; 3]>,
    },
    /// A rotation about `centre` by the angle of `turn` (radians, counter-clockwise).
    Rotate {
        /// The centre of rotation.
        centre: [f64; 2],
        /// The angle's law: its rate is the angular velocity.
        turn: Turn,
    },
}

impl Motion {
    /// Checks the law's numbers (finite, and a finite peak speed); the error names `motion`.
    pub fn validate(&self) -> Result<(), SphError> {
        self.validate_numbers()?;
        let peak = match self {
            Motion::Rotate { turn, .. } => turn.peak(),
            m => m.peak_speed(0.0),
        };
        if !peak.is_finite() {
            return Err(SphError::invalid(
                "motion",
                format!("its peak speed (or angular velocity) is not finite: {peak}"),
            ));
        }
        Ok(())
    }

    fn validate_numbers(&self) -> Result<(), SphError> {
        let bad = |m: String| Err(SphError::invalid("motion", m));
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        match self {
            Motion::Sine {
                amplitude,
                period,
                phase,
            } => {
                if !(finite(amplitude) && phase.is_finite()) {
                    return bad(format!(
                        "sine: amplitude and phase must be finite, got {amplitude:?}, {phase}"
                    ));
                }
                check_period(*period)
            }
            Motion::Table { rows } => {
                check_table(&rows.iter().map(|r| r[0]).collect::<Vec<_>>())?;
                if !rows.iter().all(|r| finite(r)) {
                    return bad("table: every value must be finite".to_string());
                }
                Ok(())
            }
            Motion::Rotate { centre, turn } => {
                if !finite(centre) {
                    return bad(format!("rotate: centre must be finite, got {centre:?}"));
                }
                match turn {
                    Rate::Steady(w) if !w.is_finite() => {
                        bad(format!("rotate: omega must be finite, got {w}"))
                    }
                    Rate::Steady(_) => Ok(()),
                    Rate::Sine {
                        amplitude,
                        period,
                        phase,
                    } => {
                        if !(amplitude.is_finite() && phase.is_finite()) {
                            return bad(format!(
                                "rotate: sine amplitude and phase must be finite, got \
                                 {amplitude}, {phase}"
                            ));
                        }
                        check_period(*period)
                    }
                    Rate::Table { times, rates } => {
                        check_table(times)?;
                        if !finite(rates) {
                            return bad("rotate: every angular velocity must be finite".into());
                        }
                        Ok(())
                    }
                }
            }
        }
    }

    /// The translation (dx, dy) from t = 0 to `t`, and the velocity and acceleration at `t`
    /// (None for a rotation).
    fn translation(&self, t: f64) -> Option<([f64; 2], [f64; 2], [f64; 2])> {
        match self {
            Motion::Sine {
                amplitude,
                period,
                phase,
            } => {
                let law = |a: f64| Rate::Sine {
                    amplitude: a,
                    period: *period,
                    phase: *phase,
                };
                let (x, y) = (law(amplitude[0]), law(amplitude[1]));
                Some((
                    [x.offset(t), y.offset(t)],
                    [x.rate(t), y.rate(t)],
                    [x.slope(t), y.slope(t)],
                ))
            }
            Motion::Table { rows } => {
                // each axis read from the rows in place (no copy per step)
                let (x, y) = (Column::rows(rows, 1), Column::rows(rows, 2));
                Some((
                    [x.offset(t), y.offset(t)],
                    [x.rate(t), y.rate(t)],
                    [x.slope(t), y.slope(t)],
                ))
            }
            Motion::Rotate { .. } => None,
        }
    }

    /// The position at `t` of the particle whose position at the law's time 0 is `anchor`,
    /// and its velocity then.
    pub fn at(&self, anchor: [f64; 2], t: f64) -> ([f64; 2], [f64; 2]) {
        self.apply(&self.frame(t), anchor)
    }

    /// The law's state at `t`, shared by all its particles (see [`Motion::apply`]).
    pub fn frame(&self, t: f64) -> Frame {
        match self {
            Motion::Rotate { centre, turn } => {
                let (s, c) = turn.offset(t).sin_cos();
                Frame::Rotation {
                    centre: *centre,
                    cos: c,
                    sin: s,
                    omega: turn.rate(t),
                    alpha: turn.slope(t),
                }
            }
            _ => {
                let (d, v, a) = self.translation(t).unwrap_or_default();
                Frame::Translation { d, v, a }
            }
        }
    }

    /// Position and velocity of the particle anchored at `anchor`, in `frame`.
    pub fn apply(&self, frame: &Frame, anchor: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        match *frame {
            Frame::Translation { d, v, .. } => ([anchor[0] + d[0], anchor[1] + d[1]], v),
            Frame::Rotation {
                centre,
                cos,
                sin,
                omega,
                ..
            } if sin == 0.0 && cos == 1.0 => (
                anchor,
                [
                    -omega * (anchor[1] - centre[1]),
                    omega * (anchor[0] - centre[0]),
                ],
            ),
            Frame::Rotation {
                centre,
                cos,
                sin,
                omega,
                ..
            } => {
                let r = [anchor[0] - centre[0], anchor[1] - centre[1]];
                let q = [cos * r[0] - sin * r[1], sin * r[0] + cos * r[1]];
                (
                    [centre[0] + q[0], centre[1] + q[1]],
                    [-omega * q[1], omega * q[0]],
                )
            }
        }
    }

    /// The velocity in `frame` of a particle at `x` (a wall in place that shows the law's
    /// velocity: a translation's, or omega x (x - c) of a rotation).
    pub fn velocity_at(&self, frame: &Frame, x: [f64; 2]) -> [f64; 2] {
        match *frame {
            Frame::Translation { v, .. } => v,
            Frame::Rotation { centre, omega, .. } => {
                [-omega * (x[1] - centre[1]), omega * (x[0] - centre[0])]
            }
        }
    }

    /// The acceleration in `frame` of a particle at `x` that follows the law: a translation's,
    /// or alpha x (x - c) - omega^2 (x - c) of a rotation (tangential and centripetal).
    pub fn acceleration_at(&self, frame: &Frame, x: [f64; 2]) -> [f64; 2] {
        match *frame {
            Frame::Translation { a, .. } => a,
            Frame::Rotation {
                centre,
                omega,
                alpha,
                ..
            } => {
                let r = [x[0] - centre[0], x[1] - centre[1]];
                let w2 = omega * omega;
                [-alpha * r[1] - w2 * r[0], alpha * r[0] - w2 * r[1]]
            }
        }
    }

    /// The anchor (position at the law's time 0) of a particle at `x` at time `t`.
    pub fn anchor_of(&self, x: [f64; 2], t: f64) -> [f64; 2] {
        match self.frame(t) {
            Frame::Translation { d, .. } => [x[0] - d[0], x[1] - d[1]],
            // (no turn yet: the anchor is the position itself, bitwise)
            Frame::Rotation { sin, cos, .. } if sin == 0.0 && cos == 1.0 => x,
            Frame::Rotation {
                centre, cos, sin, ..
            } => {
                let r = [x[0] - centre[0], x[1] - centre[1]];
                [
                    centre[0] + cos * r[0] + sin * r[1],
                    centre[1] - sin * r[0] + cos * r[1],
                ]
            }
        }
    }

    /// The largest speed a particle anchored within `radius` of a rotation's centre ever has
    /// (any radius for a translation).
    pub fn peak_speed(&self, radius: f64) -> f64 {
        match self {
            Motion::Sine {
                amplitude, period, ..
            } => amplitude[0].hypot(amplitude[1]) * TAU / period,
            Motion::Table { rows } => rows.iter().fold(0.0, |m, r| m.max(r[1].hypot(r[2]))),
            Motion::Rotate { turn, .. } => turn.peak() * radius,
        }
    }
}

/// A law's state at one time (see [`Motion::frame`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Frame {
    /// Displacement, velocity and acceleration of a translation.
    Translation {
        /// Displacement from t = 0.
        d: [f64; 2],
        /// Velocity.
        v: [f64; 2],
        /// Acceleration.
        a: [f64; 2],
    },
    /// A rotation by an angle (its cosine and sine) at angular velocity `omega`.
    Rotation {
        /// The centre.
        centre: [f64; 2],
        /// cos theta.
        cos: f64,
        /// sin theta.
        sin: f64,
        /// d theta / dt.
        omega: f64,
        /// d omega / dt.
        alpha: f64,
    },
}

fn check_period(period: f64) -> Result<(), SphError> {
    if period.is_finite() && period > 0.0 {
        Ok(())
    } else {
        Err(SphError::invalid(
            "motion",
            format!("sine: period must be positive and finite, got {period}"),
        ))
    }
}

fn check_table(times: &[f64]) -> Result<(), SphError> {
    if times.len() < 2 {
        return Err(SphError::invalid(
            "motion",
            format!("table: needs at least 2 rows, got {}", times.len()),
        ));
    }
    if !times.windows(2).all(|w| w[0] < w[1]) || !times.iter().all(|t| t.is_finite()) {
        return Err(SphError::invalid(
            "motion",
            "table: the times must be finite and strictly increasing",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_integrates_its_piecewise_linear_rate_exactly() {
        // rate 0 -> 2 over [0, 1], 2 -> 0 over [1, 3], held at 0 after: offsets t^2, then
        // 1 + 2 (t - 1) - (t - 1)^2 / 2, 3 from t = 3 on; held at 0 before t = 0 too
        let r = Rate::Table {
            times: vec![0.0, 1.0, 3.0],
            rates: vec![0.0, 2.0, 0.0],
        };
        for (t, want) in [
            (-1.0, 0.0),
            (0.5, 0.25),
            (1.0, 1.0),
            (2.0, 2.5),
            (3.0, 3.0),
            (7.0, 3.0),
        ] {
            assert!(
                (r.offset(t) - want).abs() < 1e-15,
                "t = {t}: {}",
                r.offset(t)
            );
        }
        assert_eq!(
            (r.rate(-1.0), r.rate(0.5), r.rate(2.0), r.rate(9.0)),
            (0.0, 1.0, 1.0, 0.0)
        );
        // a table starting after t = 0 is held at its first rate back to 0
        let late = Rate::Table {
            times: vec![1.0, 2.0],
            rates: vec![1.0, 1.0],
        };
        assert!((late.offset(0.5) - 0.5).abs() < 1e-15 && (late.offset(3.0) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn a_sine_starts_at_its_anchor_and_its_velocity_is_the_derivative() {
        let m = Motion::Sine {
            amplitude: [0.3, -0.1],
            period: 2.0,
            phase: 0.7,
        };
        let (x0, _) = m.at([1.0, 2.0], 0.0);
        assert_eq!(x0, [1.0, 2.0]);
        for t in [0.1, 0.9, 3.3] {
            let e = 1e-6;
            let (xp, _) = m.at([0.0, 0.0], t + e);
            let (xm, _) = m.at([0.0, 0.0], t - e);
            let (_, v) = m.at([0.0, 0.0], t);
            for c in 0..2 {
                assert!(((xp[c] - xm[c]) / (2.0 * e) - v[c]).abs() < 1e-8);
            }
        }
        assert!((m.peak_speed(0.0) - 0.1f64.hypot(0.3) * std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn a_rotation_keeps_distances_and_inverts() {
        let m = Motion::Rotate {
            centre: [1.0, 1.0],
            turn: Rate::Steady(0.5),
        };
        let (x, v) = m.at([3.0, 1.0], std::f64::consts::PI); // a quarter turn
        assert!(
            (x[0] - 1.0).abs() < 1e-15 && (x[1] - 3.0).abs() < 1e-15,
            "{x:?}"
        );
        assert!((v[0] + 1.0).abs() < 1e-15 && v[1].abs() < 1e-15, "{v:?}");
        let a = m.anchor_of(x, std::f64::consts::PI);
        assert!((a[0] - 3.0).abs() < 1e-15 && (a[1] - 1.0).abs() < 1e-15);
        assert_eq!(m.peak_speed(2.0), 1.0);
    }

    #[test]
    fn the_acceleration_is_the_velocitys_derivative_for_every_law() {
        // (a central difference of the velocity the law gives a particle that follows it,
        // away from a table's rows where its slope jumps)
        let laws = [
            Motion::Sine {
                amplitude: [0.3, -0.1],
                period: 2.0,
                phase: 0.7,
            },
            Motion::Table {
                rows: vec![[0.0, 0.0, 1.0], [1.0, 2.0, -1.0], [3.0, 0.5, 0.0]],
            },
            Motion::Rotate {
                centre: [1.0, -0.5],
                turn: Rate::Sine {
                    amplitude: 0.4,
                    period: 1.5,
                    phase: 0.2,
                },
            },
            Motion::Rotate {
                centre: [0.0, 0.0],
                turn: Rate::Table {
                    times: vec![0.0, 2.0],
                    rates: vec![1.0, -1.0],
                },
            },
        ];
        let anchor = [2.0, 1.5];
        for m in &laws {
            for t in [0.3, 1.7, 2.5, 4.0] {
                let e = 1e-6;
                let (_, vp) = m.at(anchor, t + e);
                let (_, vm) = m.at(anchor, t - e);
                let (x, _) = m.at(anchor, t);
                let a = m.acceleration_at(&m.frame(t), x);
                for c in 0..2 {
                    let fd = (vp[c] - vm[c]) / (2.0 * e);
                    assert!((fd - a[c]).abs() < 1e-6, "{m:?} t = {t}: {a:?} vs {fd}");
                }
            }
        }
        // held outside a table: no acceleration
        let m = &laws[1];
        assert_eq!(m.acceleration_at(&m.frame(5.0), [0.0, 0.0]), [0.0, 0.0]);
    }

    #[test]
    fn bad_laws_name_motion() {
        let bad = [
            Motion::Sine {
                amplitude: [1.0, 0.0],
                period: 0.0,
                phase: 0.0,
            },
            Motion::Table {
                rows: vec![[0.0, 1.0, 0.0]],
            },
            Motion::Table {
                rows: vec![[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
            },
            Motion::Rotate {
                centre: [f64::NAN, 0.0],
                turn: Rate::Steady(1.0),
            },
        ];
        for m in bad {
            match m.validate() {
                Err(SphError::InvalidArgument { name: "motion", .. }) => {}
                other => panic!("{m:?}: {other:?}"),
            }
        }
    }
}
