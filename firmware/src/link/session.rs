//! A whole session on the firmware's side of the link: [`run_session`] receives the
//! weights images ([`Loader`]), then runs the controller node ([`Node`]) on them until the
//! host closes the link, on whichever policy arrived (a fixed victim image or an imported
//! policy's shaped image). The board's `pil` program, its no-panic proof and the host's
//! `host-sim serve` all run this one function, each on its own transport and timer.
//!
//! The board sizes its policy buffer from the part's memory with [`policy_capacity`]; the
//! host computes the same figure from the same function and its own table of parts (and
//! reads it back from `Hello`'s `Ack`), so a policy that does not fit is refused before
//! any byte is sent.

use super::node::{LoadedPolicy, Loader, Node, PolicyError, PolicyFormat, Timer};
use super::server::{Served, Server, Transport};
use crate::attack::star::MaskBody;
use crate::image::{self, ImageBody, ImageError};
use crate::imported::ImportError;
use crate::policy::{BodyError, ControlPolicy};

/// RAM the board's `pil` program needs besides its two weights buffers with the fixed
/// victim (bytes): the link server (its decoder and reply cache, 3 KiB), the controller node
/// and the stack of the deepest tick. Checked against the board's own measurement, static
/// RAM plus stack peak after every attack of the tables, by `tests/tests/pil.rs` (on the
/// Cortex-M4F: 3 204 + 34 888 bytes).
pub const PROGRAM_RAM: usize = 48 * 1024;

/// The same with an imported policy (bytes): its node keeps the network's 16 KiB workspace
/// and input map (28 KiB in all), and the attacks' gradient passes keep more workspaces on
/// the stack (on the Cortex-M55 with the legged_gym fixture, every attack of the tables:
/// 3 204 + 82 648 bytes, `tests/tests/pil.rs`).
pub const IMPORTED_RAM: usize = 96 * 1024;

/// The policy buffer a part with `sram_bytes` of RAM gives the `pil` program: what is left
/// after STAR's mask buffer ([`MaskBody::IMAGE_LEN`]) and [`PROGRAM_RAM`] (0 if nothing is).
pub const fn policy_capacity(sram_bytes: usize) -> usize {
    sram_bytes.saturating_sub(MaskBody::IMAGE_LEN).saturating_sub(PROGRAM_RAM)
}

/// The largest policy image of `format` a part with `sram_bytes` of RAM holds with the
/// program it needs: [`policy_capacity`] for the fixed victim; for an imported policy, the
/// SRAM less the mask buffer and [`IMPORTED_RAM`] (its controller's larger stack).
pub const fn policy_room(format: PolicyFormat, sram_bytes: usize) -> usize {
    room_in(format, policy_capacity(sram_bytes))
}

/// The largest policy image of `format` a policy buffer of `capacity` bytes may take: all
/// of it for the fixed victim; for an imported policy, less the extra RAM its controller
/// needs over the victim's ([`IMPORTED_RAM`] - [`PROGRAM_RAM`]), which the buffer's size
/// (from [`policy_capacity`]) did not set aside. `Commit` refuses a larger one.
pub const fn room_in(format: PolicyFormat, capacity: usize) -> usize {
    match format {
        PolicyFormat::Fixed => capacity,
        PolicyFormat::Imported => capacity.saturating_sub(IMPORTED_RAM - PROGRAM_RAM),
    }
}

/// How a session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionEnd {
    /// The host closed the link (the transport read or wrote nothing more).
    Closed,
    /// A committed image failed to parse. The loader checks both on `Commit`, so only a
    /// loader that let a bad image through gets here.
    ImageRejected(ImageError),
    /// The victim network failed the controller's checks (`Policy::new`).
    VictimRejected(BodyError),
    /// The imported policy failed the controller's checks (`ImportedPolicy::new`).
    ImportedRejected(ImportError),
}

/// Serves one session on `transport` with `server`: the policy image into `policy_buf`
/// (a victim image or an imported policy's, up to the buffer's length; `Hello` reports it),
/// STAR's mask into `mask_buf` if the host sends one, then every request on the controller
/// node, timed by `timer`, until the link closes.
pub fn run_session<T: Transport, C: Timer>(
    server: &mut Server,
    transport: &mut T,
    policy_buf: &mut [u8],
    mask_buf: &mut [u8],
    timer: C,
) -> SessionEnd {
    let capacity = policy_buf.len();
    let mut loader = Loader::new(policy_buf, mask_buf);
    while !loader.committed() {
        if server.serve(transport, &mut loader) == Served::Closed {
            return SessionEnd::Closed;
        }
    }
    let (policy, mask) = loader.into_images();
    let mask = match mask.map(image::parse::<MaskBody>) {
        None => None,
        Some(Ok(m)) => Some(m.body),
        Some(Err(e)) => return SessionEnd::ImageRejected(e),
    };
    match LoadedPolicy::parse(policy) {
        Ok(LoadedPolicy::Fixed(p)) => serve(server, transport, p, mask, timer, capacity),
        Ok(LoadedPolicy::Imported(p)) => serve(server, transport, p, mask, timer, capacity),
        Err(PolicyError::Image(e)) => SessionEnd::ImageRejected(e),
        Err(PolicyError::Victim(e)) => SessionEnd::VictimRejected(e),
        Err(PolicyError::Imported(e)) => SessionEnd::ImportedRejected(e),
    }
}

/// Every request on a node of `policy` until the link closes. Not inlined: each policy's
/// node (an imported one's is about 28 KiB) lives in its own frame, only while it runs,
/// rather than both in the caller's.
#[inline(never)]
fn serve<T: Transport, C: Timer, P: ControlPolicy + Clone>(
    server: &mut Server,
    transport: &mut T,
    policy: P,
    mask: Option<&MaskBody>,
    timer: C,
    capacity: usize,
) -> SessionEnd {
    let mut node = Node::with_policy(policy, mask, timer);
    node.set_capacity(capacity);
    while server.serve(transport, &mut node) == Served::Replied {}
    SessionEnd::Closed
}
