//! Images of a case as a scanner makes them: a synthetic CT ([`ct`]) with
//! its tissues and its limb, and radiographs of it ([`radiograph`]) with
//! one projected mask per fragment.
//!
//! Both work in the bone's canonical frame (`BoneMeta::frame`): +z the long
//! axis towards the proximal end, +y anterior, +x = y × z, which is the
//! patient's right. That is NIfTI's RAS+ world: a CT's axial slices are
//! across the bone, and its affine maps voxel indices to RAS millimetres.

pub mod ct;
mod edt;
mod noise;
pub mod radiograph;

pub use ct::{Ct, Tissue, fracture_slices, render_ct, slice_png};
pub use radiograph::{Radiograph, RadiographOptions, View, render_view};
