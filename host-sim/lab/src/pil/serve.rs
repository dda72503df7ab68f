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
use firmware::policy::VictimBody;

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
/// victim network is rejected (the board program's exit codes 3 and 4).
pub fn run() -> Result<()> {
    let mut victim_buf = Box::new(Aligned([0u8; VictimBody::IMAGE_LEN]));
    let mut mask_buf = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
    let mut link = Stdio { input: std::io::stdin(), output: std::io::stdout() };
    let mut server = Box::new(Server::new());
    match run_session(&mut server, &mut link, &mut victim_buf.0, &mut mask_buf.0, NoTimer) {
        SessionEnd::Closed => Ok(()),
        SessionEnd::ImageRejected(e) => bail!("an image sent over the link does not parse: {e:?}"),
        SessionEnd::VictimRejected(e) => bail!("the victim network sent over the link is unusable: {e:?}"),
    }
}
