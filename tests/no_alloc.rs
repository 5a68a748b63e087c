//! Once warm, a step allocates nothing: a counting global allocator watches 50 steps of a
//! resting tank for every solver (and Adami walls), on a 2-thread pool. Only the pool's
//! threads are watched (set by the pool's start handler; the test checks that an allocation
//! there is seen): the test harness's own threads allocate at times of their choosing.

use sloshy::sampling::{box_walls, lattice};
use sloshy::{Params, Solver, TimeStep, WallModel, World};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local!(static WATCHED: Cell<bool> = const { Cell::new(false) });

fn count() {
    if WATCHED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// 50 warm steps of a resting tank with `params`: no allocation on the pool's threads.
fn assert_warm_steps_do_not_allocate(name: &str, params: Params) {
    // only the pool's threads count their allocations
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .start_handler(|_| WATCHED.with(|w| w.set(true)))
        .build()
        .unwrap();
    pool.install(|| {
        let params = Params {
            domain: Some(([0.0, 0.0], [40.0, 24.0])),
            ..params
        };
        let mut w = World::<f64>::new(params).unwrap();
        w.add_boundary(&box_walls([0.0, 0.0], [40.0, 24.0], 0.5, 2).unwrap())
            .unwrap();
        // 76 x 28 = 2,128 fluid particles: above the size below which the half-shell passes
        // run on one thread, so their parallel path is watched too
        w.add_fluid(&lattice([1.0, 1.0], [38.0, 14.0], 0.5).unwrap(), None)
            .unwrap();
        assert!(w.n_fluid() > sloshy::neighbors::SERIAL_LEN);
        w.step_n(20).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        w.step_n(50).unwrap();
        let during = ALLOCATIONS.load(Ordering::Relaxed) - before;
        assert_eq!(during, 0, "{name}: {during} allocations in 50 steps");
        // the counter works: an allocation on this (watched) thread is seen
        let probe = std::hint::black_box(vec![0u8; 64]);
        assert!(
            ALLOCATIONS.load(Ordering::Relaxed) > before,
            "{name}: nothing was watched"
        );
        drop(probe);
    });
}

#[test]
fn steps_do_not_allocate_once_warm() {
    assert_warm_steps_do_not_allocate("wcsph", Params::default());
    let adami = Params {
        wall_model: WallModel::Adami,
        ..Params::default()
    };
    assert_warm_steps_do_not_allocate("wcsph, Adami walls", adami);
    let delta = Params {
        solver: Solver::DeltaSph,
        ..Params::default()
    };
    assert_warm_steps_do_not_allocate("delta_sph", delta);
    let dfsph = Params {
        solver: Solver::Dfsph,
        time_step: TimeStep::Adaptive,
        dt: 1e-2,
        ..Params::default()
    };
    assert_warm_steps_do_not_allocate("dfsph", dfsph);
    // the default neighbour lists rebuilt every step (no skin), and no lists (cells searched
    // every step)
    let rebuilt = Params {
        neighbor_skin: 0.0,
        ..Params::default()
    };
    assert_warm_steps_do_not_allocate("wcsph, lists rebuilt every step", rebuilt);
    let cells = Params {
        neighbor_lists: false,
        ..Params::default()
    };
    assert_warm_steps_do_not_allocate("wcsph, no lists", cells);
}
