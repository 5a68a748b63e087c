//! How neighbours are found: the cell grid ([`CellGrid`]), the fixed-radius query over it
//! ([`for_each_neighbor`]), Verlet neighbour lists with a skin, built with the grid and read
//! by every fluid pass until the next build ([`NeighborLists`]), and the half-shell passes
//! over strips of cell rows ([`for_each_strip`]). No other module knows how neighbours are
//! found.

mod grid;
mod lists;
mod query;
mod strips;

pub use grid::{CellGrid, Strip, STRIP_LEN};
pub use lists::NeighborLists;
pub use query::{for_each_neighbor, for_each_neighbor_any, for_each_upper_neighbor};
pub use strips::{
    for_each_strip, for_each_strip_point, Add, Colour, Rows, Slab, Sum, Window, SERIAL_LEN,
};
