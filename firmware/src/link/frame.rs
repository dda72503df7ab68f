//! Framing: sync bytes, header, payload, CRC-32; [`encode`] and the streaming [`Decoder`].
//!
//! ```text
//! offset  size  field
//! 0       2     sync 0xA5 0x5A
//! 2       1     message type (see `msg::MsgType`)
//! 3       1     protocol version (VERSION)
//! 4       4     sequence number (u32 LE)
//! 8       2     payload length n (u16 LE, <= MAX_PAYLOAD)
//! 10      n     payload
//! 10+n    4     CRC-32 (crc32 module) over bytes 2 .. 10+n (everything but sync and CRC)
//! ```

use crate::crc32::crc32;

/// The two sync bytes every frame starts with.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// Protocol version carried in every header; frames of any other version are refused
/// (`FrameError::Version`). 2: `Begin` carries the budget unit (a reserved byte in 1, so a
/// version-1 firmware would have read a raw-unit budget as a normalised one). 3: the
/// policy slot takes an imported policy's shaped image as well as the victim's, and
/// `Hello`'s `Ack` reports the policy buffer's capacity where 2 gave the victim image's
/// length (a version-2 host would have uploaded a victim into any buffer it named).
pub const VERSION: u8 = 3;
/// Header bytes (sync, type, version, sequence number, length).
pub const HEADER_LEN: usize = 10;
/// Largest payload (a weights chunk: 8 bytes of placement + 1024 data bytes); a header
/// declaring more is refused (`FrameError::Oversize`) before any byte of it is buffered.
pub const MAX_PAYLOAD: usize = 1032;
/// Header + payload + CRC.
pub const OVERHEAD: usize = HEADER_LEN + 4;
/// Largest frame.
pub const MAX_FRAME: usize = OVERHEAD + MAX_PAYLOAD;

/// Why bytes on the link were not a frame. Every error drops at least one byte, so a
/// receiver always makes progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// The CRC did not match: a corrupt frame, or a truncated one whose missing bytes were
    /// taken from the frame that followed it.
    Crc,
    /// A header with an unknown protocol version.
    Version(u8),
    /// A header declaring a payload over [`MAX_PAYLOAD`].
    Oversize(u16),
}

impl FrameError {
    /// Wire code (NAK reason).
    pub const fn code(self) -> u8 {
        match self {
            FrameError::Crc => 1,
            FrameError::Version(_) => 2,
            FrameError::Oversize(_) => 3,
        }
    }
}

/// A received frame, viewed in the decoder's buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Message type byte.
    pub kind: u8,
    /// Sequence number.
    pub seq: u32,
    /// Payload bytes.
    pub payload: &'a [u8],
}

/// Writes a frame of `kind`, `seq` and `payload` into `out`; returns its length, or `None`
/// when the payload is too long or `out` too short.
pub fn encode(kind: u8, seq: u32, payload: &[u8], out: &mut [u8]) -> Option<usize> {
    let n = payload.len();
    if n > MAX_PAYLOAD || out.len() < OVERHEAD + n {
        return None;
    }
    out.get_mut(HEADER_LEN..HEADER_LEN + n)?.copy_from_slice(payload);
    seal(kind, seq, n, out)
}

/// Writes a frame whose payload is produced in place by `fill` (given the payload area,
/// returns the payload length); returns the frame length.
pub fn encode_with(
    kind: u8,
    seq: u32,
    out: &mut [u8],
    fill: impl FnOnce(&mut [u8]) -> usize,
) -> Option<usize> {
    let end = out.len().saturating_sub(4).min(HEADER_LEN + MAX_PAYLOAD);
    let area = out.get_mut(HEADER_LEN..end)?;
    let cap = area.len();
    let n = fill(area).min(cap);
    seal(kind, seq, n, out)
}

/// Writes the header and the CRC around the `n` payload bytes already in place after the
/// header; returns the frame length, or `None` when `out` is too short.
fn seal(kind: u8, seq: u32, n: usize, out: &mut [u8]) -> Option<usize> {
    let total = OVERHEAD + n;
    let out = out.get_mut(..total)?;
    let (header, rest) = out.split_at_mut(HEADER_LEN);
    let (body, crc) = rest.split_at_mut(n);
    header[0] = SYNC[0];
    header[1] = SYNC[1];
    header[2] = kind;
    header[3] = VERSION;
    header[4..8].copy_from_slice(&seq.to_le_bytes());
    header[8..10].copy_from_slice(&(n as u16).to_le_bytes());
    let c = crc_of(header, body);
    crc.copy_from_slice(&c.to_le_bytes());
    Some(total)
}

/// CRC over the header after the sync bytes, then the payload (the crc32 module's CRC-32,
/// computed over the concatenation without copying it).
fn crc_of(header: &[u8], payload: &[u8]) -> u32 {
    let h = header.get(2..HEADER_LEN).unwrap_or(&[]);
    crate::crc32::crc32_update(crate::crc32::crc32_update(!0, h), payload) ^ !0
}

/// What [`Decoder::next_frame`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Decoded<'a> {
    /// A whole, checked frame.
    Frame(Frame<'a>),
    /// Bytes that were not a frame (dropped; the decoder hunts for the next sync).
    Error(FrameError),
}

/// A streaming frame decoder over a fixed buffer (no allocation): push bytes with
/// [`Decoder::push`] (or write into [`Decoder::space`] and [`Decoder::commit`]), then
/// call [`Decoder::next_frame`] until it returns `None`. Bytes before a sync pattern are skipped
/// (and counted); after a bad frame the bytes it held are searched again from its second
/// byte, so a good frame that a truncated one swallowed is still found. A frame still
/// incomplete when a whole, checked frame has arrived after its start is taken as cut short
/// and reported ([`FrameError::Crc`]) at once, so the frames after a truncated one are
/// answered without waiting for its declared length. (A payload that itself holds a whole
/// frame of this protocol, CRC included, would be cut there if it arrived in pieces.)
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; 2 * MAX_FRAME],
    start: usize,
    end: usize,
    /// Bytes skipped while hunting for a sync pattern.
    pub skipped: u32,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// An empty decoder.
    pub const fn new() -> Self {
        Self { buf: [0; 2 * MAX_FRAME], start: 0, end: 0, skipped: 0 }
    }

    /// Bytes buffered and not yet decoded.
    pub fn pending(&self) -> usize {
        self.end.saturating_sub(self.start)
    }

    /// Drops everything buffered.
    pub fn clear(&mut self) {
        self.start = 0;
        self.end = 0;
    }

    /// Free space to read into (at least [`MAX_FRAME`] bytes once the previous frame has
    /// been taken); follow with [`Decoder::commit`].
    pub fn space(&mut self) -> &mut [u8] {
        if self.start > 0 {
            // Move the undecoded bytes to the front (a plain loop: no bounds panics; after
            // a whole frame there are few or none).
            let (s, e) = (self.start, self.end);
            let n = e.saturating_sub(s);
            for i in 0..n {
                let b = self.buf.get(s + i).copied().unwrap_or(0);
                if let Some(d) = self.buf.get_mut(i) {
                    *d = b;
                }
            }
            self.end = n.min(self.buf.len());
            self.start = 0;
        }
        let e = self.end.min(self.buf.len());
        &mut self.buf[e..]
    }

    /// Marks `n` bytes written into [`Decoder::space`] as received.
    pub fn commit(&mut self, n: usize) {
        self.end = self.end.saturating_add(n).min(self.buf.len());
    }

    /// Appends as many of `bytes` as fit (at least [`MAX_FRAME`] after [`Decoder::next_frame`]
    /// has returned `None`); returns how many were taken.
    pub fn push(&mut self, bytes: &[u8]) -> usize {
        let space = self.space();
        let n = bytes.len().min(space.len());
        space[..n].copy_from_slice(&bytes[..n]);
        self.commit(n);
        n
    }

    /// The next frame or error in the buffered bytes; `None` when more bytes are needed.
    pub fn next_frame(&mut self) -> Option<Decoded<'_>> {
        loop {
            let (s, e) = (self.start, self.end);
            let Some(avail) = self.buf.get(s..e) else {
                self.clear();
                return None;
            };
            // Hunt for the sync pattern.
            match avail {
                [] => return None,
                [a] if *a == SYNC[0] => return None,
                [a, b, ..] if *a == SYNC[0] && *b == SYNC[1] => {}
                _ => {
                    self.start = s + 1;
                    self.skipped = self.skipped.saturating_add(1);
                    continue;
                }
            }
            if avail.len() < HEADER_LEN {
                return None;
            }
            let version = avail[3];
            let n = u16::from_le_bytes([avail[8], avail[9]]);
            if version != VERSION {
                self.start = s + 1;
                return Some(Decoded::Error(FrameError::Version(version)));
            }
            if usize::from(n) > MAX_PAYLOAD {
                self.start = s + 1;
                return Some(Decoded::Error(FrameError::Oversize(n)));
            }
            let total = OVERHEAD + usize::from(n);
            let Some(frame) = avail.get(..total) else {
                // Incomplete. A whole, checked frame later in the buffered bytes means this
                // one was cut short and its length field reaches into the frames after it:
                // end it now, rather than swallow good frames until `n` more bytes arrive.
                let later = (2..avail.len()).find(|&k| avail.get(k..).is_some_and(whole_frame_at))?;
                self.start = s + later;
                return Some(Decoded::Error(FrameError::Crc));
            };
            let (header, rest) = frame.split_at(HEADER_LEN);
            let (payload, crc) = rest.split_at(usize::from(n));
            let stored = match crc {
                [a, b, c, d] => u32::from_le_bytes([*a, *b, *c, *d]),
                _ => 0,
            };
            if stored != crc_of(header, payload) {
                self.start = s + 1;
                return Some(Decoded::Error(FrameError::Crc));
            }
            self.start = s + total;
            let seq = u32::from_le_bytes([header[4], header[5], header[6], header[7]]);
            let kind = header[2];
            let body = self.buf.get(s + HEADER_LEN..s + HEADER_LEN + usize::from(n)).unwrap_or(&[]);
            return Some(Decoded::Frame(Frame { kind, seq, payload: body }));
        }
    }
}

/// Whether `bytes` begin with a whole frame of this version whose CRC checks.
fn whole_frame_at(bytes: &[u8]) -> bool {
    let Some(&[a, b, _, version, _, _, _, _, n0, n1]) = bytes.get(..HEADER_LEN) else {
        return false;
    };
    let n = usize::from(u16::from_le_bytes([n0, n1]));
    if [a, b] != SYNC || version != VERSION || n > MAX_PAYLOAD {
        return false;
    }
    let Some((header, rest)) = bytes.get(..OVERHEAD + n).and_then(|f| f.split_at_checked(HEADER_LEN)) else {
        return false;
    };
    let Some((payload, crc)) = rest.split_at_checked(n) else {
        return false;
    };
    crc == crc_of(header, payload).to_le_bytes()
}

/// CRC-32 of a whole frame's checked bytes (for tests and tools): header after sync, payload.
pub fn frame_crc(frame: &[u8]) -> Option<u32> {
    let n = usize::from(u16::from_le_bytes([*frame.get(8)?, *frame.get(9)?]));
    let body = frame.get(2..HEADER_LEN + n)?;
    Some(crc32(body))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(kind: u8, seq: u32, payload: &[u8]) -> ([u8; MAX_FRAME], usize) {
        let mut out = [0u8; MAX_FRAME];
        let n = encode(kind, seq, payload, &mut out).unwrap();
        (out, n)
    }

    type Found = ([(u8, u32, usize); 8], [Option<FrameError>; 8], usize, usize);

    fn frames(d: &mut Decoder) -> Found {
        let mut ok = [(0, 0, 0); 8];
        let mut err = [None; 8];
        let (mut i, mut j) = (0, 0);
        while let Some(x) = d.next_frame() {
            match x {
                Decoded::Frame(f) => {
                    ok[i] = (f.kind, f.seq, f.payload.len());
                    i += 1;
                }
                Decoded::Error(e) => {
                    err[j] = Some(e);
                    j += 1;
                }
            }
        }
        (ok, err, i, j)
    }

    #[test]
    fn round_trip_and_crc_matches_the_crc32_module() {
        let (f, n) = frame(7, 0xDEAD_BEEF, b"hello");
        assert_eq!(n, OVERHEAD + 5);
        assert_eq!(u32::from_le_bytes(f[n - 4..n].try_into().unwrap()), frame_crc(&f[..n]).unwrap());
        let mut d = Decoder::new();
        d.push(&f[..n]);
        match d.next_frame() {
            Some(Decoded::Frame(fr)) => {
                assert_eq!((fr.kind, fr.seq, fr.payload), (7, 0xDEAD_BEEF, &b"hello"[..]));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(d.next_frame(), None);
        assert_eq!(d.pending(), 0);
    }

    #[test]
    fn byte_by_byte_and_noise_between_frames() {
        let (a, na) = frame(1, 1, &[1, 2, 3]);
        let (b, nb) = frame(2, 2, &[]);
        let mut d = Decoder::new();
        let mut got = 0;
        for byte in [0x00u8, 0xA5, 0x11].iter().chain(&a[..na]).chain(&[0x5Au8, 0xA5]).chain(&b[..nb]) {
            d.push(&[*byte]);
            while let Some(x) = d.next_frame() {
                assert!(matches!(x, Decoded::Frame(_)), "{x:?}");
                got += 1;
            }
        }
        assert_eq!(got, 2);
        assert_eq!(d.skipped, 5);
    }

    #[test]
    fn every_single_bit_flip_is_detected() {
        let (f, n) = frame(3, 9, &[0x10, 0x20, 0x30, 0x40]);
        for byte in 0..n {
            for bit in 0..8 {
                let mut g = f;
                g[byte] ^= 1 << bit;
                let mut d = Decoder::new();
                d.push(&g[..n]);
                let (_, _, ok, _) = frames(&mut d);
                assert_eq!(ok, 0, "flip of byte {byte} bit {bit} was accepted");
            }
        }
    }

    #[test]
    fn truncated_frame_then_a_good_one_is_an_error_then_the_good_frame() {
        let (a, na) = frame(1, 1, &[7; 40]);
        let (b, nb) = frame(1, 2, &[8; 40]);
        let mut d = Decoder::new();
        d.push(&a[..na - 10]);
        assert_eq!(d.next_frame(), None, "waits for the rest");
        d.push(&b[..nb]);
        let (ok, err, i, j) = frames(&mut d);
        assert_eq!(i, 1);
        assert_eq!(ok[0], (1, 2, 40));
        assert!(j >= 1 && err[0] == Some(FrameError::Crc));
    }

    #[test]
    fn a_cut_frame_with_a_long_length_does_not_hold_back_the_frames_after_it() {
        let (a, _) = frame(1, 1, &[7; 1000]);
        let (b, nb) = frame(1, 2, &[8; 40]);
        let mut d = Decoder::new();
        d.push(&a[..30]);
        assert_eq!(d.next_frame(), None, "waits for the rest");
        d.push(&b[..nb - 1]);
        assert_eq!(d.next_frame(), None, "the next frame is not whole yet");
        d.push(&b[nb - 1..nb]);
        let (ok, err, i, j) = frames(&mut d);
        assert_eq!((i, j), (1, 1), "one error for the cut frame, then the good one");
        assert_eq!((ok[0], err[0]), ((1, 2, 40), Some(FrameError::Crc)));
        assert_eq!(d.pending(), 0);
    }

    #[test]
    fn a_long_frame_arriving_a_byte_at_a_time_is_never_cut() {
        // Its payload holds sync pairs and a header-like run, but no whole frame.
        let mut payload = [0u8; 1000];
        for (i, p) in payload.iter_mut().enumerate() {
            *p = [0xA5, 0x5A, 1, VERSION, 0, 0, 0, 0, 4, 0][i % 10];
        }
        let (a, na) = frame(3, 9, &payload);
        let mut d = Decoder::new();
        let mut got = 0;
        for byte in &a[..na] {
            d.push(&[*byte]);
            while let Some(x) = d.next_frame() {
                assert!(matches!(x, Decoded::Frame(f) if f.seq == 9 && f.payload == &payload[..]), "{x:?}");
                got += 1;
            }
        }
        assert_eq!(got, 1);
    }

    #[test]
    fn bad_version_and_oversize_headers() {
        let (mut f, n) = frame(1, 1, &[1]);
        f[3] = 9;
        let mut d = Decoder::new();
        d.push(&f[..n]);
        assert_eq!(d.next_frame(), Some(Decoded::Error(FrameError::Version(9))));
        let mut hdr = [0xA5, 0x5A, 1, VERSION, 0, 0, 0, 0, 0, 0];
        hdr[8..10].copy_from_slice(&(MAX_PAYLOAD as u16 + 1).to_le_bytes());
        let mut d = Decoder::new();
        d.push(&hdr);
        assert_eq!(d.next_frame(), Some(Decoded::Error(FrameError::Oversize(MAX_PAYLOAD as u16 + 1))));
        assert_eq!(d.next_frame(), None);
    }

    #[test]
    fn oversize_payload_is_not_encoded_and_garbage_never_panics() {
        let mut out = [0u8; MAX_FRAME + 8];
        assert_eq!(encode(1, 1, &[0; MAX_PAYLOAD + 1], &mut out), None);
        assert_eq!(encode(1, 1, &[0; 4], &mut [0u8; 10]), None);
        let mut d = Decoder::new();
        let mut x = 12345u32;
        for _ in 0..20_000 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            // Many sync pairs so headers with random lengths come up.
            let b = if x.is_multiple_of(5) {
                0xA5
            } else if x % 5 == 1 {
                0x5A
            } else {
                (x >> 16) as u8
            };
            d.push(&[b]);
            while d.next_frame().is_some() {}
        }
    }
}
