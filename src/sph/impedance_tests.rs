//! The Adami walls' acoustic contact pressure (particles.rs, `WallImpedance`) in the force pass:
//! one fluid particle over a flat wall, the pass with the impedance against the pass without.

use super::{forces, ForceMode, Viscosity};
use crate::kernel::{CubicSpline, SmoothingKernel};
use crate::neighbors::CellGrid;
use crate::params::ViscosityForm;
use crate::particles::{FluidView, WallImpedance, WallView, Walls};
use glam::DVec2;

const H: f64 = 0.5;
const DX: f64 = 0.5;
const MASS: f64 = 250.0;
const C0: f64 = 50.0;
const RHO_I: f64 = 1000.0;
const RHO_B: f64 = 1004.0;

/// Four rows of a flat floor, 40 wall particles wide, below y = 0, at `RHO_B` and zero
/// pressure, moving with `velocity` (at rest: zero).
fn floor_moving(velocity: DVec2) -> Walls<f64> {
    let mut walls = Walls::new(2.0 * H, [None, None], false, true);
    let pts: Vec<DVec2> = (0..4)
        .flat_map(|r| {
            (0..40).map(move |c| DVec2::new((c as f64 - 19.5) * DX, -(r as f64 + 0.5) * DX))
        })
        .collect();
    let moving = velocity != DVec2::ZERO;
    walls.append(&pts, &vec![velocity; pts.len()], &vec![moving; pts.len()]);
    walls.sort(2.0 * H, 1);
    walls.rho_static.fill(RHO_B);
    walls.pr_static.fill(0.0);
    walls.reset_to_static();
    walls
}

fn floor() -> Walls<f64> {
    floor_moving(DVec2::ZERO)
}

/// The acceleration of one fluid particle at `x` with velocity `v` (p = 0, no gravity, no
/// viscosity) from the floor, with the impedance `z` or without.
fn accel(walls: &Walls<f64>, x: DVec2, v: DVec2, z: Option<WallImpedance<f64>>) -> DVec2 {
    accel_in(walls, x, v, z, true)
}

/// [`accel`] in the pressure mode with `wall_impedance` as given.
fn accel_in(
    walls: &Walls<f64>,
    x: DVec2,
    v: DVec2,
    z: Option<WallImpedance<f64>>,
    wall_impedance: bool,
) -> DVec2 {
    let k = SmoothingKernel::<f64, CubicSpline>::new(H);
    let (xs, vs, rho, pr) = (vec![x], vec![v], vec![RHO_I], vec![0.0]);
    let mut grid = CellGrid::new(2.0 * H);
    grid.build(&xs, &[0]);
    let fluid = FluidView {
        x: &xs,
        v: &vs,
        rho: &rho,
        pr: &pr,
        grid: &grid,
    };
    let b = walls.view().map(|w| WallView { impedance: z, ..w });
    let (mut acc, mut drho) = (vec![DVec2::ZERO], vec![0.0]);
    let mode = ForceMode::Pressure { wall_impedance };
    let form = ViscosityForm::Symmetric;
    forces(
        &k,
        MASS,
        DVec2::ZERO,
        Viscosity::Laminar { nu: 0.0, form },
        mode,
        fluid,
        b,
        None,
        &mut acc,
        &mut drho,
        None,
    );
    acc[0]
}

/// sum_b grad_i W_ib over the floor's points.
fn grad_sum(walls: &Walls<f64>, x: DVec2) -> DVec2 {
    let k = SmoothingKernel::<f64, CubicSpline>::new(H);
    let mut grad = DVec2::ZERO;
    for &xb in &walls.x {
        let d = x - xb;
        let r = d.length();
        if r > 0.0 && r < 2.0 * H {
            grad += d * (k.dw_dr(r) / r);
        }
    }
    grad
}

const Z: WallImpedance<f64> = WallImpedance {
    sound_speed: C0,
    clamp: true,
};

#[test]
fn a_particle_moving_into_the_wall_meets_the_water_hammer_pressure() {
    let walls = floor();
    let x = DVec2::new(0.1, 0.6 * DX);
    for speed in [0.3, 2.0] {
        let v = DVec2::new(0.0, -speed); // towards the floor
        let extra = accel(&walls, x, v, Some(Z)) - accel(&walls, x, v, None);
        // each pair's p / rho^2 sum gains 4 c0 u / (rho_i + rho_b), u = v . n the speed along
        // the wall's normal at i, n the direction of sum_b grad W_ib (off the vertical by the
        // floor's discreteness: x = 0.1 is no symmetry line of its points); the extra
        // acceleration is then -m 4 c0 u / (rho_i + rho_b) sum_b grad W_ib, written out here
        let grad = grad_sum(&walls, x);
        let u = v.dot(grad / grad.length());
        let expected = grad * (-MASS * 4.0 * C0 * u / (RHO_I + RHO_B));
        assert!(expected.y > 0.0, "it pushes the particle off the floor");
        assert!(
            (extra - expected).length() <= 1e-12 * expected.length(),
            "speed {speed}: {extra} against {expected}"
        );
    }
}

#[test]
fn sliding_along_the_wall_is_not_resisted_and_the_wall_never_pulls() {
    let walls = floor();
    let x = DVec2::new(0.1, 0.6 * DX);
    // the extra force is along the wall's normal whatever the velocity, so a particle sliding
    // along the floor loses energy to it only through the normal's tilt by the floor's
    // discreteness (here about 1e-3 rad): its power is (t . n)^2 ~ 1e-6 of that of the same
    // speed into the floor
    let power = |v: DVec2| (accel(&walls, x, v, Some(Z)) - accel(&walls, x, v, None)).dot(v);
    let (slide, into) = (power(DVec2::new(3.0, 0.0)), power(DVec2::new(0.0, -3.0)));
    assert!(into < 0.0 && slide <= 0.0, "dissipative: {into} {slide}");
    assert!(slide.abs() <= 1e-4 * into.abs(), "{slide} against {into}");
    // leaving the wall fast: p* < 0 is clamped with the equation of state, so the floor does
    // not pull the particle back; unclamped, it does
    let away = DVec2::new(0.0, 5.0);
    assert_eq!(accel(&walls, x, away, Some(Z)), DVec2::ZERO);
    let unclamped = WallImpedance { clamp: false, ..Z };
    assert!(accel(&walls, x, away, Some(unclamped)).y < 0.0);
}

#[test]
fn the_impedance_sees_the_speed_relative_to_a_moving_wall_and_only_where_asked() {
    let x = DVec2::new(0.1, 0.6 * DX);
    let v = DVec2::new(3.0, 0.0);
    // a floor sliding with the particle: no relative motion, no extra force at all
    let sliding = floor_moving(v);
    assert_eq!(accel(&sliding, x, v, Some(Z)), accel(&sliding, x, v, None));
    // the same particle over a floor at rest moves along its (tilted) normal: a force
    let floor = floor();
    assert_ne!(accel(&floor, x, v, Some(Z)), accel(&floor, x, v, None));
    // the mode without the impedance ignores one in the walls' view
    let into = DVec2::new(0.0, -2.0);
    assert_eq!(
        accel_in(&floor, x, into, Some(Z), false),
        accel(&floor, x, into, None)
    );
}
