//! The processor-in-the-loop link: a framed binary protocol between the host simulator
//! (physics) and the firmware (controller) running on the MCU, here the Cortex-M4F under
//! QEMU. No allocation, no panics; the same code encodes and decodes on both sides.
//!
//! - [`frame`]: `A5 5A | type | version | seq u32 | len u16 | payload | CRC-32`, the CRC
//!   (the [`crate::crc32`] module) over everything after the sync bytes; a streaming decoder
//!   that skips noise, rejects bad versions, lengths and CRCs, and after a bad frame
//!   searches the bytes it held again, so a frame swallowed by a truncated one is found;
//! - [`msg`]: the messages. Host to firmware: `Hello`, `Load` (weights image chunks),
//!   `Commit`, `Begin` (an episode: gains, budget and its unit, attack, RNG seed, timing model), `Reset`
//!   (after a fall), `Sensor` (tick + the 34-value observation, every physics step).
//!   Firmware to host: `Ack`, `Command` (torques, the control tick's action, targets and
//!   perturbation, mode and fault, measured instructions, counters), `Nak`;
//! - [`server`]: the firmware's loop: stop-and-wait, every request answered exactly once.
//!   A frame that fails its checks (CRC, version, length) is answered with a `Nak` naming
//!   the reason and carrying the fail-safe torques (damping only on the last good joint
//!   velocities); so is a request with a wrong sequence number (neither the expected one
//!   nor a repeat of the last, which is answered again from the reply cache, so a host may
//!   retransmit freely) or content that cannot be used. Every case is counted
//!   ([`msg::LinkStats`], sent with every `Command` and `Nak`); the controller's state is
//!   untouched by a refused frame, so a retransmission continues bit for bit;
//! - [`node`]: the handlers: [`node::Loader`] (images into caller buffers, checked with
//!   `image::parse` on `Commit`), then [`node::Node`] (the controller, and timing-aware
//!   mode: a control tick's targets latch after its modelled latency, or never when it
//!   overruns the period);
//! - [`session`]: [`session::run_session`], the loader then the node on one transport: what
//!   the board's `pil` program, its no-panic proof and `host-sim serve` each run.
//!
//! Every count that crosses the link is bounded where it is received (payload and chunk
//! lengths, attack steps `attack::MAX_ATTACK_STEPS`, name length, sensor ticks
//! `msg::MAX_TICK`, the timing model) and no arithmetic on a received value can overflow.
//!
//! The full description, with byte offsets and the bounds, is `firmware/LINK.md`.

pub mod frame;
pub mod msg;
pub mod node;
pub mod server;
pub mod session;
