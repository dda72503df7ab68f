//! `host-sim serve`: the firmware's controller behind the PIL link (`firmware/LINK.md`) on
//! this process's stdin and stdout, built for this machine. It is the board's `pil`
//! program without the board: the same [`run_session`] (loader, node and server), so a plant in
//! any simulator drives exactly the controller that `run`, `pil` and the MCU run (attack,
//! victim, safety checks, servo), by writing sensor frames and applying the torques of the
//! replies. `host-sim pil --native` is such a plant (rapier); `benches/peer/firmware_link.py`
//! is a client in Python (MuJoCo).
//!
//! Nothing but frames is written to stdout (logs go to stderr). There is no instruction
//! counter here, so every reply's instruction counts are 0 (`host-sim pil` refuses
//! `--timing` with `--native`). It ends when stdin closes.

use std::io::{Read, Write};

use anyhow::{bail, Result};
use firmware::attack::star::MaskBody;
use firmware::image::{Aligned, ImageBody};
use firmware::link::node::NoTimer;
use firmware::link::server::{Server, Transport};
use firmware::link::session::{run_session, SessionEnd};

/// The policy buffer of `serve` (bytes): 8 MiB, more than the largest imported policy the
/// firmware's shapes allow (6 layers of 512 x 512, 6.3 MB), so any policy `import` writes
/// fits; there is no part whose memory would bound it.
pub const SERVE_POLICY_BYTES: usize = 8 << 20;

/// Stdin and stdout as the link's byte stream.
struct Stdio {
    input: std::io::Stdin,
    output: std::io::Stdout,
}

impl Transport for Stdio {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        loop {
            match self.input.lock().read(buf) {
                Ok(n) => return n,
                // A signal during the wait is not the end of the link: read again.
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                // Any other error reads as a closed link: there is no one left to answer.
                Err(_) => return 0,
            }
        }
    }

    fn write(&mut self, bytes: &[u8]) -> bool {
        let mut out = self.output.lock();
        out.write_all(bytes).and_then(|()| out.flush()).is_ok()
    }
}

/// Serves the link until stdin closes. Errors: the loaded images do not parse, or the
/// victim network or imported policy is rejected (the board program's exit codes 3, 4, 5).
pub fn run() -> Result<()> {
    // A 4-byte aligned view of a zeroed byte buffer (the parsers view weights in place).
    let mut policy_raw = vec![0u8; SERVE_POLICY_BYTES + 3];
    let at = policy_raw.as_ptr().align_offset(4).min(3);
    let policy_buf = &mut policy_raw[at..at + SERVE_POLICY_BYTES];
    let mut mask_buf = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
    let mut link = Stdio { input: std::io::stdin(), output: std::io::stdout() };
    let mut server = Box::new(Server::new());
    match run_session(&mut server, &mut link, policy_buf, &mut mask_buf.0, NoTimer) {
        SessionEnd::Closed => Ok(()),
        SessionEnd::ImageRejected(e) => bail!("an image sent over the link does not parse: {e:?}"),
        SessionEnd::VictimRejected(e) => bail!("the victim network sent over the link is unusable: {e:?}"),
        SessionEnd::ImportedRejected(e) => bail!("the imported policy sent over the link is unusable: {e}"),
    }
}
