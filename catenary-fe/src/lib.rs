//! Finite-element catenary for the high-fidelity plant, validated against the
//! EN 50318:2002 reference model.
//!
//! # Model
//! Contact and messenger wire are tensioned Euler–Bernoulli beams (2-node Hermite elements:
//! bending EI plus the geometric stiffness of the tension; vertical displacement and rotation
//! per node). Droppers are tension-only springs (slack in compression), with clamp masses;
//! steady arms (mass, spring) hold the contact wire and springs (or fixed supports) the
//! messenger at the interior supports; the wire ends are pinned. The dropper lengths are
//! designed so that the contact wire takes the pre-sag under gravity; the nonlinear static
//! equilibrium (dropper states iterated) is the initial state and the dynamic DOFs are
//! displacements from it. A lumped pantograph (chain of masses, head first) touches the
//! contact wire through a unilateral penalty spring at the moving contact point.
//!
//! # Hosting API (plant participant)
//! ```no_run
//! use catenary_fe::{FeSystem, load_catenary, load_pantograph, en50318_dir};
//! # fn main() -> Result<(), catenary_fe::FeError> {
//! let cat = load_catenary(&en50318_dir().join("catenary.toml"))?;
//! let pan = load_pantograph(&en50318_dir().join("pantograph.toml"))?;
//! let v = 250.0 / 3.6;
//! let mut sys = FeSystem::new(&cat, &pan, 0.0, 1e-3, 1)?; // h = 1 ms, 1 substep
//! for k in 0..1000u64 {
//!     sys.step(k, |t| v * t, 0.0)?;      // t_k = k·h → t_{k+1}, u held
//!     let _f = sys.contact_force();       // N, ≥ 0
//! }
//! let snap = sys.get_state();             // bit-exact checkpoint
//! sys.set_state(&snap)?;
//! # Ok(()) }
//! ```
//! - [`FeSystem::new`]`(&CatenaryParams, &LumpedPantograph, start_position_m, h, substeps)`
//! - [`FeSystem::step`]`(k, position_at: Fn(t) -> s, u)`; time is k·h (+ j·h/substeps).
//! - [`FeSystem::contact_force`], [`FeSystem::pantograph_state`] (`[y.., ẏ..]`),
//!   [`FeSystem::contact_position`], [`FeSystem::get_state`] / [`FeSystem::set_state`],
//!   [`FeSystem::refactorizations`].
//!
//! Validation: [`validation::validation_table`] (markdown via
//! [`validation::ValidationTable::to_markdown`]), [`validation::sensitivity`]. Stiffness map:
//! [`statics::static_stiffness_along`] and [`statics::stiffness_csv`].

pub mod band;
pub mod beam;
pub mod error;
pub mod filter;
pub mod hht;
pub mod model;
pub mod pantograph;
pub mod params;
pub mod receptance;
pub mod solver;
pub mod statics;
pub mod system;
pub mod validation;

pub use error::FeError;
pub use model::CatenaryModel;
pub use params::{en50318_dir, load_catenary, load_pantograph, CatenaryParams, LumpedPantograph};
pub use system::FeSystem;

#[cfg(test)]
#[path = "tests/statics.rs"]
mod tests_statics;

#[cfg(test)]
#[path = "tests/dynamics.rs"]
mod tests_dynamics;
