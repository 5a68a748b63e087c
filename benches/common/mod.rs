#![allow(dead_code)] // shared by several bench and example targets, each using a part
//! The benchmark scene, shared by the criterion benches and `examples/profile.rs`: the seed's
//! dam break scaled up, a square fluid block of side n dx in a 3n x 2n tank with two wall
//! layers, the seed's parameters (h = dx = 0.5, and unless the caller gives one the seed's
//! sound speed c0 = |g| / eta = 980, which every earlier measurement used), after two warm-up
//! steps.

use sloshy::sampling::{box_walls, lattice};
use sloshy::{Params, Real, SoundSpeedRule, World};
use std::time::{Duration, Instant};

/// A dam break with about `n_fluid` fluid particles.
pub fn dam_break<T: Real>(n_fluid: usize, params: Params) -> World<T> {
    let side = (n_fluid as f64).sqrt().round();
    let dx = params.resolved_spacing();
    let layers = 2.0;
    let (w, h) = (
        (3.0 * side + 2.0 * layers) * dx,
        (2.0 * side + 2.0 * layers) * dx,
    );
    let params = Params {
        domain: Some(([0.0, 0.0], [w, h])),
        sound_speed_rule: SoundSpeedRule::Seed,
        ..params
    };
    let mut world = World::<T>::new(params).expect("parameters");
    world
        .add_boundary(&box_walls([0.0, 0.0], [w, h], dx, layers as usize).expect("walls"))
        .expect("boundary");
    let o = layers * dx;
    world
        .add_fluid(
            &lattice([o, o], [side * dx, side * dx], dx).expect("block"),
            None,
        )
        .expect("fluid");
    world.step_n(2).expect("warm-up steps");
    world
}

/// The median of `v` (the upper one of an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The phases of a step, in order.
pub const PHASES: [&str; 5] = ["neighbors", "density", "eos", "forces", "integrate"];

/// Runs one step phase by phase and returns the time of phase `timed` (None: the whole step).
pub fn timed_step<T: Real>(w: &mut World<T>, timed: Option<usize>) -> Duration {
    let mut spent = Duration::ZERO;
    let start = Instant::now();
    for k in 0..PHASES.len() {
        let t = Instant::now();
        match k {
            0 => w.update_neighbors(),
            1 => w.compute_density(),
            2 => w.compute_pressure(),
            3 => w.compute_forces(),
            _ => w.integrate().expect("step"),
        }
        if timed == Some(k) {
            spent = t.elapsed();
        }
    }
    if timed.is_none() {
        spent = start.elapsed();
    }
    spent
}

/// Adds about `factor` times the world's wall particles as extra walls far from the fluid
/// (a ring of boxes 1000 units above the tank), which no fluid particle ever reaches.
pub fn add_far_walls<T: Real>(w: &mut World<T>, factor: usize) {
    let dx = w.params().resolved_spacing();
    let target = factor * w.n_boundary();
    let mut k = 0.0;
    let mut added = 0;
    while added < target {
        let side = 200.0 * dx;
        let walls = box_walls([k * side * 1.5, 1000.0], [side, side], dx, 2).expect("walls");
        added += walls.len();
        w.add_boundary(&walls).expect("far walls");
        k += 1.0;
    }
}

/// A world that restarts from its initial state every `window` steps, so that a long
/// benchmark keeps measuring the early collapse (as the peers' runs do) instead of drifting into
/// a splashing state whose cost differs from run to run.
pub struct Rewinding<T: Real> {
    initial: World<T>,
    /// The world being stepped.
    pub world: World<T>,
    window: u64,
}

impl<T: Real> Rewinding<T> {
    /// Rewinds `world` every `window` steps.
    pub fn new(world: World<T>, window: u64) -> Self {
        Self {
            initial: world.clone(),
            world,
            window,
        }
    }

    /// One step timed as [`timed_step`]; the rewind itself is not timed.
    pub fn step(&mut self, timed: Option<usize>) -> Duration {
        self.rewind_if_due();
        timed_step(&mut self.world, timed)
    }

    /// One `World::step`, as users run it (the solver's own phases, its pressure solve, an
    /// adaptive dt); the rewind is not timed.
    pub fn world_step(&mut self) -> Duration {
        self.rewind_if_due();
        let start = Instant::now();
        self.world.step().expect("step");
        start.elapsed()
    }

    fn rewind_if_due(&mut self) {
        if self.world.steps() >= self.initial.steps() + self.window {
            self.world.clone_from(&self.initial);
        }
    }
}
