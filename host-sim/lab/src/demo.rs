//! The demo job: what the firmware does on one control period, on a deterministic random
//! victim (until trained victims ship, this stands in for the attack evaluation).

use std::fmt::Write as _;

use firmware::attack::{Budget, NoAttack};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_observation, random_victim, victim_digest};
use firmware::image::{ImageBody, RobotId};
use firmware::obs::LegLayout;
use firmware::policy::{Policy, VictimBody, VictimNet};
use firmware::rng::FirmwareRng;

use crate::image_io::{encode, ImageBytes};
use crate::params::Params;

/// Runs the demo and returns the report text.
pub fn run(seed: u64, control_ticks: u32) -> anyhow::Result<String> {
    let mut body = Params::<VictimBody>::zeroed();
    random_victim(body.get_mut(), &mut FirmwareRng::seed_from_u64(seed));
    // Round-trip through the weights image, as a deployment would.
    let img = ImageBytes::from_bytes(&encode(RobotId::Unspecified, body.get()), "<demo victim>");
    let image = img.parse::<VictimBody>()?;
    let policy = Policy::new(image.body).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut ctl =
        Controller::new(policy, ControllerConfig::paper(80.0)).map_err(|e| anyhow::anyhow!("{e:?}"))?;

    let mut r = String::new();
    writeln!(r, "star-firmware demo (random victim, seed {seed}; no trained weights yet)")?;
    writeln!(
        r,
        "victim 34 -> 128 -> 128 -> 12: {} multiply-accumulates per forward pass, image {} bytes",
        VictimNet::MACS,
        VictimBody::IMAGE_LEN
    )?;
    let mut rng = FirmwareRng::seed_from_u64(seed ^ 0x5eed);
    let obs = random_observation(&mut rng);
    let layout = LegLayout::ANYMAL;
    let budget = Budget::normalised(0.0);
    for t in 0..u64::from(control_ticks) * 4 {
        let out = ctl.step(Tick(t), &obs, &mut NoAttack, &budget, &mut rng);
        if let Some(c) = out.control {
            writeln!(r, "\ncontrol tick at servo tick {t} ({:.1} ms):", t as f64 * 2.5)?;
            writeln!(r, "  {:<16} {:>9} {:>9} {:>9}", "joint", "q (rad)", "target", "tau (Nm)")?;
            for j in 0..12 {
                let label = layout.describe(4 + j).map(|d| d.to_string()).unwrap_or_default();
                let label = label.trim_end_matches(" angle");
                writeln!(
                    r,
                    "  {label:<16} {:>9.4} {:>9.4} {:>9.3}",
                    obs.joint_pos[j], c.targets.0[j], out.torques.0[j]
                )?;
            }
        }
    }
    let s = ctl.status();
    writeln!(
        r,
        "\nstatus: {:?}, {} servo ticks, {} control ticks, {} saturated",
        s.mode, s.servo_ticks, s.control_ticks, s.saturated_ticks
    )?;
    let digest = victim_digest(image.body, 42, 1000).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    writeln!(r, "parity digest (1000 inputs, seed 42): {digest:#018x}")?;
    Ok(r)
}
