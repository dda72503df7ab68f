//! # star-firmware
//!
//! The `no_std`, allocation-free controller firmware of a quadruped robot under adversarial
//! sensor perturbations (the STAR paper, arXiv 2503.20613):
//!
//! - [`obs`]: the 34-value observation, its groups and labels; [`action`]: actions, targets,
//!   torques;
//! - [`mlp`]: fixed-size perceptrons with input and parameter gradients;
//! - [`policy`]: the victim (normalisation, 34 -> 128 -> 128 -> 12 network, action scaling);
//! - [`image`]: the weights image format (parsed in place, CRC-checked);
//! - [`pd`], [`safety`], [`controller`]: the PD + feedforward loop, fail-safe checks and the
//!   100 Hz / 400 Hz controller with time passed in;
//! - [`attack`]: the observation attacks; [`rng`]: the seeded generator;
//! - [`digest`], [`demo`]: output digests and deterministic random networks for parity checks.
//!
//! All math is plain `f32` with `libm` for transcendental functions and no fused
//! multiply-add, so the host and a Cortex-M4F build compute the same bits.
#![no_std]
#![deny(unsafe_code)]
#![warn(missing_docs)]
// Index loops over fixed-size arrays mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod action;
pub mod attack;
pub mod controller;
pub mod crc32;
pub mod demo;
pub mod digest;
pub mod image;
pub mod mlp;
pub mod obs;
pub mod pd;
pub mod pod;
pub mod policy;
pub mod replay;
pub mod rng;
pub mod safety;
