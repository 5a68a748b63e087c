//! Criterion benchmarks: `World::step` as users run it for every solver (group `world_step`:
//! wcsph, delta_sph and dfsph with its adaptive dt, each with the default Verlet neighbour lists
//! and without them (`_cells`), f32 and f64, 10k, 100k and 1M fluid particles, 2 threads); and for WCSPH each phase of a step, the phases in sequence (`step`:
//! WCSPH's phases called one by one), and the bare neighbour pass (sum W over the fluid pairs in
//! half shells, nothing else: the floor a step is measured against), the neighbour lists'
//! build alone (`lists`: what a step adds once some particle has moved half the skin), on a
//! dam break of about
//! 10k, 100k, 1M and 4M fluid particles, f32 and f64, 1 and 2 threads.
//!
//!     cargo bench                              # everything (about 15 minutes on 2 cores)
//!     cargo bench -- 'step/f64/100000/'        # a subset (criterion's name filter)
//!     python3 benches/criterion_table.py       # the last results as a table
//!
//! Throughput is in fluid particles per second (elements/s): for `step`, fluid particle-steps
//! per second. A phase is timed inside real steps (the world advances between iterations), so
//! each phase sees the state it sees in a run: for example, the neighbour build re-sorts
//! particles that have just moved. Every 50 steps the world rewinds to its start, so all
//! benches measure the first 50 steps of the collapse. The scene is in benches/common.

mod common;

use common::{Rewinding, PHASES};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sloshy::{Params, Real, Solver, TimeStep};
use std::time::Duration;

/// Steps before a benchmark world rewinds to its initial state (benches/common).
const REWIND: u64 = 50;
const SIZES: [usize; 4] = [10_000, 100_000, 1_000_000, 4_000_000];
const THREADS: [usize; 2] = [1, 2];
fn bench_precision<T: Real>(c: &mut Criterion) {
    for &threads in &THREADS {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        for &n in &SIZES {
            let mut run = Rewinding::new(
                pool.install(|| common::dam_break::<T>(n, Params::default())),
                REWIND,
            );
            let id = format!("{}/{}/{}t", T::NAME, n, threads);
            let mut group = c.benchmark_group("sph");
            group.throughput(Throughput::Elements(run.world.n_fluid() as u64));
            group.sample_size(10);
            group.warm_up_time(Duration::from_millis(if n >= 1_000_000 {
                1000
            } else {
                300
            }));
            group.measurement_time(Duration::from_secs(match n {
                n if n >= 4_000_000 => 12,
                n if n >= 1_000_000 => 5,
                _ => 2,
            }));
            for (k, phase) in PHASES.iter().enumerate() {
                group.bench_function(BenchmarkId::new(*phase, &id), |b| {
                    b.iter_custom(|iters| {
                        pool.install(|| (0..iters).map(|_| run.step(Some(k))).sum())
                    })
                });
            }
            group.bench_function(BenchmarkId::new("step", &id), |b| {
                b.iter_custom(|iters| pool.install(|| (0..iters).map(|_| run.step(None)).sum()))
            });
            let mut out = Vec::new();
            group.bench_function(BenchmarkId::new("gather", &id), |b| {
                b.iter(|| pool.install(|| run.world.gather_pass(&mut out)))
            });
            group.bench_function(BenchmarkId::new("lists", &id), |b| {
                b.iter(|| assert!(pool.install(|| run.world.rebuild_lists_pass())))
            });
            let cells = Params {
                neighbor_lists: false,
                ..Params::default()
            };
            let mut with_cells =
                Rewinding::new(pool.install(|| common::dam_break::<T>(n, cells)), REWIND);
            group.bench_function(BenchmarkId::new("step_cells", &id), |b| {
                b.iter_custom(|iters| {
                    pool.install(|| (0..iters).map(|_| with_cells.step(None)).sum())
                })
            });
            group.finish();
        }
    }
}

/// What a scene does not need costs nothing (100k particles, f64, 2 threads): a full step of
/// the tank alone and with ten times more wall particles far away (the same dynamics); and the
/// force pass with and without viscosity and gravity, on the same state.
fn bench_scene_costs(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool");
    let n = 100_000;
    let base = Params::default();
    let mut group = c.benchmark_group("scene");
    group.sample_size(20);
    group.measurement_time(Duration::from_secs(3));
    group.throughput(Throughput::Elements(99_856));
    for (name, far_walls) in [("base", false), ("far_walls_x10", true)] {
        let world = pool.install(|| {
            let mut w = common::dam_break::<f64>(n, base.clone());
            if far_walls {
                common::add_far_walls(&mut w, 10);
            }
            w
        });
        let mut run = Rewinding::new(world, REWIND);
        group.bench_function(BenchmarkId::new("step", name), |b| {
            b.iter_custom(|iters| pool.install(|| (0..iters).map(|_| run.step(None)).sum()))
        });
    }
    let variants = [
        ("base", base.clone()),
        (
            "viscosity_0",
            Params {
                viscosity: 0.0,
                ..base.clone()
            },
        ),
        (
            "gravity_0",
            Params {
                gravity: [0.0, 0.0],
                sound_speed: Some(980.0),
                ..base
            },
        ),
    ];
    for (name, params) in variants {
        let mut world = pool.install(|| common::dam_break::<f64>(n, params));
        group.bench_function(BenchmarkId::new("forces", name), |b| {
            b.iter(|| pool.install(|| world.compute_forces()))
        });
    }
    group.finish();
}

/// `World::step` for every solver on the dam break, 2 threads: delta-SPH at the seed's fixed
/// dt, DFSPH with the adaptive step it is made for (dt 1e-2 as the cap).
fn bench_world_step<T: Real>(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool");
    let solvers = [
        ("wcsph", Params::default()),
        (
            "delta_sph",
            Params {
                solver: Solver::DeltaSph,
                ..Params::default()
            },
        ),
        (
            "dfsph",
            Params {
                solver: Solver::Dfsph,
                time_step: TimeStep::Adaptive,
                dt: 1e-2,
                ..Params::default()
            },
        ),
    ];
    // each again without the neighbour lists (cells searched every step)
    let solvers: Vec<(String, Params)> = solvers
        .into_iter()
        .flat_map(|(name, p)| {
            let cells = Params {
                neighbor_lists: false,
                ..p.clone()
            };
            [(name.to_string(), p), (format!("{name}_cells"), cells)]
        })
        .collect();
    for &n in &SIZES[..3] {
        for (name, params) in &solvers {
            let mut run = Rewinding::new(
                pool.install(|| common::dam_break::<T>(n, params.clone())),
                REWIND,
            );
            let mut group = c.benchmark_group("world_step");
            group.throughput(Throughput::Elements(run.world.n_fluid() as u64));
            group.sample_size(10);
            group.measurement_time(Duration::from_secs(if n >= 1_000_000 { 8 } else { 3 }));
            let id = format!("{}/{}/{}/2t", name, T::NAME, n);
            group.bench_function(BenchmarkId::from_parameter(&id), |b| {
                b.iter_custom(|iters| pool.install(|| (0..iters).map(|_| run.world_step()).sum()))
            });
            group.finish();
        }
    }
}

fn benches(c: &mut Criterion) {
    bench_world_step::<f64>(c);
    bench_world_step::<f32>(c);
    bench_scene_costs(c);
    bench_precision::<f32>(c);
    bench_precision::<f64>(c);
}

criterion_group!(sph, benches);
criterion_main!(sph);
