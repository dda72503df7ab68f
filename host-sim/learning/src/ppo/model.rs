//! The trained parameters as one flat vector (so Adam and gradient clipping see them all):
//! `[actor (the firmware's VictimNet) | action std (12, network output units) | critic]`.

use firmware::mlp::Mlp;
use firmware::obs::{NUM_JOINTS, OBS_DIM};
use firmware::pod::F32Pod;
use firmware::policy::VictimNet;
use firmware::rng::FirmwareRng;

use super::orthogonal::{init_mlp, GAIN};

/// The critic: 34 -> 128 -> 128 -> 1, LeakyReLU (raisimGymTorch `value_net [128, 128]`).
pub type CriticNet = Mlp<OBS_DIM, 128, 1, 1>;

const ACTOR_LEN: usize = <VictimNet as F32Pod>::LEN;
const STD_LEN: usize = NUM_JOINTS;
const CRITIC_LEN: usize = <CriticNet as F32Pod>::LEN;

/// Actor, std and critic parameters (or their gradients: same layout).
#[derive(Clone, Debug, PartialEq)]
pub struct ActorCritic {
    flat: Vec<f32>,
}

crate::flat_params!(ActorCritic);

/// Mutable views of the three parts.
pub struct PartsMut<'a> {
    /// The policy network.
    pub actor: &'a mut VictimNet,
    /// The Gaussian std per action dimension.
    pub std: &'a mut [f32; NUM_JOINTS],
    /// The value network.
    pub critic: &'a mut CriticNet,
}

impl ActorCritic {
    /// Number of parameters.
    pub const LEN: usize = ACTOR_LEN + STD_LEN + CRITIC_LEN;

    /// raisimGymTorch's init: orthogonal weights (gain sqrt 2, every layer, output included),
    /// PyTorch default biases, std `init_std`; actor first, then critic, from one seeded RNG.
    pub fn init(seed: u64, init_std: f32) -> Self {
        let mut rng = FirmwareRng::seed_from_u64(seed);
        let mut m = Self::zeroed();
        let p = m.parts_mut();
        init_mlp(p.actor, GAIN, &mut rng);
        p.std.fill(init_std);
        init_mlp(p.critic, GAIN, &mut rng);
        m
    }

    /// Sets every value to 0.
    pub fn clear(&mut self) {
        self.flat.fill(0.0);
    }

    /// The policy network.
    pub fn actor(&self) -> &VictimNet {
        match VictimNet::from_flat(&self.flat[..ACTOR_LEN]) {
            Some(a) => a,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The action std.
    pub fn std(&self) -> &[f32; NUM_JOINTS] {
        match <[f32; NUM_JOINTS]>::from_flat(&self.flat[ACTOR_LEN..ACTOR_LEN + STD_LEN]) {
            Some(s) => s,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// The value network.
    pub fn critic(&self) -> &CriticNet {
        match CriticNet::from_flat(&self.flat[ACTOR_LEN + STD_LEN..]) {
            Some(c) => c,
            None => unreachable!("length fixed at construction"),
        }
    }

    /// All three parts, mutably.
    pub fn parts_mut(&mut self) -> PartsMut<'_> {
        let (actor, rest) = self.flat.split_at_mut(ACTOR_LEN);
        let (std, critic) = rest.split_at_mut(STD_LEN);
        match (
            VictimNet::from_flat_mut(actor),
            <[f32; NUM_JOINTS]>::from_flat_mut(std),
            CriticNet::from_flat_mut(critic),
        ) {
            (Some(actor), Some(std), Some(critic)) => PartsMut { actor, std, critic },
            _ => unreachable!("length fixed at construction"),
        }
    }

    /// Floors every std at `min` (raisimGymTorch's `enforce_minimum_std`).
    pub fn floor_std(&mut self, min: f32) {
        self.parts_mut().std.iter_mut().for_each(|s| *s = s.max(min));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_flat_vector_and_init_is_seeded() {
        assert_eq!(ActorCritic::LEN, 22_540 + 12 + 21_121);
        let a = ActorCritic::init(1, 1.0);
        assert_eq!(a, ActorCritic::init(1, 1.0));
        assert_ne!(a, ActorCritic::init(2, 1.0));
        assert_eq!(a.std(), &[1.0; NUM_JOINTS]);
        assert!(a.flat().iter().all(|v| v.is_finite()));
        let mut b = a.clone();
        b.floor_std(1.5);
        assert_eq!(b.std(), &[1.5; NUM_JOINTS]);
        assert_eq!(b.actor(), a.actor());
        assert_eq!(b.critic(), a.critic());
    }
}
