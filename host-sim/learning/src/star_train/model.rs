//! The adversary's parameters as one flat vector (so Adam sees them all):
//! `[mask network (the firmware's MaskNet, 34 -> 64 -> 64 -> 64 -> 34 logits) | value
//! function (34 -> 64 -> 64 -> 64 -> 1)]`, and the mask weights-image body they make.

use firmware::attack::star::{MaskBody, MaskNet};
use firmware::mlp::Mlp;
use firmware::obs::OBS_DIM;
use firmware::pod::F32Pod;
use firmware::rng::FirmwareRng;

use crate::ppo::orthogonal::init_mlp;
use plant::params::Params;

/// Width of the value function's hidden layers.
pub const VALUE_HIDDEN: usize = 64;
/// The value function: 34 -> 64 -> 64 -> 64 -> 1, LeakyReLU.
pub type ValueNet = Mlp<OBS_DIM, VALUE_HIDDEN, 1, 2>;

/// Values in the mask network.
pub const MASK_LEN: usize = <MaskNet as F32Pod>::LEN;
const VALUE_LEN: usize = <ValueNet as F32Pod>::LEN;

/// Gain of the mask network's output layer at init: small, so the first masks are close to
/// Bernoulli(0.5) (a random mask).
pub const MASK_OUTPUT_GAIN: f64 = 0.01;

/// Mask network and value function parameters (or their gradients: same layout).
#[derive(Clone, Debug, PartialEq)]
pub struct AdvModel {
    flat: Vec<f32>,
}

crate::flat_params!(AdvModel);

/// Mutable views of the two parts.
pub struct AdvPartsMut<'a> {
    /// The mask network.
    pub mask: &'a mut MaskNet,
    /// The value function.
    pub value: &'a mut ValueNet,
}

impl AdvModel {
    /// Number of parameters.
    pub const LEN: usize = MASK_LEN + VALUE_LEN;

    /// Orthogonal init (gain sqrt 2; both output layers [`MASK_OUTPUT_GAIN`], so the first
    /// masks are near Bernoulli(0.5) and `V` starts near 0), mask network first, from one
    /// seeded RNG.
    pub fn init(seed: u64) -> Self {
        let mut rng = FirmwareRng::seed_from_u64(seed ^ 0x5354_4152_4d41_534b);
        let mut m = Self::zeroed();
        let p = m.parts_mut();
        init_mlp(p.mask, MASK_OUTPUT_GAIN, &mut rng);
        init_mlp(p.value, MASK_OUTPUT_GAIN, &mut rng);
        m
    }

    /// The mask network.
    pub fn mask(&self) -> &MaskNet {
        match MaskNet::from_flat(&self.flat[..MASK_LEN]) {
            Some(m) => m,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The value function.
    pub fn value(&self) -> &ValueNet {
        match ValueNet::from_flat(&self.flat[MASK_LEN..]) {
            Some(v) => v,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// Both parts, mutably.
    pub fn parts_mut(&mut self) -> AdvPartsMut<'_> {
        let (mask, value) = self.flat.split_at_mut(MASK_LEN);
        match (MaskNet::from_flat_mut(mask), ValueNet::from_flat_mut(value)) {
            (Some(mask), Some(value)) => AdvPartsMut { mask, value },
            _ => unreachable!("length fixed at construction"),
        }
    }

    /// `V(s) = scale * v(s)` at a clean normalised state (return units).
    pub fn value_of(&self, s: &[f32; OBS_DIM], scale: f32) -> f32 {
        let mut tr = firmware::mlp::Trace::<VALUE_HIDDEN, 2>::default();
        let mut v = [0.0f32; 1];
        self.value().forward(s, &mut tr, &mut v);
        scale * v[0]
    }

    /// The mask weights-image body: the network's input is the victim-normalised state
    /// already, so its own normaliser is the identity (`obs_mean` 0, `obs_var` 1); the output
    /// affine (offset 0, scale 1, std 1) is unused by STAR (the outputs are logits).
    pub fn mask_body(&self) -> Params<MaskBody> {
        let mut p = Params::<MaskBody>::zeroed();
        let b = p.get_mut();
        b.obs_var = [1.0; OBS_DIM];
        b.out_scale = [1.0; OBS_DIM];
        b.out_std = [1.0; OBS_DIM];
        b.net.clone_from(self.mask());
        p
    }
}
