//! Byte fixtures of the PIL link (`firmware/LINK.md`): every frame and message layout as
//! literal bytes, field by field (CRCs computed independently, with Python's zlib.crc32).
//! Encoding gives exactly these bytes and decoding these bytes gives the message, so a
//! layout change shows here, not only as a round trip that still agrees with itself.

use firmware::attack::iterative::{Iterative, Method};
use firmware::attack::{AttackSpec, BudgetUnit};
use firmware::demo::random_victim;
use firmware::image::{self, Aligned, ImageBody, RobotId};
use firmware::link::frame::{encode, Decoded, Decoder, Frame, MAX_FRAME, MAX_PAYLOAD, VERSION};
use firmware::link::msg::*;
use firmware::link::node::{NoTimer, Node};
use firmware::link::server::{Served, Server, Transport};
use firmware::obs::{Observation, Perturbation, OBS_DIM};
use firmware::pd::PdGains;
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;
use firmware::rng::FirmwareRng;

/// Bytes from hex text (whitespace ignored).
fn hex(s: &str) -> Vec<u8> {
    let digits: Vec<u8> = s.bytes().filter(|c| !c.is_ascii_whitespace()).collect();
    assert!(digits.len().is_multiple_of(2), "odd hex length");
    digits.chunks(2).map(|p| u8::from_str_radix(std::str::from_utf8(p).unwrap(), 16).unwrap()).collect()
}

/// `n` copies of the bytes `s` (one f32 repeated over 12 joints, say).
fn rep(s: &str, n: usize) -> Vec<u8> {
    hex(s).repeat(n)
}

fn encoded(f: impl Fn(&mut [u8]) -> usize) -> Vec<u8> {
    let mut buf = vec![0u8; MAX_PAYLOAD + 64];
    let n = f(&mut buf);
    buf.truncate(n);
    buf
}

fn frame_bytes(kind: u8, seq: u32, payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; MAX_FRAME];
    let n = encode(kind, seq, payload, &mut out).unwrap();
    out.truncate(n);
    out
}

/// Checks a frame fixture both ways: encode gives `want`; the decoder finds the frame.
fn check_frame(kind: MsgType, seq: u32, payload: &[u8], want: &[u8]) {
    assert_eq!(hex_of(&frame_bytes(kind as u8, seq, payload)), hex_of(want), "{kind:?} frame");
    let mut d = Decoder::new();
    assert_eq!(d.push(want), want.len());
    match d.next_frame() {
        Some(Decoded::Frame(f)) => assert_eq!(f, Frame { kind: kind as u8, seq, payload }),
        other => panic!("{kind:?}: {other:?}"),
    }
    assert_eq!(d.next_frame(), None);
}

fn hex_of(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn protocol_constants() {
    assert_eq!(VERSION, 3);
    assert_eq!(MAX_PAYLOAD, 1032);
    assert_eq!(MAX_FRAME, 1046);
    assert_eq!((BEGIN_LEN, SENSOR_LEN, COMMAND_LEN, NAK_LEN, ACK_LEN), (193, 144, 336, 88, 20));
    assert_eq!((LOAD_CHUNK, NAME_LEN, STATS_LEN), (1024, 16, 32));
}

#[test]
fn frames_with_an_empty_payload() {
    // sync A5 5A | type | version 3 | seq u32 LE | length 0 u16 LE | CRC-32 of bytes 2..10
    check_frame(MsgType::Hello, 7, &[], &hex("a55a 01 03 07000000 0000 d2f56585"));
    check_frame(MsgType::Commit, 9, &[], &hex("a55a 03 03 09000000 0000 df934afd"));
    check_frame(MsgType::Reset, u32::MAX, &[], &hex("a55a 05 03 ffffffff 0000 cc951752"));
}

#[test]
fn load_message_and_frame() {
    let want = hex("02 000000 00100000 deadbeef"); // slot 2 (mask), reserved, offset 4096, data
    let m = LoadMsg { slot: ImageSlot::Mask, offset: 4096, data: &[0xDE, 0xAD, 0xBE, 0xEF] };
    assert_eq!(encoded(|b| m.encode(b)), want);
    assert_eq!(LoadMsg::decode(&want), Some(m));
    check_frame(
        MsgType::Load,
        3,
        &want,
        &[hex("a55a 02 03 03000000 0c00"), want.clone(), hex("f0590370")].concat(),
    );
}

fn begin_fixture() -> (BeginMsg, Vec<u8>) {
    let m = BeginMsg {
        gains: PdGains::uniform(80.0, 2.0, 40.0),
        eps: 0.1,
        unit: BudgetUnit::Raw,
        rng_seed: 0x0123_4567_89AB_CDEF,
        attack: AttackSpec::Iterative(Iterative { method: Method::Pgd, steps: 10 }),
        timing: Some(TimingModel { cpi_milli: 2100, extra_cycles: 7, cycles_per_step: 420_000 }),
    };
    let bytes = [
        rep("0000a042", 12),                     // kp 80.0
        rep("00000040", 12),                     // kd 2.0
        rep("00002042", 12),                     // torque limits 40.0
        hex("cdcccc3d"),                         // eps 0.1
        hex("efcdab8967452301"),                 // RNG seed
        hex("0a000000"),                         // attack steps 10
        hex("01 01 0000"),                       // timing flag 1, budget unit 1 (raw), reserved
        hex("34080000 07000000 a0680600"),       // cpi x 1000 = 2100, extra cycles 7, cycles/step 420000
        hex("03"),                               // name length 3
        [b"pgd".to_vec(), vec![0; 13]].concat(), // name, zero padded to 16
    ]
    .concat();
    (m, bytes)
}

#[test]
fn begin_message_and_frame() {
    let (m, want) = begin_fixture();
    assert_eq!(want.len(), BEGIN_LEN);
    assert_eq!(hex_of(&encoded(|b| m.encode(b))), hex_of(&want));
    assert_eq!(BeginMsg::decode(&want), Some(m));
    // Normalised unit, no timing: the flag and unit bytes are 0, the model fields 0.
    let plain = BeginMsg { unit: BudgetUnit::Normalised, timing: None, ..m };
    let mut want_plain = want.clone();
    want_plain[160..176].copy_from_slice(&[0; 16]);
    assert_eq!(encoded(|b| plain.encode(b)), want_plain);
    assert_eq!(BeginMsg::decode(&want_plain), Some(plain));
    let frame = [hex("a55a 04 03 0b000000 c100"), want.clone(), hex("32c54f30")].concat();
    check_frame(MsgType::Begin, 11, &want, &frame);
}

fn counting_obs() -> Observation {
    let mut v = [0.0f32; OBS_DIM];
    v.iter_mut().enumerate().for_each(|(i, x)| *x = i as f32);
    Observation::from_array(&v)
}

#[test]
fn sensor_message_and_frame() {
    let m = SensorMsg { tick: 42, obs: counting_obs() };
    let want = [
        hex("2a00000000000000"), // tick 42
        // observation 0.0, 1.0, ..., 33.0 in LINK.md / obs.rs order
        hex(concat!(
            "000000000000803f0000004000004040000080400000a0400000c0400000e040",
            "0000004100001041000020410000304100004041000050410000604100007041",
            "000080410000884100009041000098410000a0410000a8410000b0410000b841",
            "0000c0410000c8410000d0410000d8410000e0410000e8410000f0410000f841",
            "0000004200000442",
        )),
    ]
    .concat();
    assert_eq!(encoded(|b| m.encode(b)), want);
    assert_eq!(SensorMsg::decode(&want), Some(m));
    check_frame(
        MsgType::Sensor,
        12,
        &want,
        &[hex("a55a 06 03 0c000000 9000"), want.clone(), hex("e9c2a0ca")].concat(),
    );
}

fn stats_fixture() -> (LinkStats, Vec<u8>) {
    let s = LinkStats {
        frames_ok: 1,
        crc_errors: 2,
        header_errors: 3,
        bad_messages: 4,
        out_of_order: 5,
        duplicates: 6,
        skipped_bytes: 7,
        deadline_misses: 8,
    };
    let b = hex("01000000 02000000 03000000 04000000 05000000 06000000 07000000 08000000");
    (s, b)
}

#[test]
fn ack_message_and_frame() {
    let m = AckMsg { acked: 0x01, version: 3, max_payload: 1032, policy_len: 90_636, mask_len: 51_820 };
    // acked type, reserved, version, largest payload, policy buffer capacity, mask image length
    let want = hex("01 000000 03000000 08040000 0c620100 6cca0000");
    assert_eq!(encoded(|b| m.encode(b)), want);
    assert_eq!(AckMsg::decode(&want), Some(m));
    let frame = [hex("a55a 81 03 07000000 1400"), want.clone(), hex("13c15252")].concat();
    check_frame(MsgType::Ack, 7, &want, &frame);

    // The node's real answer to a Hello at sequence 7 is exactly this frame.
    let mut v = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut v).unwrap(), &mut FirmwareRng::seed_from_u64(1));
    let mut img = Box::new(Aligned([0u8; VictimBody::IMAGE_LEN]));
    image::write(RobotId::Unspecified, VictimBody::from_flat(&v).unwrap(), &mut img.0).unwrap();
    let victim = image::parse::<VictimBody>(&img.0).unwrap().body;
    let mut node = Node::new(victim, None, NoTimer).unwrap();
    let mut pipe = Pipe { input: hex("a55a 01 03 07000000 0000 d2f56585"), output: Vec::new() };
    assert_eq!(Server::new().serve(&mut pipe, &mut node), Served::Replied);
    assert_eq!(hex_of(&pipe.output), hex_of(&frame));
    // (A node made by `Node::new` reports a capacity of VictimBody's IMAGE_LEN; the Ack's
    // mask length is MaskBody's.)
    assert_eq!(firmware::attack::star::MaskBody::IMAGE_LEN, 51_820);
}

#[test]
fn command_message_and_frame() {
    let (stats, stats_bytes) = stats_fixture();
    let mut m = CommandMsg {
        tick: 8,
        flags: FLAG_CONTROL | FLAG_DEADLINE_MISS,
        fault: 2,
        fault_index: 33,
        instructions: 123_456,
        control_instructions: 100_000,
        torques: Default::default(),
        action: Default::default(),
        targets: Default::default(),
        perturbation: Perturbation([0.25; OBS_DIM]),
        delay_steps: 3,
        stats,
    };
    m.torques.0 = [1.0; 12];
    m.action.0 = [-1.0; 12];
    m.targets.0 = [0.5; 12];
    let want = [
        hex("0800000000000000"),  // tick 8
        hex("05 02 2100"),        // flags 1|4, fault code 2, fault index 33
        hex("40e20100 a0860100"), // step instructions 123456, control tick 100000
        rep("0000803f", 12),      // torques 1.0
        rep("000080bf", 12),      // action -1.0
        rep("0000003f", 12),      // targets 0.5
        rep("0000803e", OBS_DIM), // perturbation 0.25
        hex("03000000"),          // delay 3 physics steps
        stats_bytes,
    ]
    .concat();
    assert_eq!(want.len(), COMMAND_LEN);
    assert_eq!(hex_of(&encoded(|b| m.encode(b))), hex_of(&want));
    assert_eq!(CommandMsg::decode(&want), Some(m));
    let frame = [hex("a55a 82 03 0c000000 5001"), want.clone(), hex("dea88ea8")].concat();
    check_frame(MsgType::Command, 12, &want, &frame);
}

#[test]
fn nak_message_and_frame() {
    let (stats, stats_bytes) = stats_fixture();
    let mut m = NakMsg { reason: 4, detail: 6, expected_seq: 16, torques: Default::default(), stats };
    m.torques.0 = [-2.0; 12];
    // reason 4 (out of order), detail 6, reserved, expected sequence number 16, torques, counters
    let want = [hex("04 06 0000 10000000"), rep("000000c0", 12), stats_bytes].concat();
    assert_eq!(want.len(), NAK_LEN);
    assert_eq!(encoded(|b| m.encode(b)), want);
    assert_eq!(NakMsg::decode(&want), Some(m));
    let frame = [hex("a55a 83 03 0d000000 5800"), want.clone(), hex("8169f8f5")].concat();
    check_frame(MsgType::Nak, 13, &want, &frame);
}

struct Pipe {
    input: Vec<u8>,
    output: Vec<u8>,
}

impl Transport for Pipe {
    fn read(&mut self, buf: &mut [u8]) -> usize {
        let n = buf.len().min(self.input.len());
        buf[..n].copy_from_slice(&self.input[..n]);
        self.input.drain(..n);
        n
    }
    fn write(&mut self, bytes: &[u8]) -> bool {
        self.output.extend_from_slice(bytes);
        true
    }
}

#[test]
fn fault_and_unit_codes() {
    use firmware::safety::Fault;
    let codes = [
        (Fault::NonFiniteSensor(3), (1, 3)),
        (Fault::SensorOutOfRange(33), (2, 33)),
        (Fault::NonFiniteAction(11), (3, 11)),
        (Fault::NonFinitePerturbation(0), (4, 0)),
        (Fault::StaleTargets, (5, 0)),
        (Fault::ClockWentBackwards, (6, 0)),
        (Fault::Inconsistent(22), (7, 22)),
    ];
    for (f, c) in codes {
        assert_eq!(fault_code(Some(f)), c);
    }
    assert_eq!((unit_code(BudgetUnit::Normalised), unit_code(BudgetUnit::Raw)), (0, 1));
    let reasons = [
        (NakReason::Crc, 1),
        (NakReason::Version, 2),
        (NakReason::Oversize, 3),
        (NakReason::OutOfOrder, 4),
        (NakReason::UnknownType, 5),
        (NakReason::BadLength, 6),
        (NakReason::NotReady, 7),
        (NakReason::BadContent, 8),
    ];
    for (r, b) in reasons {
        assert_eq!((r as u8, NakReason::from_u8(b)), (b, Some(r)));
    }
}
