//! Warnings for a run that left the regime the model describes (issue 7): the numbers are
//! still what the engine computed, but a reader comparing them with the paper or with
//! kinetic theory must know. Checked once, when the results are assembled.
//!
//! - Collapse: the remedy (PHYSICS.md §5) made more than [`REMEDY_FRACTION`] of the pair
//!   collisions elastic, so clusters were collapsing and inside them the dynamics is the
//!   remedy's rather than that of inelastic hard disks.
//! - Solid: a packing fraction above [`MELTING_PACKING`], where hard disks are no longer a
//!   fluid (liquid–hexatic coexistence at η ≈ 0.700–0.716, Bernard & Krauth, PRL 107,
//!   155704 (2011)): the whole periodic box, or the densest layer of the profiles.

use crate::results::{Profiles, Results};
use crate::sim::Counters;
use crate::spec::RunSpec;

/// Fraction of pair collisions made elastic by the remedy above which a run is flagged.
pub const REMEDY_FRACTION: f64 = 1e-3;

/// Packing fraction above which hard disks are not a fluid.
pub const MELTING_PACKING: f64 = 0.70;

/// The warnings for `results` of a run of `spec` (empty in the paper's regime).
pub fn warnings(spec: &RunSpec, results: &Results) -> Vec<String> {
    [
        collapse(&results.run.counts),
        solid_box(spec),
        results.profiles.as_ref().and_then(solid_layer),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// The remedy made more than [`REMEDY_FRACTION`] of the pair collisions elastic.
pub fn collapse(c: &Counters) -> Option<String> {
    let fired = c.remedy_tc + c.remedy_velocity;
    (c.collisions > 0 && fired as f64 > REMEDY_FRACTION * c.collisions as f64).then(|| {
        format!(
            "inelastic collapse: the collapse remedy made {:.2}% of pair collisions elastic \
             ({fired} of {}); inside collapsing clusters the dynamics is the remedy's, not that \
             of inelastic hard disks (compare with a smaller t_c or v_c)",
            100.0 * fired as f64 / c.collisions as f64,
            c.collisions
        )
    })
}

/// A periodic box packed above hard-disk melting.
pub fn solid_box(spec: &RunSpec) -> Option<String> {
    let s = &spec.system;
    let eta = s.n_total as f64 * std::f64::consts::FRAC_PI_4 * s.diameter * s.diameter
        / (s.width * s.height?);
    (eta > MELTING_PACKING).then(|| {
        format!(
            "solid: packing fraction {eta:.3} is above hard-disk melting (η ≈ 0.70–0.72): \
             a hexatic or crystal, not the fluid that kinetic theory describes"
        )
    })
}

/// A layer of the profiles packed above hard-disk melting.
pub fn solid_layer(p: &Profiles) -> Option<String> {
    let (z, eta) = p
        .rows
        .iter()
        .filter_map(|r| Some((r.z, r.packing?)))
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    (eta > MELTING_PACKING).then(|| {
        format!(
            "solid layer: the packing fraction reaches {eta:.3} at z = {z:.2}, above hard-disk \
             melting (η ≈ 0.70–0.72): a crystal or hexatic layer, not a fluid"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_periodic_box_and_busy_remedy_are_flagged() {
        let spec = RunSpec::from_toml_str(
            "[system]\nn_total = 100\nn_b = 0\ngravity = 0.0\nwidth = 10.0\nheight = 10.0\n",
        )
        .unwrap();
        let mut r = crate::Run::new(&spec).unwrap().results();
        assert_eq!(warnings(&spec, &r).len(), 1, "η = 0.785 is a solid");
        r.run.counts.collisions = 1000;
        r.run.counts.remedy_tc = 1;
        assert_eq!(warnings(&spec, &r).len(), 1, "0.1% is not flagged");
        r.run.counts.remedy_tc = 2;
        assert_eq!(warnings(&spec, &r).len(), 2);
    }
}
