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

use super::node::{LoadedPolicy, Loader, Node, PolicyError, Timer};
use super::server::{Served, Server, Transport};
use crate::attack::star::MaskBody;
use crate::image::{self, ImageBody, ImageError};
use crate::imported::ImportError;
use crate::policy::{BodyError, ControlPolicy};

/// RAM the board's `pil` program needs besides its two weights buffers (bytes): the link
/// server (its decoder and reply cache, about 3 KiB), the controller node (about 22 KiB
/// with an imported policy: the network's 16 KiB workspace, its input map and normaliser)
/// and the stack of the deepest tick (the attacks' gradient passes). Checked against the
/// board's own measurement, static RAM plus stack peak, by `tests/tests/pil.rs`.
pub const PROGRAM_RAM: usize = 48 * 1024;

/// The policy buffer a part with `sram_bytes` of RAM gives the `pil` program: what is left
/// after STAR's mask buffer ([`MaskBody::IMAGE_LEN`]) and [`PROGRAM_RAM`] (0 if nothing is).
pub const fn policy_capacity(sram_bytes: usize) -> usize {
    sram_bytes.saturating_sub(MaskBody::IMAGE_LEN).saturating_sub(PROGRAM_RAM)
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
        Ok(LoadedPolicy::Fixed(p)) => serve(server, transport, Node::with_policy(p, mask, timer), capacity),
        Ok(LoadedPolicy::Imported(p)) => {
            serve(server, transport, Node::with_policy(p, mask, timer), capacity)
        }
        Err(PolicyError::Image(e)) => SessionEnd::ImageRejected(e),
        Err(PolicyError::Victim(e)) => SessionEnd::VictimRejected(e),
        Err(PolicyError::Imported(e)) => SessionEnd::ImportedRejected(e),
    }
}

/// Every request on `node` until the link closes.
fn serve<T: Transport, C: Timer, P: ControlPolicy + Clone>(
    server: &mut Server,
    transport: &mut T,
    node: Node<'_, '_, C, P>,
    capacity: usize,
) -> SessionEnd {
    let mut node = node.with_capacity(capacity);
    while server.serve(transport, &mut node) == Served::Replied {}
    SessionEnd::Closed
}
