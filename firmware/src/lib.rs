//! # star-firmware
//!
//! The `no_std`, allocation-free controller firmware of a quadruped robot under adversarial
//! sensor perturbations (the STAR paper, arXiv 2503.20613):
//!
//! - [`obs`]: the 34-value observation, its groups and labels; [`action`]: actions, targets,
//!   torques;
//! - [`kernel`]: the dense inner loops (assembly groups of eight on a Cortex-M);
//!   [`mlp`]: fixed-size perceptrons with input and parameter gradients; [`shaped`]: the
//!   same for shapes read at run time (imported policies), within fixed bounds, and
//!   [`shaped_image`] their weights image (format version 2);
//! - [`policy`]: the victim (normalisation, 34 -> 128 -> 128 -> 12 network, action scaling);
//! - [`image`]: the weights image format (parsed in place, CRC-checked);
//! - [`pd`], [`safety`], [`controller`]: the PD loop, fail-safe checks and the
//!   100 Hz / 400 Hz controller with time passed in; [`monitor`]: the sensor-consistency
//!   monitor its control tick can run (off by default);
//! - [`attack`]: the observation attacks; [`rng`]: the seeded generator;
//! - [`certify`]: certified bounds of the actions and joint targets over a budget box
//!   (interval bounds and a CROWN-style linear relaxation);
//! - [`digest`], [`demo`]: output digests and deterministic random networks for parity checks;
//! - [`link`]: the processor-in-the-loop protocol (frames, messages, the firmware's server).
//!
//! All math is plain `f32` with `libm` for transcendental functions (the Gaussian sampler's
//! cosine reproduces `libm::cosf` in single precision) and no fused multiply-add, so the
//! host and a Cortex-M4F build compute the same bits.
//!
//! ```
//! use firmware::attack::{Budget, NoAttack};
//! use firmware::controller::{Controller, ControllerConfig, Tick};
//! use firmware::demo::{random_observation, random_victim};
//! use firmware::pod::F32Pod;
//! use firmware::policy::{Policy, VictimBody};
//! use firmware::rng::FirmwareRng;
//!
//! // A 90 KB network never goes on the stack: here it lives in a Vec (on the MCU, in flash).
//! let mut storage = vec![0.0f32; VictimBody::LEN];
//! let body = VictimBody::from_flat_mut(&mut storage).unwrap();
//! random_victim(body, &mut FirmwareRng::seed_from_u64(1));
//! let policy = Policy::new(body).unwrap();
//! let mut controller = Controller::new(policy, ControllerConfig::paper(80.0)).unwrap();
//!
//! let mut rng = FirmwareRng::seed_from_u64(2);
//! let obs = random_observation(&mut rng);
//! // Tick 0 is a control tick (100 Hz) and a servo tick (400 Hz).
//! let out = controller.step(Tick(0), &obs, &mut NoAttack, &Budget::normalised(0.1), &mut rng);
//! assert!(out.control.is_some());
//! assert!(out.torques.0.iter().all(|t| t.is_finite() && t.abs() <= 80.0));
//! ```
#![no_std]
#![deny(unsafe_code)]
#![warn(missing_docs)]
// Index loops over fixed-size arrays mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod action;
pub mod attack;
pub mod certify;
pub mod controller;
pub mod crc32;
pub mod demo;
pub mod digest;
pub mod image;
pub mod imported;
pub mod kernel;
pub mod layout;
pub mod link;
pub mod mlp;
pub mod monitor;
pub mod obs;
pub mod pd;
pub mod pod;
pub mod policy;
pub mod replay;
pub mod rng;
pub mod safety;
pub mod shaped;
pub mod shaped_image;
