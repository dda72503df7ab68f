//! The firmware's end of the link: [`Server`] reads frames from a [`Transport`], checks
//! them (CRC, version, length, sequence), hands good ones to a [`Handler`] and writes the
//! reply; bad ones are answered with a `Nak` carrying the handler's fail-safe torques.

use super::frame::{encode_with, Decoded, Decoder, FrameError, MAX_FRAME};
use super::msg::{AckMsg, CommandMsg, LinkStats, MsgType, NakMsg, NakReason};
use crate::action::Torques;

/// A byte stream to the host (the board's semihosting console, a UART, a test buffer).
pub trait Transport {
    /// Reads at least one byte into `buf`, waiting if none is there yet; 0 means the link
    /// is closed.
    fn read(&mut self, buf: &mut [u8]) -> usize;
    /// Writes all of `bytes`; false if the link is closed.
    fn write(&mut self, bytes: &[u8]) -> bool;
}

/// What a handler answers.
#[derive(Clone, Copy, Debug, PartialEq)]
// No heap on the MCU: the command lives inline.
#[allow(clippy::large_enum_variant)]
pub enum Reply {
    /// Done.
    Ack(AckMsg),
    /// A sensor frame's commands.
    Command(CommandMsg),
    /// Refused (the reason and a detail byte).
    Nak(NakReason, u8),
}

/// What runs behind the link (the image loader, then the controller node).
pub trait Handler {
    /// Handles a checked, in-sequence request.
    fn handle(&mut self, kind: MsgType, payload: &[u8], stats: &mut LinkStats) -> Reply;
    /// The torques a `Nak` tells the host to apply until a good frame gets through.
    fn fail_safe(&self) -> Torques;
}

/// Whether the link is still up after [`Server::serve`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Served {
    /// One reply was written (to a request or to a bad frame).
    Replied,
    /// The transport closed (the host went away): stop.
    Closed,
}

/// The firmware's link state: decoder, sequence numbers, reply cache, counters.
#[derive(Clone, Debug)]
pub struct Server {
    decoder: Decoder,
    expected: u32,
    last_seq: Option<u32>,
    cache: [u8; MAX_FRAME],
    cache_len: usize,
    /// The counters sent with every `Command` and `Nak`.
    pub stats: LinkStats,
}

impl Default for Server {
    fn default() -> Self {
        Self::new()
    }
}

impl Server {
    /// A server expecting sequence number 0 (a `Hello` resynchronises it at any number).
    pub const fn new() -> Self {
        Self {
            decoder: Decoder::new(),
            expected: 0,
            last_seq: None,
            cache: [0; MAX_FRAME],
            cache_len: 0,
            stats: LinkStats {
                frames_ok: 0,
                crc_errors: 0,
                header_errors: 0,
                bad_messages: 0,
                out_of_order: 0,
                duplicates: 0,
                skipped_bytes: 0,
                deadline_misses: 0,
            },
        }
    }

    /// The sequence number expected next.
    pub fn expected_seq(&self) -> u32 {
        self.expected
    }

    /// Reads until one frame (good or bad) is complete and answers it.
    pub fn serve(&mut self, transport: &mut impl Transport, handler: &mut impl Handler) -> Served {
        loop {
            self.stats.skipped_bytes = self.decoder.skipped;
            let Server { decoder, expected, last_seq, cache, cache_len, stats } = self;
            let reply_len = match decoder.next_frame() {
                None => {
                    let n = transport.read(decoder.space());
                    if n == 0 {
                        return Served::Closed;
                    }
                    decoder.commit(n);
                    continue;
                }
                Some(Decoded::Error(e)) => {
                    match e {
                        FrameError::Crc => stats.crc_errors = stats.crc_errors.saturating_add(1),
                        _ => stats.header_errors = stats.header_errors.saturating_add(1),
                    }
                    let reason = match e {
                        FrameError::Crc => NakReason::Crc,
                        FrameError::Version(_) => NakReason::Version,
                        FrameError::Oversize(_) => NakReason::Oversize,
                    };
                    // A frame-level error: the sequence number is not trustworthy, so the
                    // NAK carries the expected one and the cache is not touched.
                    let nak = nak(reason, 0, *expected, handler.fail_safe(), stats);
                    let mut out = [0u8; 128];
                    let n = write_reply(&Reply::Nak(reason, 0), &nak, *expected, &mut out);
                    return finish(transport, out.get(..n).unwrap_or(&[]));
                }
                Some(Decoded::Frame(f)) => {
                    let (kind, seq) = (f.kind, f.seq);
                    if kind == MsgType::Hello as u8 {
                        *expected = seq;
                        *last_seq = None;
                    }
                    if *last_seq == Some(seq) && *cache_len > 0 {
                        stats.duplicates = stats.duplicates.saturating_add(1);
                        *cache_len
                    } else if seq != *expected {
                        stats.out_of_order = stats.out_of_order.saturating_add(1);
                        let nak = nak(NakReason::OutOfOrder, kind, *expected, handler.fail_safe(), stats);
                        let mut out = [0u8; 128];
                        let n = write_reply(&Reply::Nak(NakReason::OutOfOrder, kind), &nak, seq, &mut out);
                        return finish(transport, out.get(..n).unwrap_or(&[]));
                    } else {
                        stats.frames_ok = stats.frames_ok.saturating_add(1);
                        let reply = match MsgType::from_u8(kind) {
                            Some(
                                t @ (MsgType::Hello
                                | MsgType::Load
                                | MsgType::Commit
                                | MsgType::Begin
                                | MsgType::Reset
                                | MsgType::Sensor),
                            ) => handler.handle(t, f.payload, stats),
                            _ => Reply::Nak(NakReason::UnknownType, kind),
                        };
                        if let Reply::Nak(..) = reply {
                            stats.bad_messages = stats.bad_messages.saturating_add(1);
                        }
                        *expected = seq.wrapping_add(1);
                        *last_seq = Some(seq);
                        let nak = match reply {
                            Reply::Nak(r, d) => nak(r, d, *expected, handler.fail_safe(), stats),
                            _ => nak(NakReason::Crc, 0, 0, Torques::default(), stats),
                        };
                        *cache_len = write_reply(&reply, &nak, seq, cache);
                        *cache_len
                    }
                }
            };
            return finish(transport, self.cache.get(..reply_len).unwrap_or(&[]));
        }
    }
}

fn nak(reason: NakReason, detail: u8, expected_seq: u32, torques: Torques, stats: &LinkStats) -> NakMsg {
    NakMsg { reason: reason as u8, detail, expected_seq, torques, stats: *stats }
}

fn write_reply(reply: &Reply, nak: &NakMsg, seq: u32, out: &mut [u8]) -> usize {
    let r = match reply {
        Reply::Ack(a) => encode_with(MsgType::Ack as u8, seq, out, |p| a.encode(p)),
        Reply::Command(c) => encode_with(MsgType::Command as u8, seq, out, |p| c.encode(p)),
        Reply::Nak(..) => encode_with(MsgType::Nak as u8, seq, out, |p| nak.encode(p)),
    };
    r.unwrap_or(0)
}

fn finish(transport: &mut impl Transport, bytes: &[u8]) -> Served {
    if transport.write(bytes) {
        Served::Replied
    } else {
        Served::Closed
    }
}
