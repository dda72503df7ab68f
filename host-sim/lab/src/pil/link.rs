//! The host's end of the link: [`FirmwareLink`] starts the firmware's controller as a child
//! process (QEMU with the board's `pil` program, [`FirmwareLink::qemu`], or the same
//! controller built for this machine, `host-sim serve`, [`FirmwareLink::native`]), talks
//! the `firmware::link` protocol over its stdin/stdout (on the board, the semihosting
//! console), and kills and reaps it when dropped, whatever happened.
//!
//! Stop-and-wait: one request in flight; a reply is matched by its sequence number. A NAK
//! for a frame the firmware could not read (CRC, version, length) or a reply the host could
//! not read is answered by retransmitting the same frame (the firmware answers a repeat
//! from its reply cache, so nothing runs twice), at most [`MAX_RETRIES`] times. No reply
//! within the timeout is a link stall; end of the process's output is the process dying:
//! both are errors
//! ([`PilError`]) naming the cause.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use firmware::link::frame::{encode, Decoded, Decoder, FrameError, MAX_FRAME, VERSION};
use firmware::link::msg::{
    AckMsg, BeginMsg, CommandMsg, ImageSlot, LoadMsg, MsgType, NakMsg, NakReason, SensorMsg, BEGIN_LEN,
    LOAD_CHUNK, SENSOR_LEN,
};
use firmware::obs::Observation;

/// Retransmissions of one request before giving up.
pub const MAX_RETRIES: u32 = 3;

/// Why the PIL harness stopped.
#[derive(Debug, thiserror::Error)]
pub enum PilError {
    /// `qemu-system-arm` is not on PATH.
    #[error(
        "qemu-system-arm is not installed (Debian package qemu-system-arm; run scripts/install-cross.sh)"
    )]
    QemuMissing,
    /// The board image to run does not exist.
    #[error("the board image {} does not exist (install the cross toolchain, scripts/install-cross.sh, so that `pil` builds it, or pass --elf)", .0.display())]
    ImageMissing(PathBuf),
    /// The board program could not be built.
    #[error("building the board program: {0}")]
    Build(String),
    /// QEMU could not be started.
    #[error("starting qemu-system-arm: {0}")]
    Spawn(#[source] std::io::Error),
    /// The native controller (`PROGRAM serve`) could not be started.
    #[error("starting the native controller `{} serve`: {source}", .program.display())]
    SpawnNative {
        /// The program.
        program: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The link's reader threads could not be started.
    #[error("starting the link's reader threads: {0}")]
    Thread(#[source] std::io::Error),
    /// The firmware's process ended while the link was in use.
    #[error("{process} exited during the run ({status}) while waiting for the answer to {request}{stderr}")]
    FirmwareDied {
        /// Which process: `QEMU` or `host-sim serve`.
        process: &'static str,
        /// Its exit status, or why it is unknown.
        status: String,
        /// The request in flight.
        request: &'static str,
        /// The start of its stderr, if any (with a leading newline).
        stderr: String,
    },
    /// No reply within the timeout.
    #[error("link stall: no answer from the firmware to {request} within {} ms (its process killed)", .timeout.as_millis())]
    Stall {
        /// The request in flight.
        request: &'static str,
        /// The timeout.
        timeout: Duration,
    },
    /// Writing to the firmware's process failed.
    #[error("writing {request} to the firmware: {source}")]
    Write {
        /// The request.
        request: &'static str,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The firmware answered with a NAK that retransmitting cannot fix.
    #[error("the firmware refused {request}: {reason:?} (detail {detail})")]
    Refused {
        /// The request.
        request: &'static str,
        /// The NAK's reason.
        reason: Option<NakReason>,
        /// The NAK's detail byte.
        detail: u8,
    },
    /// A well-formed but unexpected answer.
    #[error("protocol error on {request}: {what}")]
    Protocol {
        /// The request.
        request: &'static str,
        /// What was wrong.
        what: String,
    },
}

/// What the reader thread saw on the firmware process's stdout.
#[derive(Debug)]
pub enum RxEvent {
    /// A checked frame.
    Frame {
        /// Type byte.
        kind: u8,
        /// Sequence number.
        seq: u32,
        /// Payload.
        payload: Vec<u8>,
    },
    /// Bytes that were not a frame.
    Bad(FrameError),
    /// The process's stdout ended.
    Closed,
}

/// A checked reply.
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    /// `Ack`.
    Ack(AckMsg),
    /// `Command`.
    Command(Box<CommandMsg>),
    /// `Nak`.
    Nak(NakMsg),
}

/// The host's link counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HostLinkStats {
    /// Requests sent (first transmissions).
    pub requests: u64,
    /// Retransmissions after a NAK or an unreadable reply.
    pub retransmissions: u64,
    /// Replies to earlier requests (repeats) skipped.
    pub stale_replies: u64,
    /// Bytes from the firmware that were not a frame.
    pub bad_frames: u64,
}

/// How QEMU is started.
#[derive(Clone, Debug)]
pub struct QemuConfig {
    /// The QEMU binary (`qemu-system-arm`, looked up on PATH).
    pub qemu: PathBuf,
    /// The MCU class whose machine and core QEMU emulates (the ELF's build must be its).
    pub mcu: crate::mcu::Mcu,
    /// The board's `pil` ELF.
    pub elf: PathBuf,
    /// Longest wait for any one reply.
    pub timeout: Duration,
    /// Longest wait for QEMU's first reply (it has to start).
    pub startup_timeout: Duration,
}

impl QemuConfig {
    /// `elf` on the M4F with a 5 s reply timeout and 20 s for the start.
    pub fn new(elf: &Path) -> Self {
        Self {
            qemu: "qemu-system-arm".into(),
            mcu: crate::mcu::Mcu::M4f,
            elf: elf.to_path_buf(),
            timeout: Duration::from_secs(5),
            startup_timeout: Duration::from_secs(20),
        }
    }
}

/// A running firmware controller (QEMU with the `pil` program, or `host-sim serve`), and
/// its link.
pub struct FirmwareLink {
    child: Child,
    process: &'static str,
    stdin: Option<ChildStdin>,
    rx: Receiver<RxEvent>,
    stderr: Arc<Mutex<Vec<u8>>>,
    stderr_thread: Option<std::thread::JoinHandle<()>>,
    seq: u32,
    timeout: Duration,
    buf: Vec<u8>,
    policy_capacity: usize,
    /// Host-side counters.
    pub stats: HostLinkStats,
}

impl FirmwareLink {
    /// Starts QEMU (the class's machine, `mps2-an386` for the M4F; `-icount shift=0`,
    /// semihosting console on stdin/stdout) and says `Hello`.
    pub fn qemu(config: &QemuConfig) -> Result<Self, PilError> {
        if !config.elf.is_file() {
            return Err(PilError::ImageMissing(config.elf.clone()));
        }
        let (machine, cpu) = config.mcu.qemu();
        let mut command = Command::new(&config.qemu);
        command
            .args(["-cpu", cpu, "-machine", machine, "-display", "none", "-serial", "none"])
            .args([
                "-monitor",
                "none",
                "-semihosting-config",
                "enable=on,target=native",
                "-icount",
                "shift=0",
            ])
            .arg("-kernel")
            .arg(&config.elf);
        let child = spawn_piped(&mut command).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                PilError::QemuMissing
            } else {
                PilError::Spawn(e)
            }
        })?;
        Self::hello(child, "QEMU", config.startup_timeout, config.timeout)
    }

    /// Starts the controller built for this machine, `program serve` (`program` is a
    /// `host-sim` binary; [`crate::pil::serve`]), and says `Hello`. The same link and
    /// controller as [`FirmwareLink::qemu`], without QEMU: its instruction counts are 0.
    pub fn native(program: &Path, timeout: Duration) -> Result<Self, PilError> {
        let child = spawn_piped(Command::new(program).arg("serve"))
            .map_err(|source| PilError::SpawnNative { program: program.to_path_buf(), source })?;
        Self::hello(child, "host-sim serve", timeout, timeout)
    }

    /// Takes over a freshly started `child`, says `Hello` (waiting up to `startup_timeout`)
    /// and checks the firmware's protocol version.
    fn hello(
        mut child: Child,
        process: &'static str,
        startup_timeout: Duration,
        timeout: Duration,
    ) -> Result<Self, PilError> {
        let (tx, rx) = mpsc::channel();
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let stdout = child.stdout.take();
        let err_pipe = child.stderr.take();
        let stdin = child.stdin.take();
        // From here on, `link`'s Drop kills and reaps the process on every path.
        let mut link = Self {
            child,
            process,
            stdin,
            rx,
            stderr: stderr.clone(),
            stderr_thread: None,
            seq: 0,
            timeout: startup_timeout,
            buf: vec![0; MAX_FRAME],
            policy_capacity: 0,
            stats: HostLinkStats::default(),
        };
        if let Some(out) = stdout {
            std::thread::Builder::new()
                .name("pil-rx".into())
                .spawn(move || reader(out, tx))
                .map_err(PilError::Thread)?;
        }
        if let Some(mut err) = err_pipe {
            link.stderr_thread = Some(
                std::thread::Builder::new()
                    .name("pil-stderr".into())
                    .spawn(move || {
                        let mut chunk = [0u8; 4096];
                        while let Ok(n) = err.read(&mut chunk) {
                            if n == 0 {
                                break;
                            }
                            if let Ok(mut s) = stderr.lock() {
                                s.extend_from_slice(&chunk[..n]);
                            }
                        }
                    })
                    .map_err(PilError::Thread)?,
            );
        }
        let ack = link.expect_ack(MsgType::Hello, &[], "Hello")?;
        if ack.version != u32::from(VERSION) {
            return Err(PilError::Protocol {
                request: "Hello",
                what: format!("firmware speaks protocol version {}, the host {}", ack.version, VERSION),
            });
        }
        link.timeout = timeout;
        link.policy_capacity = ack.policy_len as usize;
        Ok(link)
    }

    /// The largest policy image the firmware holds (bytes; its `Hello`'s answer).
    pub fn policy_capacity(&self) -> usize {
        self.policy_capacity
    }

    /// Closes the link and waits (at most `wait`) for the firmware's process to end on its
    /// own; returns what it wrote to stderr (the board's `pil` program: its stack peak).
    pub fn close(mut self, wait: Duration) -> String {
        drop(self.stdin.take());
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                if let Some(t) = self.stderr_thread.take() {
                    let _ = t.join();
                }
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stderr.lock().map(|s| String::from_utf8_lossy(&s).into_owned()).unwrap_or_default()
    }

    /// The firmware process's id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The sequence number of the next request.
    pub fn seq(&self) -> u32 {
        self.seq
    }

    /// Sets the reply timeout.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// Uploads the policy image (a victim image or an imported policy's shaped image) and
    /// the mask image, and commits them.
    pub fn load_images(&mut self, policy: &[u8], mask: Option<&[u8]>) -> Result<(), PilError> {
        let images = [(ImageSlot::Policy, Some(policy)), (ImageSlot::Mask, mask)];
        let mut payload = vec![0u8; LOAD_CHUNK + 8];
        for (slot, bytes) in images {
            for (k, chunk) in bytes.unwrap_or(&[]).chunks(LOAD_CHUNK).enumerate() {
                let n = LoadMsg { slot, offset: (k * LOAD_CHUNK) as u32, data: chunk }.encode(&mut payload);
                self.expect_ack(MsgType::Load, &payload[..n], "Load")?;
            }
        }
        self.expect_ack(MsgType::Commit, &[], "Commit")?;
        Ok(())
    }

    /// Starts an episode.
    pub fn begin(&mut self, m: &BeginMsg) -> Result<(), PilError> {
        let mut p = [0u8; BEGIN_LEN];
        m.encode(&mut p);
        self.expect_ack(MsgType::Begin, &p, "Begin").map(|_| ())
    }

    /// Restarts controller and attack.
    pub fn reset(&mut self) -> Result<(), PilError> {
        self.expect_ack(MsgType::Reset, &[], "Reset").map(|_| ())
    }

    /// One physics step on the MCU.
    pub fn sensor(&mut self, tick: u64, obs: &Observation) -> Result<CommandMsg, PilError> {
        let mut p = [0u8; SENSOR_LEN];
        SensorMsg { tick, obs: *obs }.encode(&mut p);
        match self.request(MsgType::Sensor as u8, &p, "Sensor")? {
            Reply::Command(c) if c.tick == tick => Ok(*c),
            other => Err(unexpected("Sensor", &other)),
        }
    }

    fn expect_ack(&mut self, kind: MsgType, payload: &[u8], name: &'static str) -> Result<AckMsg, PilError> {
        match self.request(kind as u8, payload, name)? {
            Reply::Ack(a) if a.acked == kind as u8 => Ok(a),
            other => Err(unexpected(name, &other)),
        }
    }

    /// Sends a request (retransmitting on frame-level NAKs) and returns its reply; a NAK
    /// for any other reason is [`PilError::Refused`].
    pub fn request(&mut self, kind: u8, payload: &[u8], name: &'static str) -> Result<Reply, PilError> {
        let seq = self.seq;
        let n = encode(kind, seq, payload, &mut self.buf).ok_or_else(|| PilError::Protocol {
            request: name,
            what: format!("payload of {} bytes is too long", payload.len()),
        })?;
        let frame = self.buf[..n].to_vec();
        self.stats.requests += 1;
        let mut tries = 0;
        loop {
            self.send_raw(&frame, name)?;
            let reply = self.await_reply(seq, name)?;
            let retry = match &reply {
                None => true,
                Some(Reply::Nak(nak)) => matches!(
                    NakReason::from_u8(nak.reason),
                    Some(NakReason::Crc | NakReason::Version | NakReason::Oversize)
                ),
                Some(_) => false,
            };
            if retry && tries < MAX_RETRIES {
                tries += 1;
                self.stats.retransmissions += 1;
                continue;
            }
            self.seq = match &reply {
                // The firmware did not take the frame: continue at the number it expects.
                Some(Reply::Nak(nak)) if nak.reason == NakReason::OutOfOrder as u8 => nak.expected_seq,
                _ => seq.wrapping_add(1),
            };
            return match reply {
                Some(Reply::Nak(nak)) => Err(PilError::Refused {
                    request: name,
                    reason: NakReason::from_u8(nak.reason),
                    detail: nak.detail,
                }),
                Some(r) => Ok(r),
                None => Err(PilError::Protocol { request: name, what: "unreadable replies".into() }),
            };
        }
    }

    /// The reply to `seq` (`None`: an unreadable frame came instead).
    fn await_reply(&mut self, seq: u32, name: &'static str) -> Result<Option<Reply>, PilError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            match self.recv_until(deadline, name)? {
                RxEvent::Frame { kind, seq: s, payload } => {
                    let reply = parse_reply(kind, &payload).ok_or_else(|| PilError::Protocol {
                        request: name,
                        what: format!("bad reply of type {kind:#04x}"),
                    })?;
                    // A frame-level NAK carries the expected number: it answers whatever
                    // we sent last.
                    let frame_nak = matches!(&reply, Reply::Nak(n) if n.expected_seq == seq
                        && matches!(NakReason::from_u8(n.reason), Some(NakReason::Crc | NakReason::Version | NakReason::Oversize)));
                    if s == seq || frame_nak {
                        return Ok(Some(reply));
                    }
                    self.stats.stale_replies += 1;
                }
                RxEvent::Bad(_) => {
                    self.stats.bad_frames += 1;
                    return Ok(None);
                }
                RxEvent::Closed => unreachable!("recv_until turns Closed into an error"),
            }
        }
    }

    /// The next event from the firmware before `deadline`.
    pub fn recv_until(&mut self, deadline: Instant, name: &'static str) -> Result<RxEvent, PilError> {
        let left = deadline.saturating_duration_since(Instant::now());
        match self.rx.recv_timeout(left) {
            Ok(RxEvent::Closed) | Err(RecvTimeoutError::Disconnected) => Err(self.died(name)),
            Ok(ev) => Ok(ev),
            Err(RecvTimeoutError::Timeout) => {
                // The process may have died without its stdout closing yet.
                if let Ok(Some(_)) = self.child.try_wait() {
                    return Err(self.died(name));
                }
                Err(PilError::Stall { request: name, timeout: self.timeout })
            }
        }
    }

    /// Writes raw bytes to the firmware (tests use it for bad frames).
    pub fn send_raw(&mut self, bytes: &[u8], name: &'static str) -> Result<(), PilError> {
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(PilError::Write { request: name, source: std::io::ErrorKind::BrokenPipe.into() });
        };
        match stdin.write_all(bytes).and_then(|()| stdin.flush()) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(self.died(name)),
            Err(source) => Err(PilError::Write { request: name, source }),
        }
    }

    /// Skips the sequence number `n` ahead (tests: out-of-order frames).
    pub fn set_seq(&mut self, seq: u32) {
        self.seq = seq;
    }

    fn died(&mut self, request: &'static str) -> PilError {
        // Give the process a moment to finish exiting, then collect its status and stderr.
        let mut status = None;
        for _ in 0..50 {
            if let Ok(Some(s)) = self.child.try_wait() {
                status = Some(s);
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        if status.is_some() {
            // The process is gone, so its stderr is closed: the reader thread ends.
            if let Some(t) = self.stderr_thread.take() {
                let _ = t.join();
            }
        }
        let stderr = self.stderr.lock().map(|s| String::from_utf8_lossy(&s).into_owned()).unwrap_or_default();
        // The first lines name the cause (QEMU's register dump may follow).
        let tail: String =
            stderr.lines().filter(|l| !l.trim().is_empty()).take(2).collect::<Vec<_>>().join("\n");
        PilError::FirmwareDied {
            process: self.process,
            status: status.map_or_else(|| "still running, output closed".into(), |s| s.to_string()),
            request,
            stderr: if tail.is_empty() { String::new() } else { format!("\n{tail}") },
        }
    }
}

impl Drop for FirmwareLink {
    /// Kills the process and waits for it: no orphan, whatever the link's state.
    fn drop(&mut self) {
        drop(self.stdin.take());
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn unexpected(request: &'static str, reply: &Reply) -> PilError {
    PilError::Protocol { request, what: format!("unexpected reply {reply:?}") }
}

/// `command` started with piped stdin, stdout and stderr.
fn spawn_piped(command: &mut Command) -> std::io::Result<Child> {
    command.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn()
}

/// Parses a reply frame's payload by type.
pub fn parse_reply(kind: u8, payload: &[u8]) -> Option<Reply> {
    match MsgType::from_u8(kind)? {
        MsgType::Ack => AckMsg::decode(payload).map(Reply::Ack),
        MsgType::Command => CommandMsg::decode(payload).map(|c| Reply::Command(Box::new(c))),
        MsgType::Nak => NakMsg::decode(payload).map(Reply::Nak),
        _ => None,
    }
}

/// The reader thread: the firmware process's stdout through the firmware crate's decoder.
fn reader(mut out: impl Read, tx: mpsc::Sender<RxEvent>) {
    let mut d = Decoder::new();
    loop {
        let n = match out.read(d.space()) {
            Ok(0) | Err(_) => {
                let _ = tx.send(RxEvent::Closed);
                return;
            }
            Ok(n) => n,
        };
        d.commit(n);
        while let Some(x) = d.next_frame() {
            let ev = match x {
                Decoded::Frame(f) => RxEvent::Frame { kind: f.kind, seq: f.seq, payload: f.payload.to_vec() },
                Decoded::Error(e) => RxEvent::Bad(e),
            };
            if tx.send(ev).is_err() {
                return;
            }
        }
    }
}
