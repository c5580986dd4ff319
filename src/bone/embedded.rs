//! The real bone meshes the repository carries (`bones/`, with their licences
//! in `bones/README.md`), embedded in the binary so the library names of
//! `configs/bones.toml` work from an installed binary in any folder.

/// One embedded mesh file: its name in `bones/` and its bytes.
macro_rules! mesh {
    ($name:literal) => {
        (
            $name,
            include_bytes!(concat!("../../bones/", $name)) as &[u8],
        )
    };
}

/// Every embedded mesh, by file name.
const FILES: &[(&str, &[u8])] = &[
    mesh!("opensim_femur_r.stl"),
    mesh!("opensim_tibia_r.stl"),
    mesh!("opensim_fibula_r.stl"),
    mesh!("opensim_humerus_r.stl"),
    mesh!("opensim_radius_r.stl"),
    mesh!("opensim_ulna_r.stl"),
    mesh!("llp26_femur_l_mean.ply"),
    mesh!("llp26_femur_l_sample1.ply"),
    mesh!("llp26_tibia_fibula_l_mean.ply"),
];

/// The bytes of the embedded mesh `bones/<name>`, if there is one.
pub fn embedded_mesh(name: &str) -> Option<&'static [u8]> {
    FILES.iter().find(|(n, _)| *n == name).map(|(_, b)| *b)
}

/// The names of the embedded meshes, in `bones/`.
pub fn embedded_mesh_names() -> impl Iterator<Item = &'static str> {
    FILES.iter().map(|(n, _)| *n)
}
