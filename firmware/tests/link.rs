//! The PIL link on the host: a whole session through the firmware's server (images loaded
//! chunk by chunk, episodes begun and reset, sensor frames answered) gives the same
//! torques and control outputs, bit for bit, as calling `Controller::step` directly; every
//! kind of bad frame is answered with its NAK and counted, leaves the controller untouched,
//! and never panics; timing-aware mode delays or drops targets by the modelled latency.

use std::collections::VecDeque;

use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, AttackSpec, Budget};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_mask, random_observation, random_victim};
use firmware::image::{self, Aligned, ImageBody, RobotId};
use firmware::link::frame::{encode, Decoded, Decoder, MAX_FRAME};
use firmware::link::msg::*;
use firmware::link::node::{Loader, NoTimer, Node, Timer};
use firmware::link::server::{Served, Server, Transport};
use firmware::obs::{Observation, OBS_DIM};
use firmware::pd::PdGains;
use firmware::pod::F32Pod;
use firmware::policy::{Policy, VictimBody};
use firmware::rng::FirmwareRng;
use proptest::prelude::*;

#[derive(Default)]
struct Pipe {
    input: VecDeque<u8>,
    output: Vec<u8>,
}

impl Transport for Pipe {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        let n = buf.len().min(self.input.len());
        for b in buf.iter_mut().take(n) {
            *b = self.input.pop_front().unwrap();
        }
        n
    }
    fn write(&mut self, bytes: &[u8]) -> bool {
        self.output.extend_from_slice(bytes);
        true
    }
}

#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
enum Rx {
    Ack(u32, AckMsg),
    Command(u32, CommandMsg),
    Nak(u32, NakMsg),
}

fn decode_all(bytes: &[u8]) -> Vec<Rx> {
    let mut d = Decoder::new();
    let mut rest = bytes;
    let mut out = Vec::new();
    loop {
        let n = d.push(rest);
        rest = &rest[n..];
        while let Some(x) = d.next_frame() {
            let Decoded::Frame(f) = x else { panic!("bad reply frame {x:?}") };
            out.push(match MsgType::from_u8(f.kind) {
                Some(MsgType::Ack) => Rx::Ack(f.seq, AckMsg::decode(f.payload).unwrap()),
                Some(MsgType::Command) => Rx::Command(f.seq, CommandMsg::decode(f.payload).unwrap()),
                Some(MsgType::Nak) => Rx::Nak(f.seq, NakMsg::decode(f.payload).unwrap()),
                other => panic!("unexpected reply type {other:?}"),
            });
        }
        if rest.is_empty() {
            return out;
        }
    }
}

fn frame(kind: MsgType, seq: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; MAX_FRAME];
    let n = encode(kind as u8, seq, payload, &mut out).unwrap();
    out.truncate(n);
    out
}

/// Feeds `bytes` and serves until the input runs dry; returns the replies.
fn exchange(server: &mut Server, h: &mut impl firmware::link::server::Handler, bytes: &[u8]) -> Vec<Rx> {
    let mut pipe = Pipe { input: bytes.iter().copied().collect(), output: Vec::new() };
    while server.serve(&mut pipe, h) == Served::Replied {}
    decode_all(&pipe.output)
}

struct Images {
    victim: Box<Aligned<[u8; VictimBody::IMAGE_LEN]>>,
    mask: Box<Aligned<[u8; MaskBody::IMAGE_LEN]>>,
}

fn images() -> Images {
    let mut v = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut v).unwrap(), &mut FirmwareRng::seed_from_u64(3));
    let mut m = vec![0.0f32; MaskBody::LEN];
    random_mask(MaskBody::from_flat_mut(&mut m).unwrap(), &mut FirmwareRng::seed_from_u64(4));
    let mut victim = Box::new(Aligned([0u8; VictimBody::IMAGE_LEN]));
    image::write(RobotId::Unspecified, VictimBody::from_flat(&v).unwrap(), &mut victim.0).unwrap();
    let mut mask = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
    image::write(RobotId::Unspecified, MaskBody::from_flat(&m).unwrap(), &mut mask.0).unwrap();
    Images { victim, mask }
}

/// The `Load` frames of both images from sequence number `seq` on, and the next number.
fn load_frames(img: &Images, mut seq: u32) -> (Vec<u8>, u32) {
    let mut out = Vec::new();
    for (slot, bytes) in [(ImageSlot::Victim, &img.victim.0[..]), (ImageSlot::Mask, &img.mask.0[..])] {
        for (k, chunk) in bytes.chunks(LOAD_CHUNK).enumerate() {
            let mut p = vec![0u8; LOAD_CHUNK + 8];
            let n = LoadMsg { slot, offset: (k * LOAD_CHUNK) as u32, data: chunk }.encode(&mut p);
            out.extend(frame(MsgType::Load, seq, &p[..n]));
            seq += 1;
        }
    }
    (out, seq)
}

fn gains() -> PdGains {
    PdGains::uniform(80.0, 2.0, 40.0)
}

fn begin(attack: AttackSpec, seed: u64, timing: Option<TimingModel>) -> Vec<u8> {
    let mut p = vec![0u8; BEGIN_LEN];
    BeginMsg { gains: gains(), eps: 0.1, rng_seed: seed, attack, timing }.encode(&mut p);
    p
}

fn sensor(tick: u64, obs: &Observation) -> Vec<u8> {
    let mut p = vec![0u8; SENSOR_LEN];
    SensorMsg { tick, obs: *obs }.encode(&mut p);
    p
}

/// A loaded server and a node on `img`.
fn loaded<'a>(img: &'a mut Images, stage: &mut Server) -> (&'a [u8], Option<&'a [u8]>) {
    let mut loader = Loader::new(&mut img.victim.0, &mut img.mask.0);
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    let seq;
    {
        // Images are copied out of `images()` into the loader's buffers over the link.
        let fresh = images();
        let (load, next) = load_frames(&fresh, 1);
        bytes.extend(load);
        bytes.extend(frame(MsgType::Commit, next, &[]));
        seq = next + 1;
    }
    let replies = exchange(stage, &mut loader, &bytes);
    assert_eq!(replies.len() as u32, seq, "one reply per request");
    match &replies[0] {
        Rx::Ack(0, a) => {
            assert_eq!(a.victim_len as usize, VictimBody::IMAGE_LEN);
            assert_eq!(a.mask_len as usize, MaskBody::IMAGE_LEN);
        }
        other => panic!("{other:?}"),
    }
    assert!(replies.iter().all(|r| matches!(r, Rx::Ack(..))), "{:?}", replies.last());
    assert!(loader.committed());
    loader.into_images()
}

#[test]
fn a_session_over_the_link_matches_the_controller_bit_for_bit() {
    let reference = images();
    for attack in [AttackSpec::None, AttackSpec::Star, AttackSpec::parse("pgd", 10).unwrap()] {
        let mut img = images();
        let mut server = Server::new();
        let (v, m) = loaded(&mut img, &mut server);
        let victim = image::parse::<VictimBody>(v).unwrap().body;
        let mask = image::parse::<MaskBody>(m.unwrap()).unwrap().body;
        let mut node = Node::new(victim, Some(mask), NoTimer).unwrap();
        let mut seq = server.expected_seq();

        // The reference: the controller called directly, as the host's episodes do.
        let rv = image::parse::<VictimBody>(&reference.victim.0).unwrap().body;
        let rm = image::parse::<MaskBody>(&reference.mask.0).unwrap().body;
        let config = ControllerConfig { gains: gains(), ..ControllerConfig::paper(1.0) };
        let mut ctl = Controller::new(Policy::new(rv).unwrap(), config).unwrap();
        let mut atk = AnyAttack::new(attack, Some(rm), StarParams::default()).unwrap();
        let mut rng = FirmwareRng::seed_from_u64(77);
        let budget = Budget::normalised(0.1);

        let r = exchange(&mut server, &mut node, &frame(MsgType::Begin, seq, &begin(attack, 77, None)));
        assert!(matches!(r[..], [Rx::Ack(s, _)] if s == seq), "{r:?}");
        seq += 1;
        let mut obs_rng = FirmwareRng::seed_from_u64(5);
        for episode in 0..2 {
            ctl.reset();
            atk.begin_episode();
            let r = exchange(&mut server, &mut node, &frame(MsgType::Reset, seq, &[]));
            assert!(matches!(r[..], [Rx::Ack(..)]), "{r:?}");
            seq += 1;
            for tick in 0..24u64 {
                let obs = random_observation(&mut obs_rng);
                let want = ctl.step(Tick(tick), &obs, &mut atk, &budget, &mut rng);
                let r = exchange(&mut server, &mut node, &frame(MsgType::Sensor, seq, &sensor(tick, &obs)));
                let [Rx::Command(s, c)] = &r[..] else { panic!("{r:?}") };
                assert_eq!(*s, seq);
                seq += 1;
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&c.torques.0), bits(&want.torques.0), "{attack:?} ep {episode} tick {tick}");
                assert_eq!(c.flags & FLAG_CONTROL != 0, want.control.is_some());
                if let Some(w) = want.control {
                    assert_eq!(bits(&c.action.0), bits(&w.action.0));
                    assert_eq!(bits(&c.targets.0), bits(&w.targets.0));
                    assert_eq!(bits(&c.perturbation.0), bits(&w.perturbation.0));
                }
                assert_eq!(c.flags & FLAG_SAFE, 0);
            }
        }
    }
}

struct Setup {
    server: Server,
    seq: u32,
}

fn running<'a>(img: &'a mut Images, timing: Option<TimingModel>) -> (Setup, Node<'a, 'a, NoTimer>) {
    let mut server = Server::new();
    let (v, m) = loaded(img, &mut server);
    let victim = image::parse::<VictimBody>(v).unwrap().body;
    let mask = image::parse::<MaskBody>(m.unwrap()).unwrap().body;
    let mut node = Node::new(victim, Some(mask), NoTimer).unwrap();
    let seq = server.expected_seq();
    let r =
        exchange(&mut server, &mut node, &frame(MsgType::Begin, seq, &begin(AttackSpec::None, 1, timing)));
    assert!(matches!(r[..], [Rx::Ack(..)]), "{r:?}");
    (Setup { server, seq: seq + 1 }, node)
}

#[test]
fn corrupt_truncated_out_of_order_and_repeated_frames() {
    let mut img = images();
    let (mut s, mut node) = running(&mut img, None);
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(9));
    let good = frame(MsgType::Sensor, s.seq, &sensor(0, &obs));

    // Corrupt: one flipped payload bit. NAK(Crc), the expected number unchanged, damping
    // torques (zero: no good sensor frame yet), counted.
    let mut bad = good.clone();
    bad[20] ^= 0x10;
    let r = exchange(&mut s.server, &mut node, &bad);
    let [Rx::Nak(seq, n)] = &r[..] else { panic!("{r:?}") };
    assert_eq!((*seq, n.reason, n.expected_seq), (s.seq, NakReason::Crc as u8, s.seq));
    assert_eq!(n.stats.crc_errors, 1);
    assert!(n.torques.0.iter().all(|t| *t == 0.0));

    // The retransmission goes through.
    let r = exchange(&mut s.server, &mut node, &good);
    let [Rx::Command(_, first)] = &r[..] else { panic!("{r:?}") };
    assert!(first.flags & FLAG_CONTROL != 0);

    // A repeat of the same frame (the host lost the reply) is answered from the cache.
    let r = exchange(&mut s.server, &mut node, &good);
    let [Rx::Command(_, again)] = &r[..] else { panic!("{r:?}") };
    assert_eq!(again, first, "the same reply, byte for byte");
    assert_eq!(s.server.stats.duplicates, 1);
    s.seq += 1;

    // Out of order: a skipped sequence number. NAK, nothing run, then the right one works.
    let skip = frame(MsgType::Sensor, s.seq + 5, &sensor(1, &obs));
    let r = exchange(&mut s.server, &mut node, &skip);
    let [Rx::Nak(_, n)] = &r[..] else { panic!("{r:?}") };
    assert_eq!((n.reason, n.expected_seq, n.stats.out_of_order), (NakReason::OutOfOrder as u8, s.seq, 1));
    // The fail-safe now damps the last good joint velocities.
    let want: Vec<f32> = obs.joint_vel.iter().map(|qd| (-2.0 * qd).clamp(-40.0, 40.0)).collect();
    assert_eq!(n.torques.0.to_vec(), want);

    // Truncated, then the next frame: NAK(Crc) for the cut frame, then the good one's reply.
    let cut = frame(MsgType::Sensor, s.seq, &sensor(1, &obs));
    let mut bytes = cut[..cut.len() - 30].to_vec();
    bytes.extend(&cut);
    let r = exchange(&mut s.server, &mut node, &bytes);
    assert!(matches!(&r[0], Rx::Nak(_, n) if n.reason == NakReason::Crc as u8), "{r:?}");
    let Rx::Command(seq, c) = r.last().unwrap() else { panic!("{r:?}") };
    assert_eq!((*seq, c.tick), (s.seq, 1));
    s.seq += 1;

    // Noise, an unknown type, a wrong length, a bad version, an oversize header.
    let mut bytes = vec![0x00, 0x13, 0xA5];
    bytes.extend(frame(MsgType::Ack, s.seq, &[]));
    let r = exchange(&mut s.server, &mut node, &bytes);
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::UnknownType as u8), "{r:?}");
    s.seq += 1;
    let r = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &[0; 12]));
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::BadLength as u8), "{r:?}");
    s.seq += 1;
    let mut v = frame(MsgType::Sensor, s.seq, &sensor(2, &obs));
    v[3] = 77;
    let r = exchange(&mut s.server, &mut node, &v);
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::Version as u8), "{r:?}");
    let r = exchange(&mut s.server, &mut node, &[0xA5, 0x5A, 6, 1, 0, 0, 0, 0, 0xFF, 0xFF]);
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::Oversize as u8), "{r:?}");

    // After all that, the controller continues exactly where it was.
    let r = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &sensor(2, &obs)));
    let [Rx::Command(_, c)] = &r[..] else { panic!("{r:?}") };
    assert_eq!(c.flags & FLAG_SAFE, 0);
    let st = c.stats;
    assert_eq!((st.crc_errors, st.header_errors, st.out_of_order, st.duplicates), (2, 2, 1, 1));
    assert_eq!(st.bad_messages, 2);
    assert!(st.skipped_bytes >= 3);
}

#[test]
fn requests_out_of_state_are_refused() {
    let mut img = images();
    let mut server = Server::new();
    let mut loader = Loader::new(&mut img.victim.0, &mut img.mask.0);
    let obs = Observation::from_array(&[0.0; OBS_DIM]);
    let mut bytes = frame(MsgType::Hello, 40, &[]);
    bytes.extend(frame(MsgType::Sensor, 41, &sensor(0, &obs)));
    bytes.extend(frame(MsgType::Commit, 42, &[]));
    let mut p = vec![0u8; 20];
    let n = LoadMsg { slot: ImageSlot::Victim, offset: 64, data: &[1; 8] }.encode(&mut p);
    bytes.extend(frame(MsgType::Load, 43, &p[..n]));
    let r = exchange(&mut server, &mut loader, &bytes);
    let reasons: Vec<_> = r
        .iter()
        .map(|x| match x {
            Rx::Nak(_, n) => (n.reason, n.detail),
            _ => (0, 0),
        })
        .collect();
    assert_eq!(
        reasons,
        vec![
            (0, 0),
            (NakReason::NotReady as u8, MsgType::Sensor as u8),
            (NakReason::BadContent as u8, firmware::link::node::commit_error::VICTIM_INCOMPLETE),
            (NakReason::BadContent as u8, ImageSlot::Victim as u8),
        ]
    );
    assert!(!loader.committed());

    // A corrupted image is refused at Commit.
    let mut fresh = images();
    fresh.victim.0[200] ^= 1;
    let (load, next) = load_frames(&fresh, 44);
    let mut bytes = load;
    bytes.extend(frame(MsgType::Commit, next, &[]));
    let r = exchange(&mut server, &mut loader, &bytes);
    assert!(
        matches!(r.last(), Some(Rx::Nak(_, n)) if n.detail == firmware::link::node::commit_error::VICTIM_REJECTED),
        "{:?}",
        r.last()
    );

    // A sensor frame before Begin, an unknown attack, STAR without a mask.
    let good = images();
    let victim = image::parse::<VictimBody>(&good.victim.0).unwrap().body;
    let mut node = Node::new(victim, None, NoTimer).unwrap();
    let mut server = Server::new();
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    bytes.extend(frame(MsgType::Sensor, 1, &sensor(0, &obs)));
    bytes.extend(frame(MsgType::Reset, 2, &[]));
    bytes.extend(frame(MsgType::Begin, 3, &begin(AttackSpec::Star, 1, None)));
    let mut b = begin(AttackSpec::None, 1, None);
    b[BEGIN_LEN - NAME_LEN] = b'?';
    bytes.extend(frame(MsgType::Begin, 4, &b));
    let r = exchange(&mut server, &mut node, &bytes);
    let reasons: Vec<_> =
        r.iter().skip(1).map(|x| if let Rx::Nak(_, n) = x { n.reason } else { 0 }).collect();
    assert_eq!(
        reasons,
        [NakReason::NotReady, NakReason::NotReady, NakReason::BadContent, NakReason::BadContent]
            .map(|r| r as u8)
    );
}

/// A timer whose every control tick costs `per_control` instructions.
struct FakeTimer {
    clock: u32,
    per_stamp: [u32; 3],
    k: usize,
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

fn timed_run(control_instr: u32, ticks: u64) -> Vec<CommandMsg> {
    let img = images();
    let victim = image::parse::<VictimBody>(&img.victim.0).unwrap().body;
    // stamps: t0 (before control), t1 (after control), t2 (after servo)
    let timer = FakeTimer { clock: 0, per_stamp: [control_instr, 100, 0], k: 0 };
    let mut node = Node::new(victim, None, timer).unwrap();
    let mut server = Server::new();
    let model = TimingModel { cpi_milli: 2100, extra_cycles: 0, cycles_per_step: 420_000 };
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    bytes.extend(frame(MsgType::Begin, 1, &begin(AttackSpec::None, 1, Some(model))));
    let mut obs_rng = FirmwareRng::seed_from_u64(3);
    for t in 0..ticks {
        let mut obs = random_observation(&mut obs_rng);
        obs.joint_vel = [0.0; 12];
        bytes.extend(frame(MsgType::Sensor, 2 + t as u32, &sensor(t, &obs)));
    }
    exchange(&mut server, &mut node, &bytes)
        .into_iter()
        .filter_map(|r| if let Rx::Command(_, c) = r { Some(c) } else { None })
        .collect()
}

#[test]
fn timing_mode_delays_targets_by_the_latency_and_drops_overruns() {
    // 500 000 instructions * 2.1 = 1.05 M cycles = 2.5 physics steps: applied 3 steps later.
    let c = timed_run(500_000, 12);
    assert_eq!(c.len(), 12);
    for (t, m) in c.iter().enumerate() {
        let control = t % 4 == 0;
        assert_eq!(m.flags & FLAG_CONTROL != 0, control);
        assert_eq!(m.flags & FLAG_APPLIED != 0, t % 4 == 3, "tick {t}");
        assert_eq!(m.delay_steps, if control { 3 } else { 0 });
        assert_eq!(m.flags & FLAG_DEADLINE_MISS, 0);
        if control {
            assert_eq!(m.control_instructions, 500_000);
        }
    }
    // Until the first targets latch the servo holds the nominal pose; after, it tracks them:
    // the torques change at tick 3, not at tick 0.
    assert_ne!(c[2].torques, c[3].torques);

    // 2 M instructions = 4.2 M cycles = 25 ms: every control tick misses its deadline, no
    // targets are ever latched (the nominal pose is held), the misses are counted.
    let c = timed_run(2_000_000, 16);
    let misses = c.iter().filter(|m| m.flags & FLAG_DEADLINE_MISS != 0).count();
    assert_eq!(misses, 4);
    assert_eq!(c.last().unwrap().stats.deadline_misses, 4);
    assert!(c.iter().all(|m| m.flags & FLAG_APPLIED == 0 && m.delay_steps == 0));
    assert!(c.iter().all(|m| m.flags & FLAG_SAFE == 0));
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Arbitrary bytes, and arbitrary frames with good CRCs, never panic the server and are
    /// answered (one reply per frame or error, nothing else).
    #[test]
    fn arbitrary_input_never_panics(noise in proptest::collection::vec(any::<u8>(), 0..3000),
                                    kinds in proptest::collection::vec((any::<u8>(), any::<u32>(), proptest::collection::vec(any::<u8>(), 0..300)), 0..12)) {
        let img = images();
        let victim = image::parse::<VictimBody>(&img.victim.0).unwrap().body;
        let mask = image::parse::<MaskBody>(&img.mask.0).unwrap().body;
        let mut node = Node::new(victim, Some(mask), NoTimer).unwrap();
        let mut server = Server::new();
        let mut bytes = frame(MsgType::Hello, 0, &[]);
        bytes.extend(frame(MsgType::Begin, 1, &begin(AttackSpec::Star, 1, None)));
        bytes.extend(&noise);
        for (k, seq, p) in &kinds {
            let mut out = vec![0u8; MAX_FRAME];
            let n = encode(*k, *seq, p, &mut out).unwrap();
            bytes.extend(&out[..n]);
        }
        let mut pipe = Pipe { input: bytes.iter().copied().collect(), output: Vec::new() };
        let mut served = 0;
        while server.serve(&mut pipe, &mut node) == Served::Replied {
            served += 1;
            prop_assert!(served < 10_000);
        }
        let replies = decode_all(&pipe.output);
        prop_assert_eq!(replies.len(), served);
    }
}
