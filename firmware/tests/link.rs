//! The PIL link on the host: a whole session through the firmware's server (images loaded
//! chunk by chunk, episodes begun and reset, sensor frames answered) gives the same
//! torques and control outputs, bit for bit, as calling `Controller::step` directly; every
//! kind of bad frame is answered with its NAK and counted, leaves the controller untouched,
//! and never panics; timing-aware mode delays or drops targets by the modelled latency.
//!
//! With `STAR_RECORD_CORPUS=<dir>` set, the flows here also write the byte streams they
//! send into `<dir>/session/` and `<dir>/frame_decoder/`: the fuzz targets' seed corpus
//! (`firmware/fuzz/corpus/`, see `scripts/fuzz.sh`).

use std::cell::RefCell;
use std::collections::VecDeque;

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::star::{MaskBody, StarParams};
use firmware::attack::{AnyAttack, AttackSpec, Budget, BudgetUnit, MAX_ATTACK_STEPS, MAX_EPS};
use firmware::controller::{Controller, ControllerConfig, Tick};
use firmware::demo::{random_mask, random_observation, random_victim};
use firmware::image::{self, Aligned, ImageBody, RobotId};
use firmware::link::frame::{encode, Decoded, Decoder, MAX_FRAME, VERSION};
use firmware::link::msg::*;
use firmware::link::node::{begin_error, sensor_error, Loader, NoTimer, Node};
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

#[allow(dead_code)]
#[path = "../fuzz/targets.rs"]
mod fuzz_targets;

thread_local! {
    /// What this test thread has sent through [`exchange`] since the last [`take_sent`].
    static SENT: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
    /// The Acks, Commands and Naks received for them.
    static GOT: RefCell<[usize; 3]> = const { RefCell::new([0; 3]) };
}

/// The bytes sent since the last call (and forgets them and their replies).
fn take_sent() -> (Vec<u8>, [usize; 3]) {
    (SENT.with(|s| std::mem::take(&mut *s.borrow_mut())), GOT.with(|g| std::mem::take(&mut *g.borrow_mut())))
}

/// Puts back what [`take_sent`] took (a test that ran a second session in between).
fn restore_sent((sent, got): (Vec<u8>, [usize; 3])) {
    SENT.with(|s| *s.borrow_mut() = sent);
    GOT.with(|g| *g.borrow_mut() = got);
}

/// With `STAR_RECORD_CORPUS=<dir>`: writes the bytes sent since the last [`take_sent`] as a
/// seed of the `session` fuzz target (after its selector byte, see
/// `fuzz_targets::session_selector`) and of `frame_decoder` (fed 256 bytes at a time).
fn record(name: &str, selector: u8) {
    let (sent, got) = take_sent();
    let Some(dir) = std::env::var_os("STAR_RECORD_CORPUS") else { return };
    // A fresh server expects sequence number 0: a Hello just before the first frame's
    // number resynchronises it, so a stream recorded after the image upload still runs.
    let mut d = Decoder::new();
    d.push(&sent);
    let first = match d.next_frame() {
        Some(Decoded::Frame(f)) => f.seq,
        _ => 0,
    };
    let sent = [frame(MsgType::Hello, first.wrapping_sub(1), &[]), sent].concat();
    assert!(sent.len() <= 16 * 1024, "{name}: keep corpus files small ({} bytes)", sent.len());
    // The session seeds must reach the handlers: replayed in the fuzz harness, they get
    // the replies they got here (and an Ack for the Hello put in front).
    let seed = [&[selector][..], &sent].concat();
    let want = [got[0] + 1, got[1], got[2]];
    assert_eq!(fuzz_targets::session_replies(&seed), want, "{name}: the harness replays it differently");
    // The frame decoder takes the smaller streams (the long ones only repeat sensor frames).
    let targets: &[(&str, u8)] = if sent.len() <= 3000 {
        &[("session", selector), ("frame_decoder", 0xFF)]
    } else {
        &[("session", selector)]
    };
    for &(target, first) in targets {
        let d = std::path::Path::new(&dir).join(target);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(name), [&[first][..], &sent].concat()).unwrap();
    }
}

/// Selector of a node session with the mask (`fuzz_targets::session_selector`).
const NODE: u8 = fuzz_targets::session_selector(false, false, 0, 0);

/// Feeds `bytes` and serves until the input runs dry; returns the replies.
fn exchange(server: &mut Server, h: &mut impl firmware::link::server::Handler, bytes: &[u8]) -> Vec<Rx> {
    SENT.with(|s| s.borrow_mut().extend_from_slice(bytes));
    let mut pipe = Pipe { input: bytes.iter().copied().collect(), output: Vec::new() };
    while server.serve(&mut pipe, h) == Served::Replied {}
    let replies = decode_all(&pipe.output);
    GOT.with(|g| {
        let mut g = g.borrow_mut();
        for r in &replies {
            g[match r {
                Rx::Ack(..) => 0,
                Rx::Command(..) => 1,
                Rx::Nak(..) => 2,
            }] += 1;
        }
    });
    replies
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
fn load_frames(img: &Images, seq: u32) -> (Vec<u8>, u32) {
    load_policy_frames(&img.victim.0, Some(&img.mask.0), seq)
}

fn gains() -> PdGains {
    PdGains::uniform(80.0, 2.0, 40.0)
}

fn begin_msg(attack: AttackSpec, seed: u64, timing: Option<TimingModel>) -> BeginMsg {
    BeginMsg { gains: gains(), eps: 0.1, unit: BudgetUnit::Normalised, rng_seed: seed, attack, timing }
}

fn payload_of(m: &BeginMsg) -> Vec<u8> {
    let mut p = vec![0u8; BEGIN_LEN];
    assert_eq!(m.encode(&mut p), BEGIN_LEN);
    p
}

fn begin(attack: AttackSpec, seed: u64, timing: Option<TimingModel>) -> Vec<u8> {
    payload_of(&begin_msg(attack, seed, timing))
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
            assert_eq!(a.policy_len as usize, VictimBody::IMAGE_LEN);
            assert_eq!(a.mask_len as usize, MaskBody::IMAGE_LEN);
        }
        other => panic!("{other:?}"),
    }
    assert!(replies.iter().all(|r| matches!(r, Rx::Ack(..))), "{:?}", replies.last());
    assert!(loader.committed());
    take_sent(); // ~140 kB of images: not a corpus file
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
        record(&format!("node-{}", attack.name()), NODE);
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

    // Cut short with a long declared length, reaching past the frames after it: the next
    // frame is still answered at once, not after the cut frame's 1,000 bytes (issue 32).
    let long = frame(MsgType::Sensor, s.seq, &[0; 1000]);
    let mut bytes = long[..40].to_vec();
    bytes.extend(frame(MsgType::Sensor, s.seq, &sensor(2, &obs)));
    let r = exchange(&mut s.server, &mut node, &bytes);
    assert!(
        matches!(&r[..], [Rx::Nak(_, n), Rx::Command(seq, c)]
        if n.reason == NakReason::Crc as u8 && *seq == s.seq && c.tick == 2),
        "{r:?}"
    );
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
    let mut v = frame(MsgType::Sensor, s.seq, &sensor(3, &obs));
    v[3] = 77;
    let r = exchange(&mut s.server, &mut node, &v);
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::Version as u8), "{r:?}");
    let r = exchange(&mut s.server, &mut node, &[0xA5, 0x5A, 6, VERSION, 0, 0, 0, 0, 0xFF, 0xFF]);
    assert!(matches!(&r[..], [Rx::Nak(_, n)] if n.reason == NakReason::Oversize as u8), "{r:?}");

    // After all that, the controller continues exactly where it was.
    let r = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &sensor(3, &obs)));
    let [Rx::Command(_, c)] = &r[..] else { panic!("{r:?}") };
    assert_eq!(c.flags & FLAG_SAFE, 0);
    let st = c.stats;
    assert_eq!((st.crc_errors, st.header_errors, st.out_of_order, st.duplicates), (3, 2, 1, 1));
    assert_eq!(st.bad_messages, 2);
    assert!(st.skipped_bytes >= 3);
    record("node-bad-frames", NODE);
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
    let n = LoadMsg { slot: ImageSlot::Policy, offset: 64, data: &[1; 8] }.encode(&mut p);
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
            (NakReason::BadContent as u8, firmware::link::node::commit_error::POLICY_INCOMPLETE),
            (NakReason::BadContent as u8, ImageSlot::Policy as u8),
        ]
    );
    assert!(!loader.committed());
    record("loader-out-of-state", fuzz_targets::session_selector(true, false, 0, 0));

    // A corrupted image is refused at Commit.
    let mut fresh = images();
    fresh.victim.0[200] ^= 1;
    let (load, next) = load_frames(&fresh, 44);
    let mut bytes = load;
    bytes.extend(frame(MsgType::Commit, next, &[]));
    let r = exchange(&mut server, &mut loader, &bytes);
    assert!(
        matches!(r.last(), Some(Rx::Nak(_, n)) if n.detail == firmware::link::node::commit_error::POLICY_REJECTED),
        "{:?}",
        r.last()
    );
    take_sent();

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
    record("node-out-of-state-no-mask", fuzz_targets::session_selector(false, true, 0, 1));
}

fn timed_run(control_instr: u32, ticks: u64) -> Vec<CommandMsg> {
    let img = images();
    let victim = image::parse::<VictimBody>(&img.victim.0).unwrap().body;
    // stamps: t0 (before control), t1 (after control), t2 (after servo)
    let timer = fuzz_targets::FakeTimer::new(control_instr);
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
    let replies = exchange(&mut server, &mut node, &bytes);
    let cost = fuzz_targets::TIMER_COSTS.iter().position(|c| *c == control_instr).unwrap() as u8;
    record(&format!("node-timing-{control_instr}"), fuzz_targets::session_selector(false, true, cost, 0));
    replies.into_iter().filter_map(|r| if let Rx::Command(_, c) = r { Some(c) } else { None }).collect()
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

/// An observation well inside the sensor bounds with still joints (no safe mode, no damping).
fn quiet_observation(seed: u64) -> Observation {
    let mut obs = random_observation(&mut FirmwareRng::seed_from_u64(seed));
    obs.joint_vel = [0.0; 12];
    obs
}

fn nak_of(r: &[Rx]) -> (u8, u8) {
    match r {
        [Rx::Nak(_, n)] => (n.reason, n.detail),
        other => panic!("expected one NAK, got {other:?}"),
    }
}

#[test]
fn sensor_tick_near_u64_max_is_refused_not_wrapped() {
    // Timing mode: a control tick's targets latch at `tick + delay`, which used to overflow
    // for a tick near u64::MAX (a panic with overflow checks, a wrap to tick 0 on the board).
    let model = TimingModel { cpi_milli: 2100, extra_cycles: 0, cycles_per_step: 420_000 };
    let mut img = images();
    let (mut s, mut node) = running(&mut img, Some(model));
    let obs = quiet_observation(21);
    let refused = (NakReason::BadContent as u8, sensor_error::TICK_OUT_OF_RANGE);
    // u64::MAX - 3 is a control tick (a multiple of 4): the overflowing case.
    for tick in [u64::MAX - 3, u64::MAX, MAX_TICK + 1] {
        let r = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &sensor(tick, &obs)));
        assert_eq!(nak_of(&r), refused, "tick {tick}");
        let [Rx::Nak(_, n)] = &r[..] else { unreachable!() };
        assert!(n.torques.0.iter().all(|t| *t == 0.0), "refused before its velocities were taken");
        s.seq += 1;
    }
    // Nothing ran: tick 0 gives what a fresh session gives.
    let recorded = take_sent();
    let mut fresh_img = images();
    let (mut f, mut fresh) = running(&mut fresh_img, Some(model));
    let want = exchange(&mut f.server, &mut fresh, &frame(MsgType::Sensor, f.seq, &sensor(0, &obs)));
    restore_sent(recorded);
    let got = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &sensor(0, &obs)));
    let ([Rx::Command(_, a)], [Rx::Command(_, b)]) = (&got[..], &want[..]) else {
        panic!("{got:?} {want:?}")
    };
    assert_eq!(
        (a.torques, a.action, a.targets, a.delay_steps),
        (b.torques, b.action, b.targets, b.delay_steps)
    );
    s.seq += 1;
    // The largest ticks are served: MAX_TICK - 3 is a control tick whose targets latch at
    // MAX_TICK - 2 (NoTimer: zero instructions, one physics step of delay).
    let r = exchange(&mut s.server, &mut node, &frame(MsgType::Reset, s.seq, &[]));
    assert!(matches!(r[..], [Rx::Ack(..)]), "{r:?}");
    s.seq += 1;
    for (tick, flag) in [(MAX_TICK - 3, FLAG_CONTROL), (MAX_TICK - 2, FLAG_APPLIED), (MAX_TICK, 0)] {
        let r = exchange(&mut s.server, &mut node, &frame(MsgType::Sensor, s.seq, &sensor(tick, &obs)));
        let [Rx::Command(_, c)] = &r[..] else { panic!("tick {tick}: {r:?}") };
        assert_eq!(c.tick, tick);
        assert_eq!(c.flags & (flag | FLAG_SAFE | FLAG_DEADLINE_MISS), flag, "tick {tick}");
        if flag == FLAG_CONTROL {
            assert_eq!(c.delay_steps, 1);
        }
        s.seq += 1;
    }
    record("node-max-ticks", NODE);
}

#[test]
fn load_offset_near_u32_max_is_refused_not_wrapped() {
    // `offset + len` of a chunk near the top of a 32-bit address space used to wrap to a
    // small end (a 32-bit target); now it is outside the image, whatever the word size.
    let mut img = images();
    let mut loader = Loader::new(&mut img.victim.0, &mut img.mask.0);
    let mut server = Server::new();
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    let chunks: [(ImageSlot, u32, &[u8]); 4] = [
        (ImageSlot::Policy, u32::MAX - 99, &[1; 100]),
        (ImageSlot::Policy, u32::MAX, &[1]),
        (ImageSlot::Mask, u32::MAX - (LOAD_CHUNK as u32 - 1), &[2; LOAD_CHUNK]),
        (ImageSlot::Policy, VictimBody::IMAGE_LEN as u32 - 4, &[3; 8]),
    ];
    for (k, (slot, offset, data)) in chunks.iter().enumerate() {
        let mut p = vec![0u8; LOAD_CHUNK + 8];
        let n = LoadMsg { slot: *slot, offset: *offset, data }.encode(&mut p);
        bytes.extend(frame(MsgType::Load, 1 + k as u32, &p[..n]));
    }
    let r = exchange(&mut server, &mut loader, &bytes);
    record("loader-offsets", fuzz_targets::session_selector(true, false, 0, 3));
    assert_eq!(r.len(), 5);
    for (x, (slot, ..)) in r[1..].iter().zip(&chunks) {
        assert_eq!(nak_of(std::slice::from_ref(x)), (NakReason::BadContent as u8, *slot as u8));
    }
    // Nothing was written: the real images load and commit.
    let (load, next) = load_frames(&images(), 5);
    let mut bytes = load;
    bytes.extend(frame(MsgType::Commit, next, &[]));
    let r = exchange(&mut server, &mut loader, &bytes);
    assert!(r.iter().all(|x| matches!(x, Rx::Ack(..))), "{:?}", r.last());
    assert!(loader.committed());
    take_sent();
}

#[test]
fn begin_attack_steps_over_max_and_other_bad_fields_are_refused_with_a_reason() {
    let img = images();
    let victim = image::parse::<VictimBody>(&img.victim.0).unwrap().body;
    let mask = image::parse::<MaskBody>(&img.mask.0).unwrap().body;
    let mut node = Node::new(victim, Some(mask), NoTimer).unwrap();
    let mut server = Server::new();
    let it = |method, steps| AttackSpec::Iterative(Iterative { method, steps });
    let bad = NakReason::BadContent as u8;
    let timing = TimingModel { cpi_milli: 2100, extra_cycles: 0, cycles_per_step: 420_000 };
    let mut cases: Vec<(Vec<u8>, (u8, u8))> = vec![
        (begin(it(Method::Pgd, MAX_ATTACK_STEPS + 1), 1, None), (bad, begin_error::TOO_MANY_STEPS)),
        (begin(it(Method::EotPgd, u32::MAX), 1, None), (bad, begin_error::TOO_MANY_STEPS)),
        (begin(it(Method::Pgd, 0), 1, None), (bad, begin_error::ZERO_STEPS)),
        (begin(it(Method::Pgd, MAX_ATTACK_STEPS), 1, None), (0, 0)),
        (
            begin(AttackSpec::Fgsm, 1, Some(TimingModel { cycles_per_step: 0, ..timing })),
            (bad, begin_error::BAD_TIMING),
        ),
        (begin(AttackSpec::Fgsm, 1, Some(timing)), (0, 0)),
    ];
    let good = begin(AttackSpec::Fgsm, 1, None);
    let edit = |at: usize, v: u8| {
        let mut p = good.clone();
        p[at] = v;
        p
    };
    // Offsets in the payload: timing flag 160, unit 161, reserved 162-163, name length 176.
    cases.push((edit(161, 2), (bad, begin_error::UNKNOWN_UNIT)));
    cases.push((edit(161, 1), (0, 0)));
    cases.push((edit(162, 1), (bad, begin_error::MALFORMED)));
    cases.push((edit(160, 2), (bad, begin_error::MALFORMED)));
    cases.push((edit(176, NAME_LEN as u8 + 1), (bad, begin_error::MALFORMED)));
    cases.push((edit(177, b'Z'), (bad, begin_error::UNKNOWN_ATTACK)));
    cases.push((edit(177, 0xFF), (bad, begin_error::MALFORMED)));
    // The budget (eps, an f32 at 144): finite in [0, MAX_EPS] in either unit, the host
    // CLI's bound; NaN (no perturbation), inf (safe mode every step), negative or 3e38 raw
    // (torques pinned) are refused.
    let with_eps = |eps: f32, unit: u8| {
        let mut p = good.clone();
        p[144..148].copy_from_slice(&eps.to_le_bytes());
        p[161] = unit;
        p
    };
    for unit in [0, 1] {
        for eps in
            [f32::NAN, -1.0, -f32::MIN_POSITIVE, f32::INFINITY, f32::NEG_INFINITY, 3e38, MAX_EPS * 1.000_001]
        {
            cases.push((with_eps(eps, unit), (bad, begin_error::BAD_EPS)));
        }
        for eps in [0.0, -0.0, 0.1, MAX_EPS] {
            cases.push((with_eps(eps, unit), (0, 0)));
        }
    }
    let mut long = good.clone();
    long.push(0);
    cases.push((long, (NakReason::BadLength as u8, MsgType::Begin as u8)));
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    for (k, (p, _)) in cases.iter().enumerate() {
        bytes.extend(frame(MsgType::Begin, 1 + k as u32, p));
    }
    let r = exchange(&mut server, &mut node, &bytes);
    assert_eq!(r.len(), cases.len() + 1);
    for (k, (x, (_, want))) in r[1..].iter().zip(&cases).enumerate() {
        let got = match x {
            Rx::Nak(_, n) => (n.reason, n.detail),
            Rx::Ack(_, a) if a.acked == MsgType::Begin as u8 => (0, 0),
            other => panic!("case {k}: {other:?}"),
        };
        assert_eq!(got, *want, "case {k}");
    }
    record("node-bad-begins", NODE);
}

#[test]
fn raw_unit_begin_gives_the_perturbations_of_budget_raw() {
    // Host/firmware parity for the budget unit: a Begin with unit Raw runs exactly the
    // controller the host would build with `Budget::raw(eps, &policy)`.
    let reference = images();
    let eps = 0.05;
    for attack in [AttackSpec::Fgsm, AttackSpec::Random, AttackSpec::parse_checked("pgd", 10).unwrap()] {
        let mut img = images();
        let mut server = Server::new();
        let (v, m) = loaded(&mut img, &mut server);
        let victim = image::parse::<VictimBody>(v).unwrap().body;
        let mask = image::parse::<MaskBody>(m.unwrap()).unwrap().body;
        let mut node = Node::new(victim, Some(mask), NoTimer).unwrap();
        let mut seq = server.expected_seq();

        let rv = image::parse::<VictimBody>(&reference.victim.0).unwrap().body;
        let policy = Policy::new(rv).unwrap();
        let budget = Budget::raw(eps, &policy);
        assert_eq!(budget.unit, BudgetUnit::Raw);
        let config = ControllerConfig { gains: gains(), ..ControllerConfig::paper(1.0) };
        let mut ctl = Controller::new(policy.clone(), config).unwrap();
        let mut atk = AnyAttack::new(attack, None, StarParams::default()).unwrap();
        let mut rng = FirmwareRng::seed_from_u64(31);

        let m = BeginMsg { eps, unit: BudgetUnit::Raw, ..begin_msg(attack, 31, None) };
        let r = exchange(&mut server, &mut node, &frame(MsgType::Begin, seq, &payload_of(&m)));
        assert!(matches!(r[..], [Rx::Ack(..)]), "{r:?}");
        seq += 1;
        let mut obs_rng = FirmwareRng::seed_from_u64(32);
        let mut at_bound = 0;
        for tick in 0..16u64 {
            let obs = random_observation(&mut obs_rng);
            let want = ctl.step(Tick(tick), &obs, &mut atk, &budget, &mut rng);
            let r = exchange(&mut server, &mut node, &frame(MsgType::Sensor, seq, &sensor(tick, &obs)));
            seq += 1;
            let [Rx::Command(_, c)] = &r[..] else { panic!("{r:?}") };
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&c.torques.0), bits(&want.torques.0), "{attack:?} tick {tick}");
            if let Some(w) = want.control {
                assert_eq!(bits(&c.perturbation.0), bits(&w.perturbation.0), "{attack:?} tick {tick}");
                assert_eq!(bits(&c.action.0), bits(&w.action.0));
                // Each dimension within eps / std_i, and the sign attacks on that bound.
                for ((e, s), b) in c.perturbation.0.iter().zip(policy.obs_std()).zip(&budget.eps) {
                    assert_eq!(*b, eps / *s);
                    assert!(e.abs() <= *b);
                    at_bound += usize::from(e.abs() == *b);
                }
            }
        }
        if attack == AttackSpec::Fgsm {
            assert!(at_bound >= 4 * 30, "FGSM sits on the raw budget's corners ({at_bound})");
        }
        record(&format!("node-raw-{}", attack.name()), NODE);
    }
}

#[test]
fn sequence_numbers_wrap_at_u32_max_by_design() {
    // Sequence numbers are modulo 2^32 (LINK.md): after u32::MAX comes 0, not a refusal.
    let img = images();
    let victim = image::parse::<VictimBody>(&img.victim.0).unwrap().body;
    let mut node = Node::new(victim, None, NoTimer).unwrap();
    let mut server = Server::new();
    let mut bytes = frame(MsgType::Hello, u32::MAX, &[]);
    bytes.extend(frame(MsgType::Begin, 0, &begin(AttackSpec::None, 1, None)));
    let r = exchange(&mut server, &mut node, &bytes);
    assert!(matches!(r[..], [Rx::Ack(u32::MAX, _), Rx::Ack(0, _)]), "{r:?}");
    assert_eq!(server.expected_seq(), 1);
    record("node-seq-wrap", fuzz_targets::session_selector(false, true, 0, 0));
}

#[test]
fn run_session_serves_loading_then_the_controller_and_ends_when_the_link_closes() {
    use firmware::link::session::{run_session, SessionEnd};
    let img = images();
    let mut input = frame(MsgType::Hello, 0, &[]);
    let (load, mut seq) = load_frames(&img, 1);
    input.extend(load);
    input.extend(frame(MsgType::Commit, seq, &[]));
    seq += 1;
    input.extend(frame(MsgType::Begin, seq, &begin(AttackSpec::Star, 5, None)));
    seq += 1;
    let obs = random_observation(&mut FirmwareRng::seed_from_u64(9));
    for tick in 0..4 {
        input.extend(frame(MsgType::Sensor, seq, &sensor(tick, &obs)));
        seq += 1;
    }
    let mut pipe = Pipe { input: input.into(), output: Vec::new() };
    let mut victim_buf = Box::new(Aligned([0u8; VictimBody::IMAGE_LEN]));
    let mut mask_buf = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
    let end = run_session(&mut Server::new(), &mut pipe, &mut victim_buf.0, &mut mask_buf.0, NoTimer);
    assert_eq!(end, SessionEnd::Closed);
    let replies = decode_all(&pipe.output);
    assert_eq!(replies.len() as u32, seq, "one reply per request");
    let commands: Vec<&CommandMsg> =
        replies.iter().filter_map(|r| if let Rx::Command(_, c) = r { Some(c) } else { None }).collect();
    assert_eq!(commands.iter().map(|c| c.tick).collect::<Vec<_>>(), [0, 1, 2, 3]);
    assert_ne!(commands[0].flags & FLAG_CONTROL, 0, "tick 0 runs the control tick");
    assert!(commands[0].perturbation.0.iter().any(|&p| p != 0.0), "STAR perturbed the observation");
    assert_eq!(replies.iter().filter(|r| matches!(r, Rx::Nak(..))).count(), 0);
    // The images arrived in the session's buffers, byte for byte.
    assert_eq!(&victim_buf.0[..], &img.victim.0[..]);

    // A link that closes while the images are still loading ends the session too.
    let (load, _) = load_frames(&img, 1);
    let mut input = frame(MsgType::Hello, 0, &[]);
    input.extend(&load[..load.len() / 2]);
    let mut pipe = Pipe { input: input.into(), output: Vec::new() };
    let end = run_session(&mut Server::new(), &mut pipe, &mut victim_buf.0, &mut mask_buf.0, NoTimer);
    assert_eq!(end, SessionEnd::Closed);
}

mod support;

/// A legged_gym-shaped imported policy (48 inputs from the 34-value observation, a command
/// and the last action -> 32 -> 32 -> 12), as `host-sim import` writes one.
fn imported_policy(outputs: usize) -> support::OwnedPolicy {
    use firmware::shaped::{Activation, Layer, Shape};
    let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
    let shape = Shape::new(&[
        l(48, 32, Activation::Elu(1.0)),
        l(32, 32, Activation::Elu(1.0)),
        l(32, outputs as u16, Activation::Identity),
    ])
    .unwrap();
    let mut rng = FirmwareRng::seed_from_u64(17);
    let params = (0..shape.param_len()).map(|_| 0.3 * rng.uniform_symmetric()).collect();
    let nominal = firmware::demo::ANYMAL_NOMINAL;
    let stats =
        [vec![0.0; 48], vec![1.0; 48], nominal[..outputs].to_vec(), vec![0.5; outputs], vec![0.8; outputs]];
    support::OwnedPolicy { shape, layout: firmware::layout::Layout::legged_gym(), stats, params }
}

/// `policy`'s shaped image.
fn shaped_image_of(policy: &support::OwnedPolicy) -> Vec<u8> {
    let parts = policy.parts();
    let mut out = vec![0u8; firmware::shaped_image::image_len(&parts.shape, &parts.layout)];
    firmware::shaped_image::write(RobotId::Unspecified, &parts, &mut out).unwrap();
    out
}

/// The `Load` frames of a policy image (and the mask image) from `seq` on, and the next number.
fn load_policy_frames(policy: &[u8], mask: Option<&[u8]>, mut seq: u32) -> (Vec<u8>, u32) {
    let mut out = Vec::new();
    for (slot, bytes) in [(ImageSlot::Policy, policy), (ImageSlot::Mask, mask.unwrap_or(&[]))] {
        for (k, chunk) in bytes.chunks(LOAD_CHUNK).enumerate() {
            let mut p = vec![0u8; LOAD_CHUNK + 8];
            let n = LoadMsg { slot, offset: (k * LOAD_CHUNK) as u32, data: chunk }.encode(&mut p);
            out.extend(frame(MsgType::Load, seq, &p[..n]));
            seq += 1;
        }
    }
    (out, seq)
}

#[test]
fn an_imported_policy_over_the_link_matches_its_controller_bit_for_bit() {
    use firmware::link::session::{run_session, SessionEnd};
    let policy = imported_policy(12);
    let image = shaped_image_of(&policy);
    let img = images();
    let mask = image::parse::<MaskBody>(&img.mask.0).unwrap().body;
    for attack in [AttackSpec::None, AttackSpec::Star, AttackSpec::parse("pgd", 3).unwrap()] {
        let mut input = frame(MsgType::Hello, 0, &[]);
        let (load, mut seq) = load_policy_frames(&image, Some(&img.mask.0), 1);
        input.extend(load);
        input.extend(frame(MsgType::Commit, seq, &[]));
        seq += 1;
        let m = BeginMsg { unit: BudgetUnit::Raw, ..begin_msg(attack, 5, None) };
        input.extend(frame(MsgType::Begin, seq, &payload_of(&m)));
        seq += 1;
        let mut rng = FirmwareRng::seed_from_u64(21);
        let observations: Vec<Observation> = (0..12).map(|_| random_observation(&mut rng)).collect();
        for (tick, obs) in observations.iter().enumerate() {
            input.extend(frame(MsgType::Sensor, seq, &sensor(tick as u64, obs)));
            seq += 1;
        }
        let mut pipe = Pipe { input: input.into(), output: Vec::new() };
        // A policy buffer larger than the image: the image is the bytes loaded.
        let mut policy_buf = Box::new(Aligned([0u8; 96 * 1024]));
        let mut mask_buf = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
        let end = run_session(&mut Server::new(), &mut pipe, &mut policy_buf.0, &mut mask_buf.0, NoTimer);
        assert_eq!(end, SessionEnd::Closed);
        let replies = decode_all(&pipe.output);
        assert_eq!(replies.len() as u32, seq, "one reply per request");
        match &replies[0] {
            Rx::Ack(0, a) => assert_eq!(a.policy_len as usize, 96 * 1024, "Hello reports the capacity"),
            other => panic!("{other:?}"),
        }
        let commit = replies.iter().find_map(|r| match r {
            Rx::Ack(_, a) if a.acked == MsgType::Commit as u8 => Some(*a),
            _ => None,
        });
        let commit = commit.expect("Commit acknowledged");
        assert_eq!((commit.version, commit.policy_len as usize, commit.mask_len), (2, image.len(), 1));

        // The same steps on the controller directly.
        let control = policy.imported_control();
        let budget = Budget::raw(0.1, &control);
        let mut c =
            Controller::new(control, ControllerConfig { gains: gains(), ..ControllerConfig::paper(1.0) })
                .unwrap();
        let mut a = AnyAttack::new(attack, Some(mask), StarParams::default()).unwrap();
        let mut r = FirmwareRng::seed_from_u64(5);
        let commands: Vec<&CommandMsg> =
            replies.iter().filter_map(|r| if let Rx::Command(_, c) = r { Some(c) } else { None }).collect();
        assert_eq!(commands.len(), observations.len());
        for (tick, (obs, got)) in observations.iter().zip(&commands).enumerate() {
            let want = c.step(Tick(tick as u64), obs, &mut a, &budget, &mut r);
            assert_eq!(got.torques, want.torques, "{attack:?} tick {tick}");
            let control = want.control.map(|o| (o.action, o.targets, o.perturbation));
            let sent = (got.flags & FLAG_CONTROL != 0).then_some((got.action, got.targets, got.perturbation));
            assert_eq!(sent, control, "{attack:?} tick {tick}");
        }
        assert!(commands.iter().any(|c| c.action.0.iter().any(|v| *v != 0.0)), "the policy acted");
    }
}

/// `Hello`, the policy `image` in `Load`s and `Commit` to `loader`: the replies.
fn hello_load_commit(loader: &mut Loader<'_>, image: &[u8]) -> Vec<Rx> {
    let mut bytes = frame(MsgType::Hello, 0, &[]);
    let (load, next) = load_policy_frames(image, None, 1);
    bytes.extend(load);
    bytes.extend(frame(MsgType::Commit, next, &[]));
    exchange(&mut Server::new(), loader, &bytes)
}

/// `len` bytes of `words` as a 4-byte aligned byte buffer (the parsers view weights in place).
fn aligned_bytes(words: &mut [u32], len: usize) -> &mut [u8] {
    assert!(len <= 4 * words.len());
    // SAFETY: an initialised u32 buffer viewed as at most its own length in bytes.
    unsafe { std::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), len) }
}

#[test]
fn a_policy_larger_than_the_buffer_or_unusable_is_refused_with_its_reason() {
    use firmware::link::node::commit_error;
    let image = shaped_image_of(&imported_policy(12));
    // A buffer one byte short: the last chunk does not fit, so Commit finds it incomplete.
    let mut small = vec![0u32; image.len() / 4];
    let buf = aligned_bytes(&mut small, image.len() - 1);
    let mut mask = Box::new(Aligned([0u8; MaskBody::IMAGE_LEN]));
    let mut loader = Loader::new(buf, &mut mask.0);
    let r = hello_load_commit(&mut loader, &image);
    let Rx::Ack(_, hello) = &r[0] else { panic!("{:?}", r[0]) };
    assert_eq!(hello.policy_len as usize, image.len() - 1);
    let naks: Vec<_> =
        r.iter().filter_map(|x| if let Rx::Nak(_, n) = x { Some(n.detail) } else { None }).collect();
    assert_eq!(
        naks,
        [ImageSlot::Policy as u8, commit_error::POLICY_INCOMPLETE],
        "the last chunk, then Commit"
    );
    assert!(!loader.committed());
    take_sent();

    // A shaped image the controller cannot run (11 outputs for 12 joints).
    let image = shaped_image_of(&imported_policy(11));
    let mut buf = Box::new(Aligned([0u8; 64 * 1024]));
    let mut loader = Loader::new(&mut buf.0, &mut mask.0);
    let r = hello_load_commit(&mut loader, &image);
    assert_eq!(nak_of(&r[r.len() - 1..]), (NakReason::BadContent as u8, commit_error::IMPORTED_UNUSABLE));
    assert!(!loader.committed());
    take_sent();
    // An imported policy that fits the buffer but not the room its controller's extra RAM
    // leaves (`room_in`: the buffer less 48 KiB) is refused; with that much more, taken.
    use firmware::link::node::PolicyFormat;
    use firmware::link::session::{room_in, IMPORTED_RAM, PROGRAM_RAM};
    let image = shaped_image_of(&imported_policy(12));
    for (extra, taken) in [(IMPORTED_RAM - PROGRAM_RAM - 4, false), (IMPORTED_RAM - PROGRAM_RAM, true)] {
        let len = (image.len() + extra).div_ceil(4) * 4;
        let mut words = vec![0u32; len / 4];
        let buf = aligned_bytes(&mut words, len);
        assert_eq!(room_in(PolicyFormat::Imported, len) >= image.len(), taken, "{len}");
        let mut loader = Loader::new(buf, &mut mask.0);
        let r = hello_load_commit(&mut loader, &image);
        if taken {
            assert!(loader.committed(), "{:?}", r.last());
        } else {
            assert_eq!(
                nak_of(&r[r.len() - 1..]),
                (NakReason::BadContent as u8, commit_error::IMPORTED_TOO_LARGE)
            );
            assert!(!loader.committed());
        }
        take_sent();
    }
}
