//! What several firmware integration tests share (each uses a subset).
#![allow(dead_code)]

use std::path::Path;

use firmware::imported::{ImportedControl, ImportedPolicy};
use firmware::layout::Layout;
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;
use firmware::shaped::Shape;
use firmware::shaped_image::ShapedParts;

/// A shipped victim's body (`robots/<robot>/victim.img`), copied out of its image (checked
/// by `image::parse`).
pub fn shipped_victim(robot: &str) -> Vec<f32> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots").join(robot).join("victim.img");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut raw = vec![0u8; bytes.len() + 4];
    let off = raw.as_ptr().align_offset(4).min(3);
    raw[off..off + bytes.len()].copy_from_slice(&bytes);
    let image = firmware::image::parse::<VictimBody>(&raw[off..off + bytes.len()]).unwrap();
    image.body.as_flat().to_vec()
}

/// An imported policy's parts, owned: its shape, input layout, statistics
/// `[obs_mean, obs_var, out_offset, out_scale, out_std]` and parameters.
pub struct OwnedPolicy {
    pub shape: Shape,
    pub layout: Layout,
    pub stats: [Vec<f32>; 5],
    pub params: Vec<f32>,
}

impl OwnedPolicy {
    /// The parts, borrowed as an image holds them.
    pub fn parts(&self) -> ShapedParts<'_> {
        let [obs_mean, obs_var, out_offset, out_scale, out_std] = &self.stats;
        ShapedParts {
            shape: self.shape,
            layout: self.layout,
            obs_mean,
            obs_var,
            out_offset,
            out_scale,
            out_std,
            params: &self.params,
        }
    }

    /// The policy in the controller's hands (checked: the firmware can run it).
    pub fn imported_control(&self) -> ImportedControl<'_> {
        ImportedControl::new(ImportedPolicy::new(&self.parts()).unwrap())
    }
}
