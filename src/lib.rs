//! porekit: digital rock physics with Smoothed Particle Hydrodynamics.
//!
//! Stages (each a subcommand, chained by Makefiles through HDF5 files):
//! `mesh` (image or packing -> particle scene), `flow` (single-phase permeability),
//! `relperm` (two-phase drainage and imbibition).
//!
//! Layout: numerics (`kernel`, `neighbors`, `particles`, `geometry`, `seeding`, `physics`,
//! `solvers`, `analysis`) never open files; `io` is the only user of the image, HDF5 and VTK
//! crates; `pipeline` glues io and numerics; `cli` parses arguments into parameter structs.

// Numerical kernels index several arrays by the same particle or axis index, and physics
// terms take the fields they read as separate arguments: both are clearer as written.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod analysis;
pub mod cli;
pub mod geometry;
pub mod io;
pub mod kernel;
pub mod log;
pub mod math;
pub mod neighbors;
pub mod particles;
pub mod physics;
pub mod pipeline;
pub mod random;
pub mod scene;
pub mod seeding;
pub mod solvers;
pub mod units;
pub mod volume;
