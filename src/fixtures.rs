//! Test fixtures: simple analytic inputs for tests, benches and examples.
//!
//! Neither is reachable from a config or the command line (a config that
//! names them gets an error saying what replaced them); datasets use the
//! procedural and imported bones of [`crate::bone`] and the rule-table
//! patterns of [`crate::pattern::Engine`].
//!
//! - [`shaft_bone`]: the first-generation swept hollow shaft (elliptical
//!   sections, flared ends), a bone whose size and resolution are set
//!   directly — the benches' 100 k–1 M-triangle bones.
//! - [`sample_transverse`]: the first A3 sampler, one closed irregular line
//!   around the shaft on both layers.

pub use crate::bone::shaft::{ShaftError, ShaftParams, shaft_bone};
pub use crate::pattern::a3::{TransverseParams, sample_transverse};
