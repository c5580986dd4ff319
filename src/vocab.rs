//! The shared vocabulary of every stage: which bone ([`BoneKind`]), which
//! side ([`Side`]) and sex ([`Sex`]), which AO/OTA type ([`AoType`]) and which
//! third of the diaphysis ([`Zone`]). It sits below every other module, so
//! `bone`, `pattern`, `config` and `export` share these names without
//! depending on each other; [`crate::bone`] and [`crate::pattern`] re-export them.

use serde::{Deserialize, Serialize};

/// Which long bone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoneKind {
    /// Femur (AO/OTA segment 32).
    Femur,
    /// Tibia (42).
    Tibia,
    /// Fibula (4F2).
    Fibula,
    /// Humerus (12).
    Humerus,
    /// Radius (2R2).
    Radius,
    /// Ulna (2U2).
    Ulna,
}

impl BoneKind {
    /// Every bone kind.
    pub const ALL: [BoneKind; 6] = [
        BoneKind::Femur,
        BoneKind::Tibia,
        BoneKind::Fibula,
        BoneKind::Humerus,
        BoneKind::Radius,
        BoneKind::Ulna,
    ];

    /// Lower-case name, as in configs and tables.
    pub fn name(self) -> &'static str {
        match self {
            BoneKind::Femur => "femur",
            BoneKind::Tibia => "tibia",
            BoneKind::Fibula => "fibula",
            BoneKind::Humerus => "humerus",
            BoneKind::Radius => "radius",
            BoneKind::Ulna => "ulna",
        }
    }

    /// Parse a lower-case name.
    pub fn parse(s: &str) -> Option<BoneKind> {
        BoneKind::ALL
            .into_iter()
            .find(|b| b.name() == s.to_ascii_lowercase())
    }

    /// AO/OTA diaphyseal segment code (`32` for the femur shaft, …).
    pub fn ao_segment(self) -> &'static str {
        match self {
            BoneKind::Femur => "32",
            BoneKind::Tibia => "42",
            BoneKind::Fibula => "4F2",
            BoneKind::Humerus => "12",
            BoneKind::Radius => "2R2",
            BoneKind::Ulna => "2U2",
        }
    }
}

/// Body side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Left.
    Left,
    /// Right.
    Right,
}

/// Sex of the population statistics a bone was drawn from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    /// Female.
    Female,
    /// Male.
    Male,
}

impl Side {
    /// Parse `left`/`l` or `right`/`r` (any case): the one side parser of specs, flags and files.
    pub fn parse(s: &str) -> Option<Side> {
        match s.trim().to_ascii_lowercase().as_str() {
            "left" | "l" => Some(Side::Left),
            "right" | "r" => Some(Side::Right),
            _ => None,
        }
    }
}

impl Sex {
    /// Parse `male`/`m` or `female`/`f` (any case).
    pub fn parse(s: &str) -> Option<Sex> {
        match s.trim().to_ascii_lowercase().as_str() {
            "male" | "m" => Some(Sex::Male),
            "female" | "f" => Some(Sex::Female),
            _ => None,
        }
    }
}

/// The AO/OTA 2018 diaphyseal fracture types.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum AoType {
    /// Simple spiral.
    A1,
    /// Simple oblique (≥ 30°).
    A2,
    /// Simple transverse (< 30°).
    A3,
    /// Intact wedge.
    B2,
    /// Fragmentary wedge.
    B3,
    /// Intact segmental.
    C2,
    /// Fragmentary segmental.
    C3,
}

impl AoType {
    /// Every type, in code order.
    pub const ALL: [AoType; 7] = [
        AoType::A1,
        AoType::A2,
        AoType::A3,
        AoType::B2,
        AoType::B3,
        AoType::C2,
        AoType::C3,
    ];

    /// The code without the bone segment (`A3`).
    pub fn code(self) -> &'static str {
        match self {
            AoType::A1 => "A1",
            AoType::A2 => "A2",
            AoType::A3 => "A3",
            AoType::B2 => "B2",
            AoType::B3 => "B3",
            AoType::C2 => "C2",
            AoType::C3 => "C3",
        }
    }

    /// Parse a 2018 code (`A3`) or an older Müller name mapped to its 2018 type
    /// (B1 spiral wedge → B2, C1 spiral complex → C3).
    pub fn parse(s: &str) -> Option<AoType> {
        let mut s = s.trim().to_ascii_uppercase();
        // Accept a full code with its segment and zone (`32A3`, `42-B2`, `12A1(b)`).
        if let Some(i) = s.find('(') {
            s.truncate(i);
        }
        for seg in ["4F2", "2R2", "2U2", "32", "42", "12"] {
            if let Some(rest) = s.strip_prefix(seg) {
                s = rest.trim_start_matches('-').to_string();
                break;
            }
        }
        Some(match s.as_str() {
            "A1" => AoType::A1,
            "A2" => AoType::A2,
            "A3" => AoType::A3,
            "B1" | "B2" => AoType::B2,
            "B3" => AoType::B3,
            "C2" => AoType::C2,
            "C1" | "C3" => AoType::C3,
            _ => return None,
        })
    }
}

/// The third of the diaphysis the fracture centre lies in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Zone {
    /// Proximal third: qualifier (a) for A/B types, (i) for C.
    Proximal,
    /// Middle third: (b) or (j).
    Middle,
    /// Distal third: (c) or (k).
    Distal,
}

impl Zone {
    /// Every zone, proximal to distal.
    pub const ALL: [Zone; 3] = [Zone::Proximal, Zone::Middle, Zone::Distal];

    /// Lower-case name, as in the tables.
    pub fn name(self) -> &'static str {
        match self {
            Zone::Proximal => "proximal",
            Zone::Middle => "middle",
            Zone::Distal => "distal",
        }
    }

    /// Parse a lower-case name.
    pub fn parse(s: &str) -> Option<Zone> {
        Zone::ALL
            .into_iter()
            .find(|z| z.name() == s.trim().to_ascii_lowercase())
    }

    /// The zone of a centre position along the diaphysis (0 proximal … 1 distal), by thirds.
    pub fn of_position(t: f64) -> Option<Zone> {
        if !t.is_finite() || !(-1e-9..=1.0 + 1e-9).contains(&t) {
            return None;
        }
        Some(if t < 1.0 / 3.0 {
            Zone::Proximal
        } else if t < 2.0 / 3.0 {
            Zone::Middle
        } else {
            Zone::Distal
        })
    }

    /// The AO/OTA 2018 qualifier letter: a/b/c for A and B types, i/j/k for C.
    pub fn qualifier(self, ao: AoType) -> char {
        let c = matches!(ao, AoType::C2 | AoType::C3);
        match (self, c) {
            (Zone::Proximal, false) => 'a',
            (Zone::Middle, false) => 'b',
            (Zone::Distal, false) => 'c',
            (Zone::Proximal, true) => 'i',
            (Zone::Middle, true) => 'j',
            (Zone::Distal, true) => 'k',
        }
    }
}
