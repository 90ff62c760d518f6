//! The model version: a number that changes whenever the physics changes the results (a new
//! term, a changed default, a different rounding order), so a recording can name the model that
//! made it and a replay can tell "the model changed since" from "something is wrong".
//!
//! Every recording of format 2 or 3 stores [`MODEL_VERSION`] in its header (a new recording
//! format or ABI is not a model change: format 3 was made by model version 3, as format 2); `replay --resimulate`
//! of a recording made by another version says so and names the [`MODEL_CHANGES`] between the
//! two ([`changes_between`]) as the likely explanation of a difference. Bump the version and add
//! an entry (the version, the date, what changed and where it is described) in the commit that
//! changes the model's results; a test checks that the table ends at the current version.

/// The current model version (the last entry of [`MODEL_CHANGES`]).
pub const MODEL_VERSION: u32 = 5;

/// One change of the model's results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ModelChange {
    /// The model version that has the change (and every later one).
    pub version: u32,
    /// When the change was made (spec or code), ISO 8601 date.
    pub date: &'static str,
    /// What changed, where it is described.
    pub what: &'static str,
}

/// Every model version, oldest first. Version 0 is reserved for "unknown" (recordings of
/// format 1 do not name their model).
pub const MODEL_CHANGES: &[ModelChange] = &[
    ModelChange {
        version: 1,
        date: "2026-12-12",
        what: "physics core: current-lag servovalve, simplified algebraic-pressure model and stiff reference model at substeps (ehas-model.md; commit 80ca70e)",
    },
    ModelChange {
        version: 2,
        date: "2026-12-12",
        what: "orifice flow_sqrt evaluated as dp*sqrt(q)/q: the same function, results may differ in the last bits (commit d0cee9a)",
    },
    ModelChange {
        version: 3,
        date: "2026-12-15",
        what: "ambient pressure on the rod in the force balance (ehas-model.md section 3), with the pressure floor in both models (FB_CAVITATION) and stick only where friction can hold (commit 26db811)",
    },
    ModelChange {
        version: 4,
        date: "2026-12-17",
        what: "the stiff reference model's flapper-nozzle valve is the full first stage at every integrator step (it ran the reduced form at steps of two valve substeps or more: ros4, RK4 at 20 us and up), with the true middle of the step (tests/ehsv_reference_step.rs); ros4 chooses its steps per tick from its embedded error estimate under [simulation.ros4] (docs/performance.md); RK4 at 10 us is unchanged",
    },
    ModelChange {
        version: 5,
        date: "2026-12-18",
        what: "simplified model: without leakage the piston velocity is the head land's flow_sqrt times fnum/AH, not its flow over AH, and the previous tick's friction is added to the solved pressures term by term, not to the load before the solve (a division, a product and an addition off the tick's dependent chain); results differ in the last bits (src/model/hydraulics/algebraic.rs velocity_without_leakage and pressures_with_friction, docs/performance.md \"Session 11\")",
    },
];

/// The changes a run of model version `from` does not have and one of version `to` has (or
/// the other way round when `to < from`), oldest first. Empty when the versions are equal.
/// An unknown version (0, or one newer than this build knows) gives every entry after the
/// known one.
pub fn changes_between(from: u32, to: u32) -> impl Iterator<Item = &'static ModelChange> {
    let (lo, hi) = if from <= to { (from, to) } else { (to, from) };
    MODEL_CHANGES
        .iter()
        .filter(move |c| c.version > lo && c.version <= hi)
}

/// The entry of `version`, if this build knows it.
pub fn change(version: u32) -> Option<&'static ModelChange> {
    MODEL_CHANGES.iter().find(|c| c.version == version)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_order_and_ends_at_the_current_version() {
        for (i, c) in MODEL_CHANGES.iter().enumerate() {
            assert_eq!(
                c.version,
                i as u32 + 1,
                "versions count from 1 without gaps"
            );
            assert_eq!(c.date.len(), 10, "{}", c.date);
        }
        assert!(MODEL_CHANGES.windows(2).all(|w| w[0].date <= w[1].date));
        assert_eq!(MODEL_CHANGES.last().map(|c| c.version), Some(MODEL_VERSION));
        assert!(MODEL_CHANGES
            .iter()
            .any(|c| c.date == "2026-12-15" && c.what.contains("ambient pressure on the rod")));
    }

    #[test]
    fn changes_between_versions() {
        let v: Vec<u32> = changes_between(1, 3).map(|c| c.version).collect();
        assert_eq!(v, [2, 3]);
        let v: Vec<u32> = changes_between(3, 2).map(|c| c.version).collect();
        assert_eq!(v, [3]);
        assert_eq!(changes_between(3, 3).count(), 0);
        assert_eq!(
            changes_between(0, MODEL_VERSION).count(),
            MODEL_CHANGES.len()
        );
    }
}
