//! The run configuration (TOML): what to generate, where, and how.
//!
//! Every field has a default; unknown keys and bad values are errors that
//! name the file, line and column.

use crate::fracture::FractureOptions;
use crate::mesh::io::Format;
use crate::pattern::AoType;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The configuration embedded in the binary: `bonefrac generate` without `--config` runs it.
pub const EMBEDDED_DEFAULT: &str = include_str!("../configs/quickstart.toml");

/// A whole run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Name, output folder, size and seed.
    pub dataset: DatasetConfig,
    /// Bones to draw from, with weights (`[[bones]] spec = "femur", weight = 1.0`).
    /// Default value: one procedural femur (`femur`).
    #[serde(default = "default_bones")]
    pub bones: Vec<BoneEntry>,
    /// Which fracture types to sample, and their sampler parameters.
    #[serde(default)]
    pub patterns: PatternConfig,
    /// Cutting, closing and roughness.
    #[serde(default)]
    pub fracture: FractureOptions,
    /// What files to write.
    #[serde(default)]
    pub output: OutputConfig,
}

/// Name, output folder, size and seed of a dataset.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// Dataset name (letters, digits, `_`, `-`).
    pub name: String,
    /// Output folder, relative to the working directory. Default value: `outputs/<name>`.
    #[serde(default)]
    pub output: Option<PathBuf>,
    /// Number of cases. Default value: 8.
    #[serde(default = "default_cases")]
    pub cases: u32,
    /// Run seed: every case's seed is derived from it and the case index. Default value: 0.
    #[serde(default)]
    pub seed: u64,
    /// Attempts per case before it is recorded as failed (each rejection draws a new pattern). Default value: 20.
    #[serde(default = "default_attempts")]
    pub max_attempts: u32,
    /// Train / validation / test fractions.
    #[serde(default)]
    pub splits: SplitConfig,
    /// Rule-table folder: every file in it is hashed into each case's input
    /// hash and the `rules_hash` column. Default value: none.
    #[serde(default)]
    pub rules: Option<PathBuf>,
}

/// Train / validation / test fractions; they must add up to 1.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SplitConfig {
    /// Share of the cases in `train`. Default value: 0.8.
    pub train: f64,
    /// Share of the cases in `val`. Default value: 0.1.
    pub val: f64,
    /// Share of the cases in `test`. Default value: 0.1.
    pub test: f64,
    /// Apply the fractions within each AO/OTA type. Default value: true.
    pub stratify: bool,
    /// Assign whole bone instances to one split, so no bone is shared across
    /// splits (the fractions then count bones, not cases). Default value: false.
    pub by_bone: bool,
}

impl Default for SplitConfig {
    fn default() -> Self {
        SplitConfig {
            train: 0.8,
            val: 0.1,
            test: 0.1,
            stratify: true,
            by_bone: false,
        }
    }
}

/// One bone to draw cases on.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BoneEntry {
    /// What bone: a procedural kind (`femur`, `tibia`, …). Resolved by
    /// [`crate::bone::resolve_embedded`].
    pub spec: String,
    /// Relative weight of this bone among `bones`. Unitless. Default value: 1.
    #[serde(default = "default_weight")]
    pub weight: f64,
}

fn default_weight() -> f64 {
    1.0
}

fn default_bones() -> Vec<BoneEntry> {
    vec![BoneEntry {
        spec: "femur".into(),
        weight: 1.0,
    }]
}

/// An AO/OTA type in the type mix: a bare code (`"A3"`, weight 1) or `{ type = "A3", weight = 2 }`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum TypeEntry {
    /// A code with weight 1.
    Code(String),
    /// A code with a weight.
    Weighted(WeightedType),
}

/// An AO/OTA type with a relative weight.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WeightedType {
    /// The AO/OTA 2018 code without segment (`A3`).
    #[serde(rename = "type")]
    pub ao_type: String,
    /// Relative weight. Unitless. Default value: 1.
    #[serde(default = "default_weight")]
    pub weight: f64,
}

impl TypeEntry {
    /// The code as written.
    pub fn code(&self) -> &str {
        match self {
            TypeEntry::Code(c) => c,
            TypeEntry::Weighted(w) => &w.ao_type,
        }
    }

    /// The relative weight.
    pub fn weight(&self) -> f64 {
        match self {
            TypeEntry::Code(_) => 1.0,
            TypeEntry::Weighted(w) => w.weight,
        }
    }
}

fn default_cases() -> u32 {
    8
}
fn default_attempts() -> u32 {
    20
}

/// Which fracture types to sample.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PatternConfig {
    /// AO/OTA types to draw from, each a code (weight 1) or `{ type, weight }`.
    /// Empty: each bone's type frequencies from the rule tables (`frequencies.csv`).
    /// Default value: `[]` (the tables).
    pub types: Vec<TypeEntry>,
    /// Zone mix: relative weights of the proximal, middle and distal third of
    /// the diaphysis. When set, each case draws a third by weight and its
    /// fracture centre uniformly within that third (clamped so the pattern and
    /// its margin fit in the diaphysis). Default value: none (the per-bone
    /// zone frequencies of the rule tables, `forensic_rules/frequencies.csv`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub zones: Option<ZoneWeights>,
}

/// Relative weights of the thirds of the diaphysis (unitless, ≥ 0, not all 0).
/// A missing key is weight 0.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ZoneWeights {
    /// Proximal third. Default value: 0.
    pub proximal: f64,
    /// Middle third. Default value: 0.
    pub middle: f64,
    /// Distal third. Default value: 0.
    pub distal: f64,
}

impl Default for ZoneWeights {
    fn default() -> Self {
        ZoneWeights {
            proximal: 0.0,
            middle: 0.0,
            distal: 0.0,
        }
    }
}

impl ZoneWeights {
    /// The weights in zone order (proximal, middle, distal).
    pub fn weights(&self) -> [f64; 3] {
        [self.proximal, self.middle, self.distal]
    }
}

/// A fragment mesh format of `output.formats`: the mesh formats of
/// [`crate::mesh::io`] and GLB (binary glTF 2.0, one primitive per face label).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputFormat {
    /// Binary PLY with per-face `label` and `fragment`.
    Ply,
    /// OBJ, faces grouped by label.
    Obj,
    /// Binary STL (geometry only).
    Stl,
    /// Binary glTF 2.0: one primitive per label (materials `outer_cortex`, `canal`, `fracture`).
    Glb,
}

impl OutputFormat {
    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            OutputFormat::Ply => "ply",
            OutputFormat::Obj => "obj",
            OutputFormat::Stl => "stl",
            OutputFormat::Glb => "glb",
        }
    }

    /// The format of a file extension (`ply`, `obj`, `stl`, `glb`).
    pub fn from_extension(ext: &str) -> Option<OutputFormat> {
        [
            OutputFormat::Ply,
            OutputFormat::Obj,
            OutputFormat::Stl,
            OutputFormat::Glb,
        ]
        .into_iter()
        .find(|f| f.extension() == ext)
    }

    /// The [`Format`] of the mesh writers, `None` for GLB (written by [`crate::export::glb_bytes`]).
    pub fn mesh_format(self) -> Option<Format> {
        match self {
            OutputFormat::Ply => Some(Format::Ply),
            OutputFormat::Obj => Some(Format::Obj),
            OutputFormat::Stl => Some(Format::Stl),
            OutputFormat::Glb => None,
        }
    }
}

/// Displaced fragments: the distal main fragment moved by a clinically
/// plausible rigid transform about the fracture centre, the proximal main
/// fragment fixed, other fragments moved by smaller rigid transforms, all
/// drawn from the displacement table (or the ranges below) per case, from
/// the case's seed, then separated so that no two fragments share space.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct DisplacementConfig {
    /// Write displaced meshes (`fragment_KK_<role>.displaced.<ext>`) and poses. Default value: false.
    pub enabled: bool,
    /// Formats of the displaced meshes; empty = the first of `output.formats`
    /// (the poses give every other format from the fragment files). Default value: [].
    pub formats: Vec<OutputFormat>,
    /// Where the motions come from: `forensic_rules/displacement.csv` (the
    /// embedded table, or `dataset.rules`), per bone, zone and type, in the
    /// bone's anatomical frame. Each range below, when given, replaces the
    /// table's draw of its quantity for every case: a magnitude uniform in
    /// it, in a direction uniform around the shaft.
    ///
    /// Shortening (overlap) along the shaft axis, mm, range. Default value: none (the table).
    pub shortening_mm: Option<[f64; 2]>,
    /// Angulation about an axis perpendicular to the shaft, degrees, range
    /// (the axis direction uniform around the shaft). Default value: none (the table).
    pub angulation_deg: Option<[f64; 2]>,
    /// Rotation about the shaft axis, degrees, range (sign drawn at random). Default value: none (the table).
    pub rotation_deg: Option<[f64; 2]>,
    /// Lateral translation perpendicular to the shaft, mm, range (direction
    /// uniform around the shaft). Default value: none (the table).
    pub translation_mm: Option<[f64; 2]>,
    /// Share of each range above that wedge and intermediate fragments are
    /// moved by (their own draw, about their own centroid; the table has
    /// their own rows). Unitless in [0, 1]. Default value: 0.5.
    pub minor_scale: f64,
    /// Also write the fracture-reduction layout of the PENGWIN 2026 challenge
    /// per case: `fracture-fragments.obj` (the displaced fragments, one
    /// object per integer id, 1 the anchor) and `plan_pl_gt.json` (each
    /// one's pose back, relative to the anchor). Default value: false.
    pub pengwin: bool,
    /// Shortening from which the distal main fragment overrides the
    /// proximal one (moved across the shaft until the two touch side by
    /// side); a shorter draw meets it end to end (moved distally until the
    /// two touch). mm, ≥ 0. Default value: 5.
    pub override_min_mm: f64,
}

/// A displacement option out of its range: its key under
/// `[output.displacement]` and why.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("output.displacement.{field}: {message}")]
pub struct DisplacementOptionError {
    /// The key (`shortening_mm`).
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl DisplacementConfig {
    /// Every option within its range: the one check of a config's
    /// `[output.displacement]` and of a library caller's options
    /// (`displace::DrawSpec::new`). A reversed range is an error.
    pub fn validate(&self) -> Result<(), DisplacementOptionError> {
        let bad = |field, message| Err(DisplacementOptionError { field, message });
        for (f, r, max) in [
            ("shortening_mm", self.shortening_mm, 100.0),
            ("angulation_deg", self.angulation_deg, 90.0),
            ("rotation_deg", self.rotation_deg, 180.0),
            ("translation_mm", self.translation_mm, 100.0),
        ] {
            let Some(r) = r else { continue };
            if !(r.iter().all(|x| x.is_finite() && (0.0..=max).contains(x)) && r[0] <= r[1]) {
                return bad(f, format!("{r:?} must be within [0, {max}] and increasing"));
            }
        }
        if !(self.minor_scale.is_finite() && (0.0..=1.0).contains(&self.minor_scale)) {
            return bad(
                "minor_scale",
                format!("{} must be within [0, 1]", self.minor_scale),
            );
        }
        if !(self.override_min_mm.is_finite() && self.override_min_mm >= 0.0) {
            return bad(
                "override_min_mm",
                format!("{} must be a length ≥ 0 (mm)", self.override_min_mm),
            );
        }
        Ok(())
    }
}

impl Default for DisplacementConfig {
    fn default() -> Self {
        DisplacementConfig {
            enabled: false,
            formats: Vec::new(),
            shortening_mm: None,
            angulation_deg: None,
            rotation_deg: None,
            translation_mm: None,
            minor_scale: 0.5,
            pengwin: false,
            override_min_mm: 5.0,
        }
    }
}

impl Default for PatternConfig {
    fn default() -> Self {
        PatternConfig {
            types: Vec::new(),
            zones: None,
        }
    }
}

/// What to write per case.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Mesh formats for the fragments: `ply`, `obj`, `stl`, `glb`. Default value: `["ply"]`.
    pub formats: Vec<OutputFormat>,
    /// Also write the intact bone (`bones/<bone_id>.ply`). Default value: false.
    pub intact: bool,
    /// Points sampled per fragment (area-weighted, with normals and labels,
    /// written as `points_NN_<role>.ply`); 0 = no point clouds. Default value: 0.
    pub points_per_fragment: u32,
    /// Points sampled per case over the whole assembled bone (`points_object.ply`):
    /// split between the fragments by area with at least 30 each, as Jigsaw
    /// samples an object; 0 = none. Default value: 0.
    pub points_per_object: u32,
    /// Points sampled on the fracture surface each pair of neighbouring
    /// fragments shares (`correspondences.ply`): each point lies on both
    /// fragments, so it is an exact correspondence; 0 = none. Default value: 0.
    pub correspondences: u32,
    /// The Breaking Bad layout the reassembly benchmarks read
    /// (`assembly/<subset>/<bone>/<bone_id>/fractured_<case>/piece_KK.<ext>`);
    /// `assembly = true` is short for `[output.assembly] enabled = true`.
    /// Default value: disabled.
    pub assembly: AssemblyConfig,
    /// Displaced fragments with ground-truth poses. Default value: disabled.
    pub displacement: DisplacementConfig,
    /// Labelled voxel volumes (NIfTI), a synthetic CT and CT-like fragment
    /// meshes per case. Default value: disabled.
    pub volume: crate::volume::VolumeOptions,
    /// Radiographs of each case's CT with one projected mask per fragment
    /// (needs `output.volume`). Default value: disabled.
    pub radiographs: crate::imaging::RadiographOptions,
    /// Flush every file and folder of a case to the disk (fsync) before the
    /// case counts as done, so a power loss never costs a completed case, and
    /// likewise the manifests, journal and other run files before they are
    /// renamed into place. Off, a kill still leaves no half-written file
    /// visible, and `--resume` verifies every file's size and hash and
    /// rebuilds the manifests either way. Default value: false.
    pub fsync: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            formats: vec![OutputFormat::Ply],
            intact: false,
            points_per_fragment: 0,
            points_per_object: 0,
            correspondences: 0,
            assembly: AssemblyConfig::default(),
            displacement: DisplacementConfig::default(),
            volume: crate::volume::VolumeOptions::default(),
            radiographs: crate::imaging::RadiographOptions::default(),
            fsync: false,
        }
    }
}

/// Coordinates of the assembly layout's pieces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AssemblyScale {
    /// Millimetres, the case folder's frame (the pieces are hard links to the fragments).
    Mm,
    /// The assembled bone's bounding box centred on the origin and scaled so its
    /// longest side is 1: `x_unit = scale · x_mm + offset` (both in the manifests).
    Unit,
}

/// Which benchmarks' split lists the assembly layout carries beside the
/// Breaking Bad lists (`<subset>.{train,val,test}.txt`, always written).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AssemblyFlavour {
    /// multi_part_assembly, Jigsaw, PuzzleFusion++, DiffAssemble: the object lists only.
    BreakingBad,
    /// GARF's `scripts/process_breakingbad.py`: also `data_split/<subset>.{train,val}.txt`; PLY pieces.
    Garf,
    /// Rectified Point Flow's folder format: also `data_split/{train,val,test}.txt`
    /// listing samples; PLY pieces.
    Rpf,
}

impl AssemblyFlavour {
    /// The name in configs.
    pub fn name(self) -> &'static str {
        match self {
            AssemblyFlavour::BreakingBad => "breaking_bad",
            AssemblyFlavour::Garf => "garf",
            AssemblyFlavour::Rpf => "rpf",
        }
    }
}

/// `[output.assembly]`: the Breaking Bad tree of the reassembly benchmarks.
#[derive(Clone, Debug, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AssemblyConfig {
    /// Write the layout. Default value: false.
    pub enabled: bool,
    /// The subset name: the tree's first folder and the split files' prefix
    /// (letters, digits, `_`, `-`). Default value: "bonefrac".
    pub subset: String,
    /// `mm` (hard links to the fragments) or `unit` (the bone's bounding box
    /// to a unit box, centred). Default value: mm.
    pub scale: AssemblyScale,
    /// `breaking_bad`, `garf` or `rpf`. Default value: breaking_bad.
    pub flavour: AssemblyFlavour,
}

impl Default for AssemblyConfig {
    fn default() -> Self {
        AssemblyConfig {
            enabled: false,
            subset: "bonefrac".into(),
            scale: AssemblyScale::Mm,
            flavour: AssemblyFlavour::BreakingBad,
        }
    }
}

impl<'de> Deserialize<'de> for AssemblyConfig {
    /// A table, or a bool (`assembly = true`: enabled with every default).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields, default)]
        struct Table {
            enabled: bool,
            subset: String,
            scale: AssemblyScale,
            flavour: AssemblyFlavour,
        }
        impl Default for Table {
            fn default() -> Self {
                let a = AssemblyConfig::default();
                Table {
                    enabled: a.enabled,
                    subset: a.subset,
                    scale: a.scale,
                    flavour: a.flavour,
                }
            }
        }
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = AssemblyConfig;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("true, false or a table (enabled, subset, scale, flavour)")
            }
            fn visit_bool<E: serde::de::Error>(self, b: bool) -> Result<AssemblyConfig, E> {
                Ok(AssemblyConfig {
                    enabled: b,
                    ..AssemblyConfig::default()
                })
            }
            fn visit_map<M: serde::de::MapAccess<'de>>(
                self,
                m: M,
            ) -> Result<AssemblyConfig, M::Error> {
                let t = Table::deserialize(serde::de::value::MapAccessDeserializer::new(m))?;
                Ok(AssemblyConfig {
                    enabled: t.enabled,
                    subset: t.subset,
                    scale: t.scale,
                    flavour: t.flavour,
                })
            }
        }
        d.deserialize_any(V)
    }
}

/// A configuration could not be read or is invalid.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The TOML does not parse or does not fit the schema.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field, dotted (`dataset.cases`).
        field: String,
        /// What is wrong.
        message: String,
    },
}

impl Config {
    /// Read and validate a config file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Config::parse(&text, path)
    }

    /// Parse and validate TOML text; `path` names it in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        reject_removed_keys(text, path)?;
        let cfg: Config = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|s| {
                    let before = &text[..s.start.min(text.len())];
                    let line = before.matches('\n').count() + 1;
                    let column = before.len() - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
                    (line, column)
                })
                .unwrap_or((1, 1));
            ConfigError::Parse {
                path: path.to_path_buf(),
                line,
                column,
                message: e.message().to_string(),
            }
        })?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let bad = |field: &str, message: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        self.check_dataset(&bad)?;
        self.check_patterns(&bad)?;
        self.check_fracture(&bad)?;
        self.check_formats(&bad)?;
        self.check_bones(&bad)?;
        self.check_splits(&bad)?;
        self.check_output(&bad)
    }

    /// Check the dataset name, size and attempts.
    fn check_dataset(&self, bad: &Bad) -> Result<(), ConfigError> {
        let name = &self.dataset.name;
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                "dataset.name",
                format!("'{name}' must be non-empty letters, digits, '_' or '-'"),
            ));
        }
        if self.dataset.cases == 0 {
            return Err(bad("dataset.cases", "must be at least 1".into()));
        }
        if self.dataset.max_attempts == 0 {
            return Err(bad("dataset.max_attempts", "must be at least 1".into()));
        }
        Ok(())
    }

    /// Check the type mix and the zone weights.
    fn check_patterns(&self, bad: &Bad) -> Result<(), ConfigError> {
        for entry in &self.patterns.types {
            let t = entry.code();
            let w = entry.weight();
            if !(w.is_finite() && w > 0.0) {
                return Err(bad(
                    "patterns.types",
                    format!("type {t}: weight {w} must be positive"),
                ));
            }
            if AoType::parse(t).is_none() {
                return Err(bad(
                    "patterns.types",
                    format!("'{t}' is not an AO/OTA diaphyseal type (A1..C3)"),
                ));
            }
        }
        if let Some(z) = &self.patterns.zones {
            let w = z.weights();
            if !w.iter().all(|x| x.is_finite() && *x >= 0.0) || w.iter().sum::<f64>() <= 0.0 {
                return Err(bad(
                    "patterns.zones",
                    format!(
                        "proximal = {}, middle = {}, distal = {} must be non-negative and not all 0",
                        w[0], w[1], w[2]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Check the fracture options (`FractureOptions::validate`, the one
    /// place their ranges are written).
    fn check_fracture(&self, bad: &Bad) -> Result<(), ConfigError> {
        self.fracture
            .validate()
            .map_err(|e| bad(&format!("fracture.{}", e.field), e.message))
    }

    /// Check the output formats.
    fn check_formats(&self, bad: &Bad) -> Result<(), ConfigError> {
        if self.output.formats.is_empty() {
            return Err(bad(
                "output.formats",
                "list at least one of \"ply\", \"obj\", \"stl\", \"glb\"".into(),
            ));
        }
        if self.fracture.coordinates == crate::mesh::Precision::F64 {
            let d = &self.output.displacement;
            let displaced = if d.enabled { &d.formats[..] } else { &[][..] };
            if let Some(f) = self
                .output
                .formats
                .iter()
                .chain(displaced)
                .find(|f| **f != OutputFormat::Ply)
            {
                return Err(bad(
                    "fracture.coordinates",
                    format!(
                        "\"f64\" is written as PLY double only; .{} holds f32 coordinates (use output.formats = [\"ply\"])",
                        f.extension()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Check the bone specs and their weights.
    fn check_bones(&self, bad: &Bad) -> Result<(), ConfigError> {
        if self.bones.is_empty() {
            return Err(bad(
                "bones",
                "list at least one bone ([[bones]] spec = \"femur\")".into(),
            ));
        }
        for (i, b) in self.bones.iter().enumerate() {
            let field = format!("bones[{i}]");
            if !(b.weight.is_finite() && b.weight > 0.0) {
                return Err(bad(&field, format!("weight {} must be positive", b.weight)));
            }
            if b.spec == "shaft" || b.spec.starts_with("shaft:") {
                return Err(bad(
                    &field,
                    format!(
                        "spec '{}': the first-generation swept shaft was removed; use a procedural bone \
                         (e.g. \"{}:tris=60000\", sizes from population statistics)",
                        b.spec,
                        b.spec.strip_prefix("shaft:").unwrap_or("femur")
                    ),
                ));
            }
            let parsed =
                crate::bone::parse_spec(&b.spec).map_err(|e| bad(&field, e.to_string()))?;
            if let crate::bone::BoneSpec::Named(name) = parsed {
                if crate::bone::Library::embedded().get(&name).is_none() {
                    return Err(bad(
                        &field,
                        format!(
                            "spec '{}' is not a bone kind (femur, tibia, fibula, humerus, radius, ulna), a mesh file \
                             or a name in configs/bones.toml",
                            b.spec
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Check the split fractions.
    fn check_splits(&self, bad: &Bad) -> Result<(), ConfigError> {
        let s = &self.dataset.splits;
        for (f, v) in [("train", s.train), ("val", s.val), ("test", s.test)] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(bad(
                    &format!("dataset.splits.{f}"),
                    format!("{v} must be within [0, 1]"),
                ));
            }
        }
        if (s.train + s.val + s.test - 1.0).abs() > 1e-9 {
            return Err(bad(
                "dataset.splits",
                format!(
                    "train + val + test = {} must be 1",
                    s.train + s.val + s.test
                ),
            ));
        }
        Ok(())
    }

    /// Check the displacement ranges and the point count.
    fn check_output(&self, bad: &Bad) -> Result<(), ConfigError> {
        self.output
            .displacement
            .validate()
            .map_err(|e| bad(&format!("output.displacement.{}", e.field), e.message))?;
        let a = &self.output.assembly;
        if a.subset.is_empty()
            || !a
                .subset
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                "output.assembly.subset",
                format!("'{}': use letters, digits, '_' or '-'", a.subset),
            ));
        }
        if a.enabled
            && a.flavour != AssemblyFlavour::BreakingBad
            && !self.output.formats.contains(&OutputFormat::Ply)
        {
            return Err(bad(
                "output.assembly.flavour",
                format!(
                    "{} reads PLY pieces: add \"ply\" to output.formats",
                    a.flavour.name()
                ),
            ));
        }
        if self.output.correspondences > 10_000_000 {
            return Err(bad(
                "output.correspondences",
                format!(
                    "{} points per pair is more than 10,000,000",
                    self.output.correspondences
                ),
            ));
        }
        if self.output.points_per_object > 10_000_000 {
            return Err(bad(
                "output.points_per_object",
                "must be at most 10,000,000".into(),
            ));
        }
        if self.output.points_per_fragment > 10_000_000 {
            return Err(bad(
                "output.points_per_fragment",
                "must be at most 10,000,000".into(),
            ));
        }
        let v = &self.output.volume;
        if !(v.voxel_mm.is_finite() && (0.05..=10.0).contains(&v.voxel_mm)) {
            return Err(bad(
                "output.volume.voxel_mm",
                format!("{} must be within [0.05, 10] mm", v.voxel_mm),
            ));
        }
        if let Some(sp) = v.spacing_mm {
            if !sp
                .iter()
                .all(|x| x.is_finite() && (0.05..=10.0).contains(x))
            {
                return Err(bad(
                    "output.volume.spacing_mm",
                    format!("{sp:?}: each must be within [0.05, 10] mm"),
                ));
            }
        }
        for (f, x, lo, hi) in [
            ("margin_mm", v.margin_mm, 0.0, 100.0),
            ("blur_mm", v.blur_mm, 0.0, 10.0),
            ("noise_hu", v.noise_hu, 0.0, 1000.0),
            ("noise_grain_mm", v.noise_grain_mm, 0.05, 10.0),
            ("cortex_sd_hu", v.cortex_sd_hu, 0.0, 1000.0),
            ("shell_mm", v.shell_mm, 0.0, 20.0),
            ("wall_mm", v.wall_mm, 0.0, 100.0),
            ("bvtv", v.bvtv, 0.0, 1.0),
            ("trabecula_mm", v.trabecula_mm, 0.1, 20.0),
            ("fat_mm", v.fat_mm, 0.0, 200.0),
            ("skin_mm", v.skin_mm, 0.0, 20.0),
            ("slice_mm", v.slice_mm.unwrap_or(1.0), 0.05, 20.0),
            ("muscle_radii", v.muscle_radii.unwrap_or(1.0), 0.0, 20.0),
        ] {
            if !(x.is_finite() && (lo..=hi).contains(&x)) {
                return Err(bad(
                    &format!("output.volume.{f}"),
                    format!("{x} must be within [{lo}, {hi}]"),
                ));
            }
        }
        for (f, x) in [
            ("cortex_hu", v.cortex_hu),
            ("trabecula_hu", v.trabecula_hu),
            ("marrow_hu", v.marrow_hu),
            ("muscle_hu", v.muscle_hu),
            ("fat_hu", v.fat_hu),
            ("skin_hu", v.skin_hu),
            ("air_hu", v.air_hu),
        ] {
            if !(x.is_finite() && (-1024.0..=30000.0).contains(&x)) {
                return Err(bad(
                    &format!("output.volume.{f}"),
                    format!("{x} HU must be within [-1024, 30000]"),
                ));
            }
        }
        if !(1..=8).contains(&v.supersample) {
            return Err(bad(
                "output.volume.supersample",
                format!("{} must be within 1..=8", v.supersample),
            ));
        }
        if !["default", "fast", "none"].contains(&v.compression.as_str()) {
            return Err(bad(
                "output.volume.compression",
                format!(
                    "{:?}: expected \"default\", \"fast\" or \"none\"",
                    v.compression
                ),
            ));
        }
        if v.smoothing > 100 {
            return Err(bad("output.volume.smoothing", "must be at most 100".into()));
        }
        self.output
            .radiographs
            .validate(v.enabled)
            .map_err(|(f, m)| bad(&f, m))?;
        Ok(())
    }

    /// The output folder: `dataset.output`, or `outputs/<name>`.
    pub fn output_dir(&self) -> PathBuf {
        self.dataset
            .output
            .clone()
            .unwrap_or_else(|| PathBuf::from("outputs").join(&self.dataset.name))
    }
}

/// Builds the error of a config field: (dotted field, message).
type Bad<'a> = dyn Fn(&str, String) -> ConfigError + 'a;

/// Keys of earlier versions and what replaced them: (table, key, header or
/// assignment to find its line, message).
const REMOVED_KEYS: &[(&str, &str, &str, &str)] = &[
    (
        "",
        "bone",
        "[bone]",
        "the [bone] section (the first-generation swept shaft) was removed: list the bones in \
         [[bones]] entries, e.g. spec = \"femur:tris=60000\" (a procedural femur from population \
         statistics; `bonefrac bones list` shows every kind and library name)",
    ),
    (
        "patterns",
        "sampler",
        "sampler",
        "patterns.sampler was removed: every pattern comes from the rule tables (the legacy \
         \"transverse\" sampler is gone; patterns.types = [\"A3\"] draws transverse fractures)",
    ),
    (
        "patterns",
        "transverse",
        "[patterns.transverse]",
        "[patterns.transverse] (the legacy A3 sampler) was removed: A3 patterns come from the rule \
         tables (forensic_rules/sampling.csv), with patterns.types = [\"A3\"]",
    ),
    (
        "patterns",
        "centre_range",
        "centre_range",
        "patterns.centre_range was removed: the fracture centre's zone comes from the rule tables' \
         zone frequencies, or from patterns.zones = { proximal = .., middle = .., distal = .. }",
    ),
];

/// A config that names a removed key gets an error saying what replaced it,
/// at the key's line.
fn reject_removed_keys(text: &str, path: &Path) -> Result<(), ConfigError> {
    let Ok(table) = toml::from_str::<toml::Table>(text) else {
        return Ok(()); // the typed parse reports syntax errors with their position
    };
    for (section, key, marker, message) in REMOVED_KEYS {
        let holder = if section.is_empty() {
            Some(&table)
        } else {
            table.get(*section).and_then(|v| v.as_table())
        };
        if holder.is_some_and(|t| t.contains_key(*key)) {
            let line = text
                .lines()
                .position(|l| {
                    let l = l.trim_start();
                    if marker.starts_with('[') {
                        l.starts_with(marker)
                    } else {
                        l.strip_prefix(marker)
                            .is_some_and(|r| r.trim_start().starts_with('='))
                    }
                })
                .map_or(1, |i| i + 1);
            return Err(ConfigError::Parse {
                path: path.to_path_buf(),
                line,
                column: 1,
                message: (*message).to_string(),
            });
        }
    }
    Ok(())
}
