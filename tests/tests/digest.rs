//! Golden digest of the victim pipeline on a fixed random network and 1000 fixed inputs.
//! The same value must come out of the Cortex-M build (host/MCU parity); a change here
//! means the firmware's arithmetic changed: re-bless only on purpose, with the reason in the
//! commit message.

use firmware::demo::{random_victim, victim_digest};
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;
use firmware::rng::FirmwareRng;

/// Digest of `victim_digest(random_victim(seed 3), seed 42, 1000)`.
const GOLDEN: u64 = 0x88304ce26f61b138;

#[test]
fn victim_pipeline_digest_is_stable() {
    let mut flat = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(3));
    let body = VictimBody::from_flat(&flat).unwrap();
    let d = victim_digest(body, 42, 1000).unwrap();
    assert_eq!(d, victim_digest(body, 42, 1000).unwrap(), "same seed, same bits");
    assert_ne!(d, victim_digest(body, 43, 1000).unwrap(), "the digest sees the inputs");
    assert_eq!(d, GOLDEN, "digest {d:#018x}");
}
