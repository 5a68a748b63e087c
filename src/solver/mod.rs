//! Solvers: one file per method, named after it.

pub mod dfsph;
pub mod wcsph;

/// The pressure solver of a world, chosen once at construction and dispatched once per step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Solver {
    /// The seed's weakly-compressible SPH: summation density, Tait equation of state.
    #[default]
    Wcsph,
    /// Weakly-compressible SPH with the continuity equation and density diffusion (delta-SPH,
    /// Molteni & Colagrossi 2009; Antuono et al. 2010): smooth pressure fields, full density
    /// at free surfaces.
    DeltaSph,
    /// Divergence-free SPH (Bender & Koschier 2015), implicit and incompressible: density
    /// error below a tolerance at time steps bounded by the flow speed, not the sound speed.
    Dfsph,
}

impl Solver {
    /// All solvers.
    pub const ALL: [Self; 3] = [Self::Wcsph, Self::DeltaSph, Self::Dfsph];

    /// "wcsph", "delta_sph" or "dfsph".
    pub fn name(self) -> &'static str {
        match self {
            Self::Wcsph => "wcsph",
            Self::DeltaSph => "delta_sph",
            Self::Dfsph => "dfsph",
        }
    }

    /// The solver called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether density is a state variable advanced by the continuity equation (rather than
    /// summed from positions).
    pub fn evolves_density(self) -> bool {
        self == Self::DeltaSph
    }

    /// Whether the solver has sound waves (a numerical sound speed bounds its time step).
    pub fn compressible(self) -> bool {
        self != Self::Dfsph
    }
}
