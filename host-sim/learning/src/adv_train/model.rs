//! The adversary's parameters as one flat vector (so Adam sees them all):
//! `[head (34 -> 64 -> 64 -> 64 -> D) | std (D, network output units) | value function
//! (34 -> 64 -> 64 -> 64 -> 1)]`, and the weights-image body the head makes.

use firmware::attack::learned::{HeadBody, HeadNet, HeadTrace};
use firmware::obs::OBS_DIM;
use firmware::pod::F32Pod;
use firmware::rng::FirmwareRng;

use crate::ppo::orthogonal::init_mlp;
use crate::star_train::model::{ValueNet, VALUE_HIDDEN};
use plant::params::Params;

/// Gain of both output layers at init: small, so the first actions are near 0 (the head's
/// Gaussian then sets the first perturbations) and `V` starts near 0.
pub const OUTPUT_GAIN: f64 = 0.01;

/// Head, std and value function (or their gradients: same layout).
#[derive(Clone, Debug, PartialEq)]
pub struct HeadModel<const D: usize> {
    flat: Vec<f32>,
}

crate::flat_params!(HeadModel<D>, const D);

/// Mutable views of the three parts.
pub struct HeadPartsMut<'a, const D: usize> {
    /// The head network.
    pub head: &'a mut HeadNet<D>,
    /// The Gaussian's std per output.
    pub std: &'a mut [f32; D],
    /// The value function.
    pub value: &'a mut ValueNet,
}

impl<const D: usize> HeadModel<D> {
    /// Values in the head network.
    pub const HEAD_LEN: usize = <HeadNet<D> as F32Pod>::LEN;
    /// Values in the head and its std (the policy part, clipped together).
    pub const POLICY_LEN: usize = Self::HEAD_LEN + D;
    /// Number of parameters.
    pub const LEN: usize = Self::POLICY_LEN + <ValueNet as F32Pod>::LEN;

    /// Orthogonal init (gain sqrt 2; both output layers [`OUTPUT_GAIN`]), std `init_std`,
    /// head first, from one seeded RNG.
    pub fn init(seed: u64, init_std: f32) -> Self {
        let mut rng = FirmwareRng::seed_from_u64(seed ^ 0x4144_5648_4541_4400 ^ D as u64);
        let mut m = Self::zeroed();
        let p = m.parts_mut();
        init_mlp(p.head, OUTPUT_GAIN, &mut rng);
        p.std.fill(init_std);
        init_mlp(p.value, OUTPUT_GAIN, &mut rng);
        m
    }

    /// The head network.
    pub fn head(&self) -> &HeadNet<D> {
        match HeadNet::<D>::from_flat(&self.flat[..Self::HEAD_LEN]) {
            Some(h) => h,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The std.
    pub fn std(&self) -> &[f32; D] {
        match <[f32; D]>::from_flat(&self.flat[Self::HEAD_LEN..Self::POLICY_LEN]) {
            Some(s) => s,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The value function.
    pub fn value(&self) -> &ValueNet {
        match ValueNet::from_flat(&self.flat[Self::POLICY_LEN..]) {
            Some(v) => v,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// All three parts, mutably.
    pub fn parts_mut(&mut self) -> HeadPartsMut<'_, D> {
        let (head, rest) = self.flat.split_at_mut(Self::HEAD_LEN);
        let (std, value) = rest.split_at_mut(D);
        match (
            HeadNet::<D>::from_flat_mut(head),
            <[f32; D]>::from_flat_mut(std),
            ValueNet::from_flat_mut(value),
        ) {
            (Some(head), Some(std), Some(value)) => HeadPartsMut { head, std, value },
            _ => unreachable!("length fixed at construction"),
        }
    }

    /// Floors every std at `min`.
    pub fn floor_std(&mut self, min: f32) {
        self.parts_mut().std.iter_mut().for_each(|s| *s = s.max(min));
    }

    /// The head's mean at a clean normalised state (the head reads it as is).
    pub fn mean(&self, s: &[f32; OBS_DIM], trace: &mut HeadTrace) -> [f32; D] {
        let mut y = [0.0f32; D];
        self.head().forward(s, trace, &mut y);
        y
    }

    /// `V(s) = scale * v(s)` at a clean normalised state (return units).
    pub fn value_of(&self, s: &[f32; OBS_DIM], scale: f32) -> f32 {
        let mut tr = firmware::mlp::Trace::<VALUE_HIDDEN, 2>::default();
        let mut v = [0.0f32; 1];
        self.value().forward(s, &mut tr, &mut v);
        scale * v[0]
    }

    /// The head's weights-image body: identity normaliser (the head reads the
    /// victim-normalised state), output offset 0 and scale 1 (unused), the trained std.
    pub fn head_body(&self) -> Params<HeadBody<D>> {
        let mut p = Params::<HeadBody<D>>::zeroed();
        let b = p.get_mut();
        b.obs_var = [1.0; OBS_DIM];
        b.out_scale = [1.0; D];
        b.out_std = *self.std();
        b.net.clone_from(self.head());
        p
    }
}
