//! The fuzz targets' bodies, shared by the libFuzzer binaries (`fuzz_targets/*.rs`, through
//! this crate's `src/lib.rs`) and by `firmware/tests/fuzz_corpus.rs`, which replays the
//! committed corpus (`corpus/<target>/`) through them in every `cargo test`. Each target
//! panics only on a broken property (an `assert!`): any other panic is a firmware bug,
//! found with overflow checks on (`cargo fuzz run --debug-assertions`).
//!
//! - [`image_parse`]: arbitrary bytes as a victim and a mask image, as given and re-signed
//!   (so the checks behind the CRC run); a parsed image writes back to exactly its bytes;
//! - [`frame_decoder`]: arbitrary bytes pushed in chunks (the first byte picks their size);
//!   every event consumes input, the decoder never holds a whole undecoded frame, and every
//!   frame it finds re-encodes to a frame that decodes to the same;
//! - [`messages`]: the first byte picks a message type, the rest is its payload; decoded
//!   messages re-encode to the same bytes (reserved bytes aside), and decode(encode(m)) is m;
//! - [`session`]: the first byte picks the handler (the controller node, with or without a
//!   mask and a timer cost, or the image loader) and the transport's read size, the rest is
//!   the byte stream from the host; the server answers with at most one reply per input
//!   byte, every reply is a well-formed Ack, Command or Nak, and every torque is finite.

use std::sync::OnceLock;

use firmware::attack::star::MaskBody;
use firmware::crc32::crc32;
use firmware::demo::{random_mask, random_victim};
use firmware::image::{self, ImageBody, RobotId, HEADER_LEN};
use firmware::link::frame::{encode, frame_crc, Decoded, Decoder, MAX_FRAME, MAX_PAYLOAD, OVERHEAD};
use firmware::link::msg::{
    fault_code, fault_from_code, AckMsg, BeginMsg, CommandMsg, LoadMsg, MsgType, NakMsg, NakReason,
    SensorMsg, TimingModel, BEGIN_LEN,
};
use firmware::link::node::{Loader, Node, Timer};
use firmware::link::server::{Served, Server, Transport};
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;
use firmware::rng::FirmwareRng;

/// A target: a name (its binary and corpus folder) and its body.
pub type Target = (&'static str, fn(&[u8]));

/// The targets by name, as `scripts/fuzz.sh` and the corpus folders name them.
pub const TARGETS: [Target; 4] = [
    ("image_parse", image_parse),
    ("frame_decoder", frame_decoder),
    ("messages", messages),
    ("session", session),
];

/// A copy of `data` starting 4-byte aligned (the image parser views weights in place).
struct AlignedBytes {
    raw: Vec<u8>,
    off: usize,
    len: usize,
}

impl AlignedBytes {
    fn new(data: &[u8]) -> Self {
        let mut raw = vec![0u8; data.len() + 4];
        let off = raw.as_ptr().align_offset(4).min(3);
        raw[off..off + data.len()].copy_from_slice(data);
        Self { raw, off, len: data.len() }
    }
    fn get(&self) -> &[u8] {
        &self.raw[self.off..self.off + self.len]
    }
    fn get_mut(&mut self) -> &mut [u8] {
        &mut self.raw[self.off..self.off + self.len]
    }
}

fn check_image<B: ImageBody>(bytes: &[u8]) {
    if let Ok(img) = image::parse::<B>(bytes) {
        let mut out = vec![0u8; B::IMAGE_LEN];
        let n = image::write(img.robot, img.body, &mut out).expect("a parsed image can be written");
        assert_eq!(&out[..n], bytes, "parse then write gives back the same bytes");
    }
}

/// `shaped_image::parse` on arbitrary bytes: what parses writes back to the same bytes, and
/// its network runs without a non-finite output.
fn check_shaped(bytes: &[u8]) {
    if let Ok(img) = firmware::shaped_image::parse(bytes) {
        let mut out = vec![0u8; firmware::shaped_image::image_len(&img.parts.shape, &img.parts.layout)];
        let n = firmware::shaped_image::write(img.robot, &img.parts, &mut out)
            .expect("a parsed image can be written");
        assert_eq!(&out[..n], bytes, "parse then write gives back the same bytes");
        let net = img.network().expect("a parsed image's network is valid");
        let mut work = firmware::shaped::Workspace::new();
        let x = vec![0.5f32; img.parts.shape.inputs()];
        let mut y = vec![0.0f32; img.parts.shape.outputs()];
        net.forward(&x, &mut work, &mut y).expect("buffers of the shape's widths");
        // A policy the robot can run (12 outputs): its control step and gradient.
        if let Ok(policy) = firmware::imported::ImportedPolicy::new(&img.parts) {
            let obs = firmware::obs::Observation::default();
            policy.act(&obs, &Default::default(), &mut work).expect("the policy's own buffers");
            policy.obs_gradient(&mut work, &Default::default()).expect("the policy's own buffers");
        }
    }
}

/// `image::parse` on arbitrary bytes, as a victim, a mask and a shaped policy, as given and
/// re-signed.
pub fn image_parse(data: &[u8]) {
    let mut buf = AlignedBytes::new(data);
    check_image::<VictimBody>(buf.get());
    check_image::<MaskBody>(buf.get());
    check_shaped(buf.get());
    if data.len() >= HEADER_LEN + 4 {
        let n = data.len();
        let crc = crc32(&buf.get()[..n - 4]);
        buf.get_mut()[n - 4..].copy_from_slice(&crc.to_le_bytes());
        check_image::<VictimBody>(buf.get());
        check_image::<MaskBody>(buf.get());
        check_shaped(buf.get());
    }
}

/// The streaming frame decoder on arbitrary bytes, fed in chunks of `data[0] + 1` bytes.
pub fn frame_decoder(data: &[u8]) {
    let Some((&first, bytes)) = data.split_first() else { return };
    let step = usize::from(first) + 1;
    let mut d = Decoder::new();
    let (mut rest, mut events) = (bytes, 0usize);
    loop {
        let take = step.min(rest.len());
        let n = d.push(&rest[..take]);
        assert_eq!(n, take, "after next_frame returned None there is room for a frame");
        rest = &rest[n..];
        while let Some(x) = d.next_frame() {
            events += 1;
            assert!(events <= bytes.len(), "every frame or error consumes input");
            if let Decoded::Frame(f) = x {
                let (kind, seq, payload) = (f.kind, f.seq, f.payload.to_vec());
                assert!(payload.len() <= MAX_PAYLOAD);
                let mut out = [0u8; MAX_FRAME];
                let m = encode(kind, seq, &payload, &mut out).expect("a decoded frame re-encodes");
                assert_eq!(m, OVERHEAD + payload.len());
                let crc = u32::from_le_bytes(out[m - 4..m].try_into().unwrap());
                assert_eq!(frame_crc(&out[..m]), Some(crc));
                let mut again = Decoder::new();
                again.push(&out[..m]);
                match again.next_frame() {
                    Some(Decoded::Frame(g)) => {
                        assert_eq!((g.kind, g.seq, g.payload), (kind, seq, &payload[..]))
                    }
                    other => panic!("a re-encoded frame decodes as {other:?}"),
                }
            }
        }
        assert!(d.pending() < MAX_FRAME, "never a whole undecoded frame left in the buffer");
        if rest.is_empty() {
            break;
        }
    }
}

/// Payload bytes with `range` zeroed (reserved bytes a decoder ignores).
fn zeroed(p: &[u8], range: core::ops::Range<usize>) -> Vec<u8> {
    let mut v = p.to_vec();
    v[range].fill(0);
    v
}

/// The message decoders on arbitrary payloads: `data[0]` picks the type.
pub fn messages(data: &[u8]) {
    let Some((&sel, p)) = data.split_first() else { return };
    let mut buf = [0u8; MAX_PAYLOAD + 16];
    if let Some(t) = MsgType::from_u8(sel) {
        assert_eq!(t as u8, sel);
    }
    if let Some(r) = NakReason::from_u8(sel) {
        assert_eq!(r as u8, sel);
    }
    if let Some(f) =
        fault_from_code(sel, u16::from_le_bytes([*p.first().unwrap_or(&0), *p.get(1).unwrap_or(&0)]))
    {
        assert_eq!(fault_from_code(fault_code(Some(f)).0, fault_code(Some(f)).1), Some(f));
    }
    match sel % 8 {
        0 => {
            if let Some(m) = LoadMsg::decode(p) {
                let n = m.encode(&mut buf);
                assert_eq!(&buf[..n], &zeroed(p, 1..4)[..]);
            }
        }
        1 => {
            let checked = BeginMsg::decode_checked(p);
            assert_eq!(checked.is_ok(), BeginMsg::decode(p).is_some());
            match checked {
                Ok(m) => {
                    let n = m.encode(&mut buf);
                    assert_eq!(n, BEGIN_LEN);
                    // Gains, eps, seed, flags, unit and reserved bytes are kept bit for bit, and
                    // the step count of an iterative attack (a single-step one encodes 1).
                    assert_eq!(&buf[..156], &p[..156]);
                    assert_eq!(&buf[160..164], &p[160..164]);
                    if m.attack.steps().is_some() {
                        assert_eq!(&buf[156..160], &p[156..160]);
                    }
                    let e1 = buf[..n].to_vec();
                    let m2 = BeginMsg::decode_checked(&e1).expect("an encoded Begin decodes");
                    let n2 = m2.encode(&mut buf);
                    assert_eq!(&buf[..n2], &e1[..], "decode(encode(m)) encodes the same");
                }
                Err(e) => {
                    use firmware::link::node::begin_error::*;
                    // Only the details a decoder can give: never one the node adds later
                    // (gains, mask, network), so a new refusal needs a name here too.
                    let decoder_details = [
                        MALFORMED,
                        UNKNOWN_ATTACK,
                        ZERO_STEPS,
                        TOO_MANY_STEPS,
                        UNKNOWN_UNIT,
                        BAD_TIMING,
                        BAD_EPS,
                    ];
                    assert!(decoder_details.contains(&e.detail()), "{e:?} has detail {}", e.detail());
                }
            }
        }
        2 => {
            if let Some(m) = SensorMsg::decode(p) {
                let n = m.encode(&mut buf);
                assert_eq!(&buf[..n], p);
            }
        }
        3 => {
            if let Some(m) = CommandMsg::decode(p) {
                let n = m.encode(&mut buf);
                assert_eq!(&buf[..n], p);
            }
        }
        4 => {
            if let Some(m) = NakMsg::decode(p) {
                let n = m.encode(&mut buf);
                assert_eq!(&buf[..n], &zeroed(p, 2..4)[..]);
            }
        }
        5 => {
            if let Some(m) = AckMsg::decode(p) {
                let n = m.encode(&mut buf);
                assert_eq!(&buf[..n], &zeroed(p, 1..4)[..]);
            }
        }
        _ => {
            let mut w = [0u32; 4];
            for (k, c) in p.chunks(4).take(4).enumerate() {
                let mut b = [0u8; 4];
                b[..c.len()].copy_from_slice(c);
                w[k] = u32::from_le_bytes(b);
            }
            let t = TimingModel { cpi_milli: w[0], extra_cycles: w[1], cycles_per_step: w[2] };
            assert!(t.delay_steps(w[3]) >= 1);
        }
    }
}

/// The link's images, built once: the demo victim and mask of `firmware/tests/link.rs`,
/// through the image format as the board gets them (kept in statics: nothing leaks).
fn bodies() -> (&'static VictimBody, &'static MaskBody) {
    static IMAGES: OnceLock<(AlignedBytes, AlignedBytes)> = OnceLock::new();
    static BODIES: OnceLock<(&'static VictimBody, &'static MaskBody)> = OnceLock::new();
    *BODIES.get_or_init(|| {
        let (vi, mi) = IMAGES.get_or_init(|| {
            let mut v = vec![0.0f32; VictimBody::LEN];
            let victim = VictimBody::from_flat_mut(&mut v).unwrap();
            random_victim(victim, &mut FirmwareRng::seed_from_u64(3));
            let mut m = vec![0.0f32; MaskBody::LEN];
            let mask = MaskBody::from_flat_mut(&mut m).unwrap();
            random_mask(mask, &mut FirmwareRng::seed_from_u64(4));
            let mut vi = vec![0u8; VictimBody::IMAGE_LEN];
            image::write(RobotId::Unspecified, &*victim, &mut vi).unwrap();
            let mut mi = vec![0u8; MaskBody::IMAGE_LEN];
            image::write(RobotId::Unspecified, &*mask, &mut mi).unwrap();
            (AlignedBytes::new(&vi), AlignedBytes::new(&mi))
        });
        (image::parse::<VictimBody>(vi.get()).unwrap().body, image::parse::<MaskBody>(mi.get()).unwrap().body)
    })
}

/// A byte stream from the host, read in chunks of at most `chunk` bytes.
struct Pipe<'a> {
    input: &'a [u8],
    chunk: usize,
    output: Vec<u8>,
}

impl Transport for Pipe<'_> {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        let n = buf.len().min(self.input.len()).min(self.chunk);
        buf[..n].copy_from_slice(&self.input[..n]);
        self.input = &self.input[n..];
        n
    }
    fn write(&mut self, bytes: &[u8]) -> bool {
        self.output.extend_from_slice(bytes);
        true
    }
}

/// A timer whose every control tick costs `control` instructions and every servo tick 100
/// (the fuzz sessions and the timing test of `firmware/tests/link.rs`).
pub struct FakeTimer {
    clock: u32,
    per_stamp: [u32; 3],
    k: usize,
}

impl FakeTimer {
    /// Control ticks of `control` instructions.
    pub fn new(control: u32) -> Self {
        Self { clock: 0, per_stamp: [control, 100, 0], k: 0 }
    }
}

impl Timer for FakeTimer {
    fn stamp(&mut self) -> u32 {
        let t = self.clock;
        self.clock = self.clock.wrapping_add(self.per_stamp[self.k % 3]);
        self.k += 1;
        t
    }
    fn instructions(&self, from: u32, to: u32) -> u32 {
        to.wrapping_sub(from)
    }
}

/// Timer costs the selector byte's bits 2-3 pick (instructions per control tick).
pub const TIMER_COSTS: [u32; 4] = [0, 500_000, 2_000_000, 150_000];

/// The selector byte of a [`session`] input: `loader` (else the node), `no_mask`, the
/// timer cost index (into [`TIMER_COSTS`]) and the read size in units of 37 bytes (0: all).
pub const fn session_selector(loader: bool, no_mask: bool, timer: u8, read: u8) -> u8 {
    (loader as u8) | ((no_mask as u8) << 1) | ((timer & 3) << 2) | ((read & 15) << 4)
}

/// Checks the server's replies: well-formed frames of the firmware's types with finite
/// torques, one per `serve` that replied. Returns how many Acks, Commands and Naks.
fn check_replies(out: &[u8], served: usize) -> [usize; 3] {
    let mut counts = [0usize; 3];
    let mut d = Decoder::new();
    let (mut rest, mut replies) = (out, 0usize);
    loop {
        let n = d.push(rest);
        rest = &rest[n..];
        while let Some(x) = d.next_frame() {
            let Decoded::Frame(f) = x else { panic!("the firmware wrote a bad frame: {x:?}") };
            replies += 1;
            let finite = |t: &[f32]| t.iter().all(|v| v.is_finite());
            match MsgType::from_u8(f.kind) {
                Some(MsgType::Ack) => {
                    assert!(AckMsg::decode(f.payload).is_some());
                    counts[0] += 1;
                }
                Some(MsgType::Command) => {
                    counts[1] += 1;
                    let c = CommandMsg::decode(f.payload).expect("a Command decodes");
                    assert!(finite(&c.torques.0), "{:?}", c.torques);
                    assert!(c.delay_steps <= 4);
                }
                Some(MsgType::Nak) => {
                    counts[2] += 1;
                    let k = NakMsg::decode(f.payload).expect("a Nak decodes");
                    assert!(NakReason::from_u8(k.reason).is_some());
                    assert!(finite(&k.torques.0), "{:?}", k.torques);
                }
                other => panic!("the firmware replied with type {other:?}"),
            }
        }
        if rest.is_empty() {
            break;
        }
    }
    assert_eq!(replies, served, "one reply per serve");
    counts
}

/// A whole session: `data[0]` (see [`session_selector`]) picks the handler and transport,
/// the rest is what the host sends.
pub fn session(data: &[u8]) {
    session_replies(data);
}

/// [`session`], returning how many Acks, Commands and Naks the firmware sent.
pub fn session_replies(data: &[u8]) -> [usize; 3] {
    let Some((&sel, stream)) = data.split_first() else { return [0; 3] };
    let chunk = match usize::from(sel >> 4) {
        0 => usize::MAX,
        k => 37 * k,
    };
    let mut pipe = Pipe { input: stream, chunk, output: Vec::new() };
    let mut server = Server::new();
    let mut served = 0usize;
    if sel & 1 == 0 {
        let (victim, mask) = bodies();
        let cost = TIMER_COSTS[usize::from(sel >> 2) & 3];
        let timer = FakeTimer::new(cost);
        let mut node = Node::new(victim, (sel & 2 == 0).then_some(mask), timer).expect("the demo victim");
        while server.serve(&mut pipe, &mut node) == Served::Replied {
            served += 1;
            assert!(served <= stream.len(), "every reply consumes input");
        }
    } else {
        let mut victim = AlignedBytes::new(&vec![0u8; VictimBody::IMAGE_LEN]);
        let mut mask = AlignedBytes::new(&vec![0u8; MaskBody::IMAGE_LEN]);
        let mut loader = Loader::new(victim.get_mut(), mask.get_mut());
        while server.serve(&mut pipe, &mut loader) == Served::Replied {
            served += 1;
            assert!(served <= stream.len(), "every reply consumes input");
        }
        if loader.committed() {
            let (v, m) = loader.into_images();
            let policy = firmware::link::node::LoadedPolicy::parse(v);
            assert!(policy.is_ok(), "a committed policy (victim or imported) parses: {policy:?}");
            if let Some(m) = m {
                assert!(image::parse::<MaskBody>(m).is_ok(), "a committed mask parses");
            }
        }
    }
    check_replies(&pipe.output, served)
}
