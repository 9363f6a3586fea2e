//! Helpers shared by the engine's validation tests.
#![allow(dead_code)]

use engine::RunSpec;

/// A spec from TOML text (panics on error: test input is ours).
pub fn spec(text: &str) -> RunSpec {
    RunSpec::from_toml_str(text).unwrap_or_else(|e| panic!("bad test spec: {e}\n{text}"))
}

/// Elastic disks in a periodic square box without gravity at packing fraction `eta`.
pub fn periodic_box(n: usize, eta: f64, seed: u64) -> RunSpec {
    let mut s = RunSpec::periodic_box(n, eta, 1.0);
    s.run.seed = seed;
    s
}

/// Liu's closed-form equation of state for the hard-disk fluid (PHYSICS.md §3):
/// Z = (1 + η²/8 + η³/18 − 4η⁴/21)/(1 − η)².
pub fn liu(eta: f64) -> f64 {
    (1.0 + eta.powi(2) / 8.0 + eta.powi(3) / 18.0 - 4.0 * eta.powi(4) / 21.0) / (1.0 - eta).powi(2)
}

/// Henderson's contact value for hard disks, χ₀ = (1 − 7η/16)/(1 − η)².
pub fn henderson_chi(eta: f64) -> f64 {
    (1.0 - 7.0 * eta / 16.0) / (1.0 - eta).powi(2)
}
