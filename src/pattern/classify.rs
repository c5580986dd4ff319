//! The classifier: names the AO/OTA type and zone from a pattern's geometry
//! alone (never from its recorded type or roles).
//!
//! * no non-main fragment: type A; a main line whose steep (axial) segments
//!   rise on balance — counted with their sign, so the rising and falling
//!   flanks of a steep ellipse or a step cancel — by more than 1 R and at
//!   least half the pattern's extent is a spiral (A1): a helix whose axial
//!   closing segment gives back its pitch ([`Measures::spiral_rise_r`]);
//!   otherwise the first-harmonic angle of the line decides A2 (≥ 30°) or
//!   A3 (< 30°);
//! * non-main fragments and the main fragments still share a line: type B,
//!   B2 with one wedge, B3 with more;
//! * the main fragments share no line: type C, C2 with one intermediate
//!   segment between two complete lines, C3 otherwise.

use super::validate::Measures;
use super::{AoType, Pattern, Zone};

/// Angle between A2 and A3, degrees (AO/OTA 2018).
pub(crate) const OBLIQUE_DEG: f64 = 30.0;
/// Share of the pattern's axial extent that the steep segments' net (signed)
/// rise must reach for a spiral.
pub(crate) const SPIRAL_SHARE: f64 = 0.5;
/// Share of the circumference a simple line must cover (AO/OTA 2018: ≥ 90 %).
pub(crate) const SIMPLE_CONTACT: f64 = 0.9;

/// What a pattern's geometry is.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Classification {
    /// The type, or `None` when the geometry fits none.
    pub ao_type: Option<AoType>,
    /// The zone, from the pattern's centre position (when recorded).
    pub zone: Option<Zone>,
    /// Why (the deciding facts), for people.
    pub reason: String,
}

impl Classification {
    /// The full code for a bone, e.g. `32A3(b)`.
    pub fn code(&self, bone: crate::vocab::BoneKind) -> Option<String> {
        self.ao_type.map(|t| super::full_code(bone, t, self.zone))
    }
}

/// Classify a pattern from its measured geometry.
pub fn classify(p: &Pattern, m: &Measures) -> Classification {
    let zone = p.centre.and_then(Zone::of_position);
    let done = |t: Option<AoType>, reason: String| Classification {
        ao_type: t,
        zone,
        reason,
    };
    if m.complete_lines == 0 {
        return done(
            None,
            "no line separates the proximal from the distal end all around the shaft".into(),
        );
    }
    let extra = m.fragments.saturating_sub(2);
    let touching = m.contact_share > 1e-6;
    if extra == 0 {
        if m.contact_share < SIMPLE_CONTACT {
            return done(
                None,
                format!(
                    "two fragments, but the line covers {:.0} % < 90 % of the circumference",
                    m.contact_share * 100.0
                ),
            );
        }
        if m.spiral_rise_r >= SPIRAL_SHARE * m.axial_extent_r && m.spiral_rise_r > 1.0 {
            return done(
                Some(AoType::A1),
                format!(
                    "simple; the axial segment rises (net) {:.2} R of the {:.2} R extent: spiral",
                    m.spiral_rise_r, m.axial_extent_r
                ),
            );
        }
        let a = m.line_angle_deg;
        if !a.is_finite() {
            return done(None, "simple, but the line angle cannot be measured".into());
        }
        return if a >= OBLIQUE_DEG {
            done(
                Some(AoType::A2),
                format!("simple; line at {a:.1}° ≥ 30°: oblique"),
            )
        } else {
            done(
                Some(AoType::A3),
                format!("simple; line at {a:.1}° < 30°: transverse"),
            )
        };
    }
    if touching {
        return if extra == 1 {
            done(
                Some(AoType::B2),
                format!(
                    "one wedge; main fragments touch over {:.0} % of the circumference",
                    m.contact_share * 100.0
                ),
            )
        } else {
            done(
                Some(AoType::B3),
                format!(
                    "{extra} wedge fragments; main fragments touch over {:.0} %",
                    m.contact_share * 100.0
                ),
            )
        };
    }
    if extra == 1 && m.complete_lines >= 2 {
        done(
            Some(AoType::C2),
            "main fragments do not touch; one intermediate segment between two complete lines"
                .into(),
        )
    } else {
        done(
            Some(AoType::C3),
            format!("main fragments do not touch; {extra} intermediate fragments"),
        )
    }
}
