//! A whole session on the firmware's side of the link: [`run_session`] receives the
//! weights images ([`Loader`]), then runs the controller node ([`Node`]) on them until the
//! host closes the link. The board's `pil` program, its no-panic proof and the host's
//! `host-sim serve` all run this one function, each on its own transport and timer.

use super::node::{Loader, Node, Timer};
use super::server::{Served, Server, Transport};
use crate::attack::star::MaskBody;
use crate::image::{self, ImageError};
use crate::policy::{BodyError, VictimBody};

/// How a session ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionEnd {
    /// The host closed the link (the transport read or wrote nothing more).
    Closed,
    /// A committed image failed `image::parse`. The loader checks both on `Commit`, so
    /// only a loader that let a bad image through gets here.
    ImageRejected(ImageError),
    /// The victim network failed the controller's checks (`Policy::new`).
    VictimRejected(BodyError),
}

/// Serves one session on `transport` with `server`: the victim image into `victim_buf`
/// (and STAR's mask into `mask_buf`, if the host sends one), then every request on the
/// controller node, timed by `timer`, until the link closes.
pub fn run_session<T: Transport, C: Timer>(
    server: &mut Server,
    transport: &mut T,
    victim_buf: &mut [u8],
    mask_buf: &mut [u8],
    timer: C,
) -> SessionEnd {
    let mut loader = Loader::new(victim_buf, mask_buf);
    while !loader.committed() {
        if server.serve(transport, &mut loader) == Served::Closed {
            return SessionEnd::Closed;
        }
    }
    let (victim, mask) = loader.into_images();
    let victim = match image::parse::<VictimBody>(victim) {
        Ok(v) => v.body,
        Err(e) => return SessionEnd::ImageRejected(e),
    };
    let mask = match mask.map(image::parse::<MaskBody>) {
        None => None,
        Some(Ok(m)) => Some(m.body),
        Some(Err(e)) => return SessionEnd::ImageRejected(e),
    };
    let mut node = match Node::new(victim, mask, timer) {
        Ok(n) => n,
        Err(e) => return SessionEnd::VictimRejected(e),
    };
    while server.serve(transport, &mut node) == Served::Replied {}
    SessionEnd::Closed
}
