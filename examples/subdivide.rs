//! Write a mesh file with every face split into k × k (`mesh::subdivide`,
//! the same surface, k² as many faces): CT-sized test meshes from `bones/`.
//!
//! `cargo run --release --example subdivide -- IN.ply|stl|obj K OUT.stl|ply|obj`

use bonefrac::mesh::io::{read_mesh, write_mesh};
use bonefrac::mesh::subdivide;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, k, output] = args.as_slice() else {
        eprintln!("usage: subdivide IN K OUT");
        return ExitCode::from(2);
    };
    let Ok(k) = k.parse::<u32>() else {
        eprintln!("K must be a positive integer, got {k}");
        return ExitCode::from(2);
    };
    let mesh = match read_mesh(&PathBuf::from(input)) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let fine = subdivide(&mesh, k.max(1));
    if let Err(e) = write_mesh(&fine, &PathBuf::from(output)) {
        eprintln!("{e}");
        return ExitCode::FAILURE;
    }
    println!("{output}: {} faces", fine.face_count());
    ExitCode::SUCCESS
}
