//! Bitwise regression digests of whole runs, for every solver x kernel x precision x wall
//! model and for the options that change what a step does (adaptive dt, shifting, periodic
//! axes, moving walls, neighbour lists, free slip, the seed's viscosity, no clamp, a ramp).
//!
//! Why hard-coded values: these digests were recorded from the code before the core was
//! restructured (issue "One core that reads as the algorithm"), whose contract is that results
//! do not change by a single bit, and re-recorded once since, in the commit that made the
//! lattice-normalised particle mass the default (an intended change of every result); the two
//! delta_sph runs with a body force changed once more when delta-SPH's hydrostatic correction
//! stopped counting the driving body force as gravity; every delta_sph run changed when its
//! density update became symplectic (the rate summed with the new velocities) and its default
//! diffusion 0.1; the delta_sph runs with Adami walls changed when the density diffusion began
//! to run over fluid-wall pairs (walls whose density mirrors the fluid's); the dfsph runs with
//! the quintic spline (the seed-mass one included, which until then still equalled the
//! pre-restructuring digest) changed when DFSPH's density solve began to stop on the mean
//! compression instead of its excess over rho0 (1 + tol) or a stall; every run changed when the
//! density and force passes began to evaluate each fluid pair once (half shells in strips of
//! cell rows, issue "Each pair once"), which sums the same terms in another fixed order, and
//! the runs with wall forces once more when the fluid-wall terms began to come from the same
//! pair function (added per pair instead of summed per kind and scaled), and the dfsph runs
//! when DFSPH's pair lists and solve products went to half shells too, and once more when
//! DFSPH's walls began to extrapolate the fluid's stiffness with a hydrostatic offset instead of
//! mirroring each particle's own (a resting tank now settles), and the wcsph runs with Adami walls
//! when their pairs began to carry the acoustic contact pressure (particles.rs, WallImpedance:
//! a tank at rest no longer gains energy), and the dfsph runs when its Jacobi iterations were
//! relaxed (omega = 1/2) towards rho0 instead of rho0 (1 + tol), and wcsph/periodic-shifting
//! when the impedance stopped acting where the walls' gradient sum cancels (a particle with
//! walls on both sides in reach: its normal was round-off), and wcsph/neighbor-lists when the
//! lists became Verlet lists with a skin, built with the grid and reused until a particle has
//! moved half the skin (the same pairs summed in the build's order), and every other run when
//! those lists became the default (wcsph/cells keeps the cells, and its digests are the
//! earlier default's), and again when the walls' grid took cells of the lists' reach too (the
//! walls sorted into wider cells: their sums in another order; each fluid particle's listed
//! wall neighbours give the bits the walls' grid gives, checked by running both), and 7 of them
//! when the lists' reach gained 1e-5 of the support for rounding and a short periodic axis
//! began to cut the skin (cells of a slightly different width sort some particles otherwise),
//! and the three f64 adaptive runs (which end on `step_until`) when an adaptive step began to
//! reach a stretch's end in equal steps instead of full steps and a remainder (timestep::split;
//! their f32 twins took the same steps either way), and the delta_sph runs and the seed's
//! viscous form when the force pass's diffusion and seed-form terms began to share the pair's
//! one division, 1 / (r (r^2 + 0.01 h^2) rho_i rho_j), instead of dividing by r, by
//! r^2 + 0.01 h^2 and by each density apart (round-off: after 0.5 s of SPlisHSPlasH's dam
//! break at 2,500 particles the positions moved by at most 3e-12 dx with delta-SPH and
//! 1.6e-11 dx with the seed's form).
//! They are not a statement that the results are right (the
//! physics tests do that); they hold the restructuring, and any later change that is meant to
//! be bitwise neutral, to "no change". A change of results that is intended updates the table
//! in the same commit, and says so.
//!
//! Each digest is FNV-1a (64 bit) over the bit patterns of the fluid's positions, velocities,
//! densities and pressures and the walls' densities and pressures, in insertion order, after
//! the run, plus the step count and the time (a run that fails hashes its error too).

use sloshy::sampling::{box_walls, lattice};
use sloshy::{
    Choice, CubicSpline, Kernel, KernelKind, Params, ParticleMass, QuinticSpline, Real, Solver,
    SoundSpeedRule, TimeStep, WallModel, WallSlip, WendlandC2, World,
};

/// FNV-1a over 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn floats(&mut self, xs: impl IntoIterator<Item = f64>) {
        for x in xs {
            self.word(x.to_bits());
        }
    }
}

/// A scene: fluid block, walls (some moving), parameters.
#[derive(Clone)]
struct Scene {
    params: Params,
    steps: u64,
    /// Advance by `step_until(steps * dt)` instead of `steps` single steps.
    until: bool,
    fluid_lo: [f64; 2],
    fluid_size: [f64; 2],
    fluid_velocity: [f64; 2],
    tank: [f64; 2],
    moving_lid: bool,
}

/// A small dam break: a 2.5 x 2.5 block (dx = 0.25, 100 particles) in a 6 x 4 tank, h = 1.3 dx,
/// c0 = 20, dt = 2.5e-4 (Courant number 0.15 at rest).
fn base(solver: Solver, kernel: KernelKind, wall_model: WallModel) -> Scene {
    Scene {
        params: Params {
            h: 0.325,
            spacing: Some(0.25),
            sound_speed: Some(20.0),
            dt: 2.5e-4,
            viscosity: 0.01,
            domain: Some(([0.0, 0.0], [6.0, 4.0])),
            solver,
            kernel,
            wall_model,
            ..Params::default()
        },
        steps: 300,
        until: false,
        fluid_lo: [0.75, 0.75],
        fluid_size: [2.5, 2.5],
        fluid_velocity: [0.0, 0.0],
        tank: [6.0, 4.0],
        moving_lid: false,
    }
}

fn run<T: Real, K: Kernel>(s: &Scene) -> u64 {
    let dx = s.params.resolved_spacing();
    let layers = (s.params.kernel.support() * s.params.h / dx).ceil() as usize;
    let mut w = World::<T, K>::new(s.params.clone()).expect("parameters");
    let walls = box_walls([0.0, 0.0], s.tank, dx, layers).expect("walls");
    if s.moving_lid {
        // the top layer slides at 1 m/s (a lid in place) and the floor's first row moves
        let (lid, rest): (Vec<[f64; 2]>, Vec<[f64; 2]>) =
            walls.iter().partition(|p| p[1] > s.tank[1] - dx);
        w.add_boundary(&rest).expect("walls");
        w.add_wall(&lid, [1.0, 0.0], false).expect("lid");
        w.add_wall(&[[s.tank[0] * 0.5, dx * 0.5 - 2.0 * dx]], [0.1, 0.0], true)
            .expect("mover");
    } else {
        w.add_boundary(&walls).expect("walls");
    }
    let pts = lattice(s.fluid_lo, s.fluid_size, dx).expect("fluid");
    let vel = vec![s.fluid_velocity; pts.len()];
    w.add_fluid(&pts, Some(&vel)).expect("fluid");
    let outcome = if s.until {
        w.step_until(s.steps as f64 * s.params.dt).map(|_| ())
    } else {
        w.step_n(s.steps)
    };
    let mut h = Fnv::new();
    if let Err(e) = outcome {
        for b in e.to_string().bytes() {
            h.word(b as u64);
        }
    }
    h.floats(w.positions().into_iter().flatten());
    h.floats(w.velocities().into_iter().flatten());
    h.floats(w.densities());
    h.floats(w.pressures());
    h.floats(w.boundary_densities());
    h.floats(w.boundary_pressures());
    h.word(w.steps());
    h.floats([w.time()]);
    h.0
}

fn run_any(s: &Scene, precision: &str) -> u64 {
    match (precision, s.params.kernel) {
        ("f64", KernelKind::CubicSpline) => run::<f64, CubicSpline>(s),
        ("f64", KernelKind::WendlandC2) => run::<f64, WendlandC2>(s),
        ("f64", KernelKind::QuinticSpline) => run::<f64, QuinticSpline>(s),
        ("f32", KernelKind::CubicSpline) => run::<f32, CubicSpline>(s),
        ("f32", KernelKind::WendlandC2) => run::<f32, WendlandC2>(s),
        ("f32", KernelKind::QuinticSpline) => run::<f32, QuinticSpline>(s),
        _ => unreachable!(),
    }
}

const KERNELS: [KernelKind; 3] = [
    KernelKind::CubicSpline,
    KernelKind::WendlandC2,
    KernelKind::QuinticSpline,
];
const WALLS: [WallModel; 2] = [WallModel::Summation, WallModel::Adami];

/// Every named scene: the full solver x kernel x precision x wall model product, then options.
fn scenes() -> Vec<(String, String, Scene)> {
    let mut out = Vec::new();
    for &solver in Solver::ALL {
        for kernel in KERNELS {
            for wall in WALLS {
                for precision in ["f64", "f32"] {
                    let name = format!(
                        "{}/{}/{}",
                        solver.name(),
                        kernel.name(),
                        match wall {
                            WallModel::Summation => "summation",
                            WallModel::Adami => "adami",
                        }
                    );
                    out.push((name, precision.to_string(), base(solver, kernel, wall)));
                }
            }
        }
    }
    let cubic = KernelKind::CubicSpline;
    let mut options: Vec<(&str, Scene)> = Vec::new();
    for &solver in Solver::ALL {
        let mut s = base(solver, cubic, WallModel::Adami);
        s.params.time_step = TimeStep::Adaptive;
        s.params.dt = 2e-3;
        s.until = true;
        s.steps = 100;
        options.push((
            match solver {
                Solver::Wcsph => "wcsph/adaptive",
                Solver::DeltaSph => "delta_sph/adaptive",
                Solver::Dfsph => "dfsph/adaptive",
            },
            s,
        ));
    }
    for solver in [Solver::Wcsph, Solver::DeltaSph] {
        // a periodic channel driven by a body force, walls above and below, shifting on
        let mut s = base(solver, cubic, WallModel::Adami);
        s.params.gravity = [0.0, 0.0];
        s.params.body_force = [2.0, 0.0];
        s.params.ramp_time = 0.02;
        s.params.periodic = [true, false];
        s.params.particle_shifting = 0.5;
        s.params.domain = Some(([0.0, -1.0], [6.0, 5.0]));
        s.fluid_lo = [0.0, 0.25];
        s.fluid_size = [6.0, 3.5];
        s.tank = [6.0, 4.0];
        s.fluid_velocity = [0.3, 0.0];
        options.push((
            match solver {
                Solver::Wcsph => "wcsph/periodic-shifting",
                _ => "delta_sph/periodic-shifting",
            },
            s,
        ));
    }
    let mut s = base(Solver::Wcsph, cubic, WallModel::Summation);
    s.moving_lid = true;
    s.params.viscosity_form = sloshy::ViscosityForm::Seed;
    options.push(("wcsph/moving-walls-seed-viscosity", s));
    let mut s = base(Solver::Wcsph, cubic, WallModel::Adami);
    s.moving_lid = true;
    s.params.wall_slip = WallSlip::FreeSlip;
    s.params.clamp_pressure = false;
    s.params.background_pressure = 50.0;
    options.push(("wcsph/free-slip-unclamped-background", s));
    let mut s = base(Solver::Dfsph, cubic, WallModel::Adami);
    s.moving_lid = true;
    options.push(("dfsph/moving-walls", s));
    let mut s = base(Solver::DeltaSph, cubic, WallModel::Summation);
    s.moving_lid = true;
    s.params.viscosity = 0.0;
    options.push(("delta_sph/moving-walls-inviscid", s));
    // the seed's mass reproduces the results from before the lattice-normalised default
    for (name, solver, kernel, wall) in [
        (
            "seed-mass/wcsph/cubic_spline/summation",
            Solver::Wcsph,
            cubic,
            WallModel::Summation,
        ),
        (
            "seed-mass/dfsph/quintic_spline/summation",
            Solver::Dfsph,
            KernelKind::QuinticSpline,
            WallModel::Summation,
        ),
    ] {
        let mut s = base(solver, kernel, wall);
        s.params.particle_mass = ParticleMass::Seed;
        options.push((name, s));
    }
    let mut s = base(Solver::Wcsph, cubic, WallModel::Summation);
    s.params.neighbor_lists = false;
    options.push(("wcsph/cells", s));
    let mut s = base(Solver::Wcsph, cubic, WallModel::Summation);
    s.params.sound_speed = None;
    s.params.sound_speed_rule = SoundSpeedRule::Seed;
    s.params.dt = 5e-5;
    s.params.h = 0.25;
    s.params.spacing = None;
    options.push(("wcsph/seed-sound-speed", s));
    let mut s = base(Solver::Wcsph, cubic, WallModel::Summation);
    s.params.dt = 0.02; // far above the limit: the run must fail the same way
    options.push(("wcsph/divergence", s));
    for (name, s) in options {
        for precision in ["f64", "f32"] {
            out.push((name.to_string(), precision.to_string(), s.clone()));
        }
    }
    out
}

/// (scene, precision, digest), recorded before the restructuring.
const EXPECTED: &[(&str, &str, u64)] = &[
    ("wcsph/cubic_spline/summation", "f64", 0xfc926fa218d380f4),
    ("wcsph/cubic_spline/summation", "f32", 0x8b33404aa0b9c762),
    ("wcsph/cubic_spline/adami", "f64", 0x9adeb2c69c76665e),
    ("wcsph/cubic_spline/adami", "f32", 0x3b18c5b1987b0806),
    ("wcsph/wendland_c2/summation", "f64", 0x1a0d7cb6ed6fac09),
    ("wcsph/wendland_c2/summation", "f32", 0xfd375b5ff0337511),
    ("wcsph/wendland_c2/adami", "f64", 0x78a345101706b086),
    ("wcsph/wendland_c2/adami", "f32", 0x2220b3fc8d5d0425),
    ("wcsph/quintic_spline/summation", "f64", 0xd345a2ae363a4578),
    ("wcsph/quintic_spline/summation", "f32", 0x7c1a1157e6a3e898),
    ("wcsph/quintic_spline/adami", "f64", 0x1a63f8b8873c2b40),
    ("wcsph/quintic_spline/adami", "f32", 0x870d649c680e01ff),
    (
        "delta_sph/cubic_spline/summation",
        "f64",
        0x8759e4ad9191a02e,
    ),
    (
        "delta_sph/cubic_spline/summation",
        "f32",
        0xe0a7978c59a24bbc,
    ),
    ("delta_sph/cubic_spline/adami", "f64", 0x7d48e8fd9df44169),
    ("delta_sph/cubic_spline/adami", "f32", 0x84752cc938fc7157),
    ("delta_sph/wendland_c2/summation", "f64", 0x41822611441f36d5),
    ("delta_sph/wendland_c2/summation", "f32", 0x4fc94244a77ac880),
    ("delta_sph/wendland_c2/adami", "f64", 0xeea289fdd17320eb),
    ("delta_sph/wendland_c2/adami", "f32", 0x38526de551451a8e),
    (
        "delta_sph/quintic_spline/summation",
        "f64",
        0x78506858a823f508,
    ),
    (
        "delta_sph/quintic_spline/summation",
        "f32",
        0xd4c4cb595daf6261,
    ),
    ("delta_sph/quintic_spline/adami", "f64", 0xc5ce772cffa6d776),
    ("delta_sph/quintic_spline/adami", "f32", 0x7f6a4fb8c523f1cd),
    ("dfsph/cubic_spline/summation", "f64", 0x326f5f777df1f9e7),
    ("dfsph/cubic_spline/summation", "f32", 0x7d1f055d4fb175f4),
    ("dfsph/cubic_spline/adami", "f64", 0x39b35bf699cb5381),
    ("dfsph/cubic_spline/adami", "f32", 0x4abd63e7097f99bf),
    ("dfsph/wendland_c2/summation", "f64", 0x8b5d1e206360689f),
    ("dfsph/wendland_c2/summation", "f32", 0x5040d1fc42625b9b),
    ("dfsph/wendland_c2/adami", "f64", 0x5a16ce8cf91d876e),
    ("dfsph/wendland_c2/adami", "f32", 0xc30fb13d42cf6854),
    ("dfsph/quintic_spline/summation", "f64", 0xf5417c985311865a),
    ("dfsph/quintic_spline/summation", "f32", 0x249c8078193283ec),
    ("dfsph/quintic_spline/adami", "f64", 0xa4b57555693a1bf2),
    ("dfsph/quintic_spline/adami", "f32", 0x7e71015e31e56c74),
    ("wcsph/adaptive", "f64", 0xa4ef96f620cde279),
    ("wcsph/adaptive", "f32", 0x7cb4aa8dbe11912a),
    ("delta_sph/adaptive", "f64", 0x21846974f72104ce),
    ("delta_sph/adaptive", "f32", 0x663160332958dd70),
    ("dfsph/adaptive", "f64", 0x2e6a4d4e2ad4b84c),
    ("dfsph/adaptive", "f32", 0xff5b380ea53db497),
    ("wcsph/periodic-shifting", "f64", 0x4eaf62e676e8e9c3),
    ("wcsph/periodic-shifting", "f32", 0xc5aed03641ef1623),
    ("delta_sph/periodic-shifting", "f64", 0x970b6407528e16e0),
    ("delta_sph/periodic-shifting", "f32", 0x1cb4b6b3b922ecb1),
    (
        "wcsph/moving-walls-seed-viscosity",
        "f64",
        0xe0a18e28f09538a2,
    ),
    (
        "wcsph/moving-walls-seed-viscosity",
        "f32",
        0x1c09b6c512d64a96,
    ),
    (
        "wcsph/free-slip-unclamped-background",
        "f64",
        0xc4bc5e4b5160e8ae,
    ),
    (
        "wcsph/free-slip-unclamped-background",
        "f32",
        0x11b3e78037214399,
    ),
    ("dfsph/moving-walls", "f64", 0x414f53a9e7a3a659),
    ("dfsph/moving-walls", "f32", 0x4f846e322e7e77b3),
    ("delta_sph/moving-walls-inviscid", "f64", 0x83133ddceeecb368),
    ("delta_sph/moving-walls-inviscid", "f32", 0xba923569b5f750f9),
    (
        "seed-mass/wcsph/cubic_spline/summation",
        "f64",
        0x6c08c6001f2e2505,
    ),
    (
        "seed-mass/wcsph/cubic_spline/summation",
        "f32",
        0xc2778b7f4082957e,
    ),
    (
        "seed-mass/dfsph/quintic_spline/summation",
        "f64",
        0xea5380d703e84756,
    ),
    (
        "seed-mass/dfsph/quintic_spline/summation",
        "f32",
        0xe09b74811c9ad1e9,
    ),
    ("wcsph/cells", "f64", 0x8a17db4c1ad7b144),
    ("wcsph/cells", "f32", 0x7ca8ba85aa590d33),
    ("wcsph/seed-sound-speed", "f64", 0x43c86214d0f4376e),
    ("wcsph/seed-sound-speed", "f32", 0x11f38c52085d251d),
    ("wcsph/divergence", "f64", 0x8d70c521fa1ecbed),
    ("wcsph/divergence", "f32", 0xf98cc3fba3a513cb),
];

#[test]
fn runs_are_bitwise_unchanged() {
    let mut got = Vec::new();
    let mut bad = Vec::new();
    for (name, precision, scene) in scenes() {
        let d = run_any(&scene, &precision);
        match EXPECTED
            .iter()
            .find(|(n, p, _)| *n == name && *p == precision)
        {
            Some(&(_, _, want)) if want == d => {}
            Some(&(_, _, want)) => {
                bad.push(format!("{name} {precision}: {d:#018x}, was {want:#018x}"))
            }
            None => bad.push(format!("{name} {precision}: {d:#018x}, not recorded")),
        }
        got.push(format!("    (\"{name}\", \"{precision}\", {d:#018x}),"));
    }
    assert!(
        bad.is_empty(),
        "{} of {} digests differ:\n{}\nall digests now:\n{}",
        bad.len(),
        got.len(),
        bad.join("\n"),
        got.join("\n")
    );
    assert_eq!(got.len(), EXPECTED.len(), "every recorded scene still runs");
}
