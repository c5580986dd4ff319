//! One case: attempts of pattern, placement and fracture until one succeeds or the attempts run out.

use crate::config::Config;
use crate::fracture::{FractureError, Fractured, Placement};
use crate::fracture::{fit_share, zone_share};
use crate::pattern::Pattern;
use rand::RngExt;

use super::plan::*;
use crate::seeds::attempt_rng;

/// The outcome of one case.
pub(crate) struct CaseOutcome {
    pub(crate) attempts: u32,
    pub(crate) rejections: Vec<String>,
    pub(crate) result: Option<CaseResult>,
}

/// The attempt that fractured: everything `bonefrac fracture` needs to
/// fracture it again (the bone spec and the config's `[fracture]` aside).
pub(crate) struct CaseResult {
    pub(crate) pattern: Pattern,
    pub(crate) placement: Placement,
    /// The centre as a share of the diaphysis: `placement.v_center = d0 + share · (d1 − d0)`.
    pub(crate) share: f64,
    /// The fracture engine's seed (the roughness field).
    pub(crate) roughness_seed: u64,
    pub(crate) fractured: Fractured,
}

/// Patterns drawn per attempt before the attempt counts as rejected by the rules.
pub(crate) const PATTERN_ATTEMPTS: u32 = 200;

/// The message of a caught panic.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Try patterns until one fractures. A panic in a stage (a bug, never the
/// input's fault) is caught and recorded as that attempt's rejection, so one
/// bad case never stops a run.
pub(crate) fn run_case(
    cfg: &Config,
    pb: &PlanBone,
    engine: &crate::pattern::Engine,
    inputs: &CaseInputs,
) -> CaseOutcome {
    let bone = pb.bone();
    let mut rejections = Vec::new();
    let [d0, d1] = bone.diaphysis;
    for attempt in 0..cfg.dataset.max_attempts {
        let tried = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut rng = attempt_rng(inputs.seed, attempt);
            // A pattern validated and classified back to its type, with a
            // zone and centre drawn from the tables.
            let (pattern, _) = engine
                .sample_valid(&mut rng, PATTERN_ATTEMPTS)
                .map_err(|e| FractureError::Rejected(crate::errors::chain(&e)))?;
            let share = match (&cfg.patterns.zones, pattern.centre) {
                (Some(z), _) => zone_share(
                    z.weights(),
                    bone,
                    &pattern,
                    &cfg.fracture,
                    pb.prepared.long_edge_mm(),
                    &mut rng,
                ),
                // The rule tables drew the zone and the centre within it.
                (None, c) => fit_share(
                    c.unwrap_or(0.5),
                    bone,
                    &pattern,
                    &cfg.fracture,
                    pb.prepared.long_edge_mm(),
                ),
            };
            let v = d0 + share * (d1 - d0);
            let placement = Placement {
                v_center: v,
                phi0: rng.random_range(0.0..std::f64::consts::TAU),
                radius: bone.profile_at(v).radius,
            };
            let roughness_seed: u64 = rng.random();
            pb.prepared
                .fracture(&pattern, &placement, &cfg.fracture, roughness_seed)
                .map(|fractured| CaseResult {
                    pattern,
                    placement,
                    share,
                    roughness_seed,
                    fractured,
                })
        }));
        match tried {
            Ok(Ok(result)) => {
                return CaseOutcome {
                    attempts: attempt + 1,
                    rejections,
                    result: Some(result),
                };
            }
            Ok(Err(e @ FractureError::Rejected(_))) | Ok(Err(e @ FractureError::Invariant(_))) => {
                rejections.push(e.to_string())
            }
            Err(payload) => rejections.push(format!(
                "internal error (panic): {}",
                panic_message(payload.as_ref())
            )),
        }
    }
    CaseOutcome {
        attempts: cfg.dataset.max_attempts,
        rejections,
        result: None,
    }
}
