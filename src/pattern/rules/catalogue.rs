//! What the tables may name: the sampling parameters each sampler reads
//! ([`PARAMETERS`], [`required_params`]) and the measures a validation rule
//! can limit ([`MEASURES`]), each with its unit.

use crate::pattern::AoType;

/// Every sampling parameter the samplers read, with its unit and meaning.
pub const PARAMETERS: &[(&str, &str, &str)] = &[
    ("points", "count", "points per turn of a line"),
    ("waviness_r", "R", "sd of the low harmonics (2-5) of a line"),
    (
        "irregularity_r",
        "R",
        "sd of the high harmonics (6-11) of a line",
    ),
    (
        "bevel_r",
        "R",
        "axial offset of the inner line from the outer one",
    ),
    (
        "inner_radius_ratio",
        "ratio",
        "canal radius over outer radius: inner amplitude scale",
    ),
    (
        "radius_mm",
        "mm",
        "typical generalized radius R of the bone",
    ),
    (
        "angle_deg",
        "deg",
        "angle of the main line's plane to the transverse plane",
    ),
    (
        "helix_angle_deg",
        "deg",
        "angle of a spiral line to the transverse plane",
    ),
    (
        "axial_segment_turns",
        "turns",
        "width around the shaft of the spiral's axial segment",
    ),
    (
        "p_right_handed",
        "probability",
        "share of spirals rising with x",
    ),
    (
        "wedge_width_turns",
        "turns",
        "width of the wedge around the shaft",
    ),
    (
        "wedge_height_r",
        "R",
        "axial height of the wedge at its middle",
    ),
    (
        "wedge_upper_share",
        "ratio",
        "share of the wedge height on the distal side of the main line",
    ),
    (
        "p_spiral_wedge",
        "probability",
        "share of B2 wedges on a spiral (torsion) line",
    ),
    ("wedge_fragments", "count", "pieces of a fragmentary wedge"),
    (
        "segment_length_r",
        "R",
        "axial length of the intermediate segment",
    ),
    (
        "intermediate_fragments",
        "count",
        "pieces of a fragmentary segment",
    ),
    (
        "split_width_turns",
        "turns",
        "width around the shaft of a line splitting a wedge or segment",
    ),
];

/// The parameters a type's sampler needs.
pub fn required_params(ao: AoType) -> &'static [&'static str] {
    const COMMON: [&str; 6] = [
        "points",
        "waviness_r",
        "irregularity_r",
        "bevel_r",
        "inner_radius_ratio",
        "radius_mm",
    ];
    macro_rules! with_common {
        ($($p:literal),*) => { &[COMMON[0], COMMON[1], COMMON[2], COMMON[3], COMMON[4], COMMON[5], $($p),*] };
    }
    match ao {
        AoType::A1 => with_common!("helix_angle_deg", "axial_segment_turns", "p_right_handed"),
        AoType::A2 | AoType::A3 => with_common!("angle_deg"),
        AoType::B2 => with_common!(
            "angle_deg",
            "helix_angle_deg",
            "axial_segment_turns",
            "p_right_handed",
            "wedge_width_turns",
            "wedge_height_r",
            "wedge_upper_share",
            "p_spiral_wedge"
        ),
        AoType::B3 => with_common!(
            "angle_deg",
            "wedge_width_turns",
            "wedge_height_r",
            "wedge_upper_share",
            "wedge_fragments",
            "split_width_turns"
        ),
        AoType::C2 => with_common!("angle_deg", "segment_length_r"),
        AoType::C3 => with_common!(
            "angle_deg",
            "segment_length_r",
            "intermediate_fragments",
            "split_width_turns"
        ),
    }
}

/// Every measure a validation rule can limit, with its unit and meaning.
/// Measures marked "each" are checked for every line or fragment.
pub const MEASURES: &[(&str, &str, &str)] = &[
    ("fragments", "count", "number of fragments (regions)"),
    ("edges", "count", "number of fracture lines (graph edges)"),
    (
        "complete_lines",
        "count",
        "fewest lines met going along the shaft anywhere around it",
    ),
    (
        "line_length_r",
        "R",
        "length of each line on the outer layer",
    ),
    (
        "line_length_mm",
        "mm",
        "length of each line on the outer layer at the bone's radius_mm",
    ),
    (
        "total_line_length_r",
        "R",
        "sum of the line lengths on the outer layer",
    ),
    (
        "fragment_area_r2",
        "R^2",
        "outer area of each non-main fragment",
    ),
    (
        "fragment_centroid_r",
        "R",
        "|axial position| of each non-main fragment's centroid",
    ),
    (
        "axial_extent_r",
        "R",
        "axial extent of the pattern over both layers",
    ),
    (
        "contact_share",
        "ratio",
        "share of the circumference where the main fragments touch",
    ),
    (
        "bevel_r",
        "R",
        "largest mean axial offset between a line's inner and outer drawing",
    ),
    (
        "line_angle_deg",
        "deg",
        "angle of the main line's best-fit plane to the transverse plane",
    ),
    (
        "spiral_rise_r",
        "R",
        "net axial rise of the main line's steep (axial) segments (up and down cancel)",
    ),
    (
        "min_gap_r",
        "R",
        "smallest axial gap between two lines away from their shared nodes",
    ),
];
