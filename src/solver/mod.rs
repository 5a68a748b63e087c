//! Solvers: one file per method, named after it, behind one trait ([`Method`]): what the method
//! does for density, for pressure and forces, after the time step is known (DFSPH's solves),
//! and which per-particle fields it carries from step to step. A world holds its method as a
//! [`Methods`] value and dispatches once per phase, never per particle pair.
//!
//! Adding a solver: a new file with a type implementing [`Method`], its name in the
//! `params::Solver` option enum, and one line in the `methods!` list below.

pub mod delta_sph;
pub mod dfsph;
pub mod method;
pub mod wcsph;

pub use method::{Method, Phase, SolverStats, STABILITY};

use crate::kernel::Kernel;
use crate::params::Solver;
use crate::real::Real;

/// Defines [`Methods`] from the list of methods: one variant per solver, each holding that
/// method's state, made from its `params::Solver` value.
macro_rules! methods {
    ($($variant:ident => $module:ident::$ty:ident),* $(,)?) => {
        /// The method of a world with its state, one variant per solver. (One per world, never
        /// moved on a hot path: the variants' sizes differ by a few vectors' headers, which
        /// boxing would trade for an indirection in every phase.)
        #[derive(Clone, Debug)]
        #[allow(clippy::large_enum_variant)]
        pub enum Methods<T: Real> {
            $(
                #[doc = concat!("[`", stringify!($ty), "`]")]
                $variant($module::$ty<T>)
            ),*
        }

        impl<T: Real> Methods<T> {
            /// The method `solver`, with empty state.
            pub fn new(solver: Solver) -> Self {
                match solver {
                    $(Solver::$variant => Self::$variant(Default::default())),*
                }
            }

            /// The method as a trait object (the one dispatch per phase).
            pub fn get<K: Kernel>(&mut self) -> &mut dyn Method<T, K> {
                match self {
                    $(Self::$variant(m) => m),*
                }
            }

            /// Read-only [`Methods::get`].
            pub fn get_ref<K: Kernel>(&self) -> &dyn Method<T, K> {
                match self {
                    $(Self::$variant(m) => m),*
                }
            }
        }
    };
}

methods! {
    Wcsph => wcsph::Wcsph,
    DeltaSph => delta_sph::DeltaSph,
    Dfsph => dfsph::Dfsph,
}
