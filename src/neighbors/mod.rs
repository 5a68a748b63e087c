//! How neighbours are found: the cell grid ([`CellGrid`]), the fixed-radius query over it
//! ([`for_each_neighbor`]) and neighbour lists recorded by one pass for the next
//! ([`NeighborLists`]). No other module knows how neighbours are found.

mod grid;
mod lists;
mod query;

pub use grid::CellGrid;
pub use lists::{NeighborLists, OVERFLOW};
pub use query::{for_each_neighbor, for_each_neighbor_any};
