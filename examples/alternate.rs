//! Two settings of the benchmark dam break (benches/common: the seed's scene scaled up), stepped
//! in alternation in one process: the machine's speed drifts between runs (on this project's
//! VM by up to 2.6x in a day), so two settings are compared only within one run.
//!
//!     cargo run --release --example alternate -- N "SETTING A" "SETTING B" [ROUNDS [THREADS]]
//!
//! A setting is a comma-separated list of `f32` or `f64`, `solver=NAME`, `skin=S` (the lists'
//! skin in h), `lists=on|off`, `h=X` (h over the spacing; the spacing stays the seed's 0.5), e.g.
//! `"f64,skin=0.25"` against `"f64,skin=0.1"`. ADVANCE=K steps each world K times first (a later
//! state of the collapse; default 200). Each round steps each world 100 steps, A first in even
//! rounds and B first in odd ones; prints each setting's median ms per step and B's time over
//! A's.

#[path = "../benches/common/mod.rs"]
mod common;

use sloshy::params::Choice;
use sloshy::{Params, Real, Solver, World};
use std::time::Instant;

/// A world of either precision: its fluid particle count, and a stepper of `k` steps at a
/// time returning the seconds they took.
type Stepper = (usize, Box<dyn FnMut(usize) -> f64>);

fn world<T: Real>(n: usize, params: Params, advance: usize) -> Stepper {
    let mut w: World<T> = common::dam_break(n, params);
    w.step_n(advance as u64).expect("advance");
    (
        w.n_fluid(),
        Box::new(move |k| {
            let t = Instant::now();
            w.step_n(k as u64).expect("step");
            t.elapsed().as_secs_f64()
        }),
    )
}

fn setting(n: usize, spec: &str, advance: usize) -> Result<Stepper, String> {
    let mut params = Params::default();
    let mut f32 = false;
    for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (key, value) = match item.split_once('=') {
            Some((k, v)) => (k, Some(v)),
            None => (item, None),
        };
        let number = || -> Result<f64, String> {
            let v = value.ok_or(format!("{key}: give {key}=NUMBER"))?;
            v.parse().map_err(|_| format!("{key}: a number, got {v:?}"))
        };
        match (key, value) {
            ("f32", None) => f32 = true,
            ("f64", None) => f32 = false,
            ("solver", Some(v)) => params.solver = Solver::parse(v).map_err(|e| e.to_string())?,
            ("skin", Some(_)) => params.neighbor_skin = number()?,
            ("lists", Some("on")) => params.neighbor_lists = true,
            ("lists", Some("off")) => params.neighbor_lists = false,
            ("h", Some(_)) => {
                // h over the spacing, the spacing kept (a world given only h takes dx = h)
                let dx = params.resolved_spacing();
                params.spacing = Some(dx);
                params.h = number()? * dx;
            }
            _ => {
                return Err(format!(
                    "unknown setting {item:?} (f32, f64, solver=NAME, skin=S, lists=on|off, h=X)"
                ))
            }
        }
    }
    Ok(if f32 {
        world::<f32>(n, params, advance)
    } else {
        world::<f64>(n, params, advance)
    })
}

/// Argument `k` parsed, or `default` where absent; exits with a message where it is not one.
fn arg<X: std::str::FromStr>(args: &[String], k: usize, name: &str, default: X) -> X {
    match args.get(k) {
        None => default,
        Some(v) => v
            .parse()
            .unwrap_or_else(|_| fail(&format!("{name}: got {v:?}"))),
    }
}

fn fail(message: &str) -> ! {
    eprintln!("alternate: {message}");
    std::process::exit(2);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        fail("usage: alternate N \"SETTING A\" \"SETTING B\" [ROUNDS [THREADS]]");
    }
    let n: usize = arg(&args, 1, "N", 0);
    let rounds: usize = arg(&args, 4, "ROUNDS", 15);
    let threads: usize = arg(&args, 5, "THREADS", 2);
    if n == 0 || rounds == 0 || threads == 0 {
        fail("N, ROUNDS and THREADS must be at least 1");
    }
    let advance: usize = match std::env::var("ADVANCE") {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| fail(&format!("ADVANCE: got {v:?}"))),
        Err(_) => 200,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let make = |spec: &str| setting(n, spec, advance).unwrap_or_else(|e| fail(&e));
        let mut worlds = [make(&args[2]), make(&args[3])];
        let mut times = [Vec::new(), Vec::new()];
        for round in 0..rounds {
            // A then B, then B then A: neither always runs first
            let order = if round % 2 == 0 { [0, 1] } else { [1, 0] };
            for k in order {
                times[k].push(worlds[k].1(100) / 100.0 * 1e3);
            }
        }
        let [a, b] = times.map(common::median);
        println!(
            "{} / {} fluid particles, {threads} threads, {rounds} rounds of 100 steps (ADVANCE \
             {advance}): A ({}) {a:.4} ms/step, B ({}) {b:.4} ms/step, B / A = {:.3}",
            worlds[0].0,
            worlds[1].0,
            args[2],
            args[3],
            b / a
        );
    });
}
