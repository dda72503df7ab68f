//! Weights image: round trip, and every single-byte flip and every truncation of a valid
//! image is rejected with the error that names what broke; the header layout is pinned byte
//! for byte (a whole tiny image, the victim's and the mask's headers, the shipped files).

use firmware::attack::star::MaskBody;
use firmware::demo::random_victim;
use firmware::image::{self, ImageBody, ImageError, ImageKind, RobotId, HEADER_LEN};
use firmware::pod::F32Pod;
use firmware::policy::{BodyError, VictimBody};
use firmware::rng::FirmwareRng;

/// A byte buffer whose usable part starts 4-byte aligned (the parser views it in place).
struct AlignedBuf {
    raw: Vec<u8>,
    off: usize,
    len: usize,
}

impl AlignedBuf {
    fn from(bytes: &[u8]) -> Self {
        let mut raw = vec![0u8; bytes.len() + 4];
        let off = raw.as_ptr().align_offset(4);
        raw[off..off + bytes.len()].copy_from_slice(bytes);
        Self { raw, off, len: bytes.len() }
    }
    fn get(&self) -> &[u8] {
        &self.raw[self.off..self.off + self.len]
    }
    fn get_mut(&mut self) -> &mut [u8] {
        &mut self.raw[self.off..self.off + self.len]
    }
}

fn victim_flat() -> Vec<f32> {
    let mut flat = vec![0.0f32; VictimBody::LEN];
    random_victim(VictimBody::from_flat_mut(&mut flat).unwrap(), &mut FirmwareRng::seed_from_u64(3));
    flat
}

fn victim_image() -> AlignedBuf {
    let flat = victim_flat();
    let mut out = vec![0u8; VictimBody::IMAGE_LEN];
    let n = image::write(RobotId::Anymal, VictimBody::from_flat(&flat).unwrap(), &mut out).unwrap();
    assert_eq!(n, out.len());
    AlignedBuf::from(&out)
}

#[test]
fn round_trip_gives_back_the_same_body() {
    let flat = victim_flat();
    let img = victim_image();
    let parsed = image::parse::<VictimBody>(img.get()).unwrap();
    assert_eq!(parsed.robot, RobotId::Anymal);
    assert_eq!(parsed.body.as_flat(), &flat[..]);
}

/// The error a corrupted byte at `at` must produce: each header field has its own check,
/// and everything else (body and CRC) is caught by the CRC.
fn flip_is_rejected_correctly(at: usize, err: &ImageError) -> bool {
    match at {
        0..=7 => *err == ImageError::BadMagic,
        8..=9 => matches!(err, ImageError::UnsupportedVersion(_)),
        48..=51 => matches!(err, ImageError::Truncated { .. } | ImageError::TrailingBytes { .. }),
        _ => matches!(err, ImageError::CrcMismatch { .. }),
    }
}

#[test]
fn every_single_byte_flip_is_rejected_with_the_right_error() {
    let img = victim_image();
    let len = img.len;
    // Each byte inverted (0xFF); bytes split over two threads (the CRC of 90 KB per try).
    std::thread::scope(|s| {
        for part in 0..2 {
            let mut img = AlignedBuf::from(img.get());
            s.spawn(move || {
                for at in (part..len).step_by(2) {
                    img.get_mut()[at] ^= 0xFF;
                    let err = image::parse::<VictimBody>(img.get()).unwrap_err();
                    img.get_mut()[at] ^= 0xFF;
                    assert!(flip_is_rejected_correctly(at, &err), "flip at byte {at} gave {err:?}");
                }
            });
        }
    });
    // Single-bit flips of the header and the CRC.
    let mut img = img;
    for at in (0..HEADER_LEN).chain(len - 4..len) {
        for bit in 0..8 {
            img.get_mut()[at] ^= 1 << bit;
            let err = image::parse::<VictimBody>(img.get()).unwrap_err();
            img.get_mut()[at] ^= 1 << bit;
            assert!(flip_is_rejected_correctly(at, &err), "bit {bit} at byte {at} gave {err:?}");
        }
    }
}

#[test]
fn every_truncation_is_rejected_as_truncated() {
    let img = victim_image();
    for n in 0..img.len {
        let err = image::parse::<VictimBody>(&img.get()[..n]).unwrap_err();
        assert!(matches!(err, ImageError::Truncated { got, .. } if got == n), "prefix {n}: {err:?}");
    }
}

/// Re-signs an image after an edit, so that semantic checks behind the CRC are reached.
fn resign(bytes: &mut [u8]) {
    let n = bytes.len();
    let crc = firmware::crc32::crc32(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn semantic_errors_behind_a_valid_crc() {
    let mut img = victim_image();
    img.get_mut()[10] = 2; // kind: STAR mask
    resign(img.get_mut());
    assert!(matches!(
        image::parse::<VictimBody>(img.get()),
        Err(ImageError::WrongKind { expected: 1, found: 2 })
    ));

    let mut img = victim_image();
    img.get_mut()[12] = 9; // robot id
    resign(img.get_mut());
    assert_eq!(image::parse::<VictimBody>(img.get()).unwrap_err(), ImageError::UnknownRobot(9));

    let mut img = victim_image();
    img.get_mut()[20] = 64; // second width 128 -> 64
    resign(img.get_mut());
    assert_eq!(image::parse::<VictimBody>(img.get()).unwrap_err(), ImageError::ShapeMismatch);

    let mut img = victim_image();
    let at = HEADER_LEN + 4 * 200; // a weight
    img.get_mut()[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    resign(img.get_mut());
    assert_eq!(image::parse::<VictimBody>(img.get()).unwrap_err(), ImageError::NonFinite(200));

    let mut img = victim_image();
    let at = HEADER_LEN + 4 * (34 + 5); // obs_var[5]
    img.get_mut()[at..at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
    resign(img.get_mut());
    assert_eq!(image::parse::<VictimBody>(img.get()).unwrap_err(), ImageError::NegativeVariance(5));
}

#[test]
fn misaligned_and_trailing_bytes_are_rejected() {
    let img = victim_image();
    let mut shifted = vec![0u8; img.len + 5];
    let off = shifted.as_ptr().align_offset(4) + 1;
    shifted[off..off + img.len].copy_from_slice(img.get());
    assert_eq!(image::parse::<VictimBody>(&shifted[off..off + img.len]).unwrap_err(), ImageError::Misaligned);

    let mut longer = img.get().to_vec();
    longer.push(0);
    let longer = AlignedBuf::from(&longer);
    assert!(matches!(image::parse::<VictimBody>(longer.get()), Err(ImageError::TrailingBytes { .. })));
}

#[test]
fn writing_into_a_short_buffer_is_an_error() {
    let flat = victim_flat();
    let mut out = vec![0u8; 100];
    let err = image::write(RobotId::Anymal, VictimBody::from_flat(&flat).unwrap(), &mut out).unwrap_err();
    assert_eq!(err, ImageError::BufferTooSmall { needed: VictimBody::IMAGE_LEN });
}

// ---------------------------------------------------------------------------------------
// Byte fixtures: the layout of `firmware/src/image.rs`'s table, as literal bytes (CRCs
// computed independently, with Python's zlib.crc32), so that a change of layout shows here
// and not only as a round trip that still agrees with itself.

/// A three-value network (`widths` 2 -> 1) to pin a whole image in a few bytes.
#[repr(C)]
#[derive(Debug, PartialEq)]
struct Tiny {
    a: [f32; 2],
    b: f32,
}
firmware::impl_f32_pod!(Tiny => [f32; 2], f32);

impl ImageBody for Tiny {
    const KIND: ImageKind = ImageKind::VictimPolicy;
    fn widths() -> &'static [u32] {
        &[2, 1]
    }
    fn validate_body(&self) -> Result<(), BodyError> {
        Ok(())
    }
}

#[rustfmt::skip]
const TINY_IMAGE: [u8; 72] = [
    0x53, 0x54, 0x41, 0x52, 0x57, 0x49, 0x4D, 0x47, // magic "STARWIMG"
    0x01, 0x00,                                     // format version 1
    0x01, 0x00,                                     // kind 1: victim policy
    0x02, 0x00,                                     // robot 2: Aliengo
    0x02, 0x00,                                     // 2 layer widths
    0x02, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, // widths 2, 1
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // widths 3-8 unused: 0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x03, 0x00, 0x00, 0x00,                         // 3 f32 values
    0x00, 0x00, 0x00, 0x00,                         // reserved
    0x00, 0x00, 0x80, 0x3F,                         // 1.0
    0x00, 0x00, 0x00, 0xC0,                         // -2.0
    0x00, 0x00, 0x00, 0x3F,                         // 0.5
    0xC0, 0x05, 0xE5, 0xF8,                         // CRC-32 of bytes 0..68: 0xF8E505C0
];

#[test]
fn a_whole_tiny_image_is_these_bytes() {
    let body = Tiny { a: [1.0, -2.0], b: 0.5 };
    assert_eq!(Tiny::IMAGE_LEN, TINY_IMAGE.len());
    let mut out = [0u8; 72];
    assert_eq!(image::write(RobotId::Aliengo, &body, &mut out), Ok(72));
    assert_eq!(out, TINY_IMAGE, "write gives exactly the fixture");
    let buf = AlignedBuf::from(&TINY_IMAGE);
    let parsed = image::parse::<Tiny>(buf.get()).unwrap();
    assert_eq!((parsed.robot, parsed.body), (RobotId::Aliengo, &body), "parse of the fixture");
    assert_eq!(firmware::crc32::crc32(&TINY_IMAGE[..68]), 0xF8E5_05C0);
}

#[rustfmt::skip]
const VICTIM_HEADER: [u8; HEADER_LEN] = [
    0x53, 0x54, 0x41, 0x52, 0x57, 0x49, 0x4D, 0x47, // magic
    0x01, 0x00, 0x01, 0x00, 0x01, 0x00,             // version 1, kind 1 (victim), robot 1 (ANYmal)
    0x04, 0x00,                                     // 4 widths
    0x22, 0x00, 0x00, 0x00, 0x80, 0x00, 0x00, 0x00, // 34, 128
    0x80, 0x00, 0x00, 0x00, 0x0C, 0x00, 0x00, 0x00, // 128, 12
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x74, 0x58, 0x00, 0x00,                         // 22644 values
    0x00, 0x00, 0x00, 0x00,                         // reserved
];

#[rustfmt::skip]
const MASK_HEADER: [u8; HEADER_LEN] = [
    0x53, 0x54, 0x41, 0x52, 0x57, 0x49, 0x4D, 0x47, // magic
    0x01, 0x00, 0x02, 0x00, 0x01, 0x00,             // version 1, kind 2 (STAR mask), robot 1
    0x05, 0x00,                                     // 5 widths
    0x22, 0x00, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00, // 34, 64
    0x40, 0x00, 0x00, 0x00, 0x40, 0x00, 0x00, 0x00, // 64, 64
    0x22, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // 34
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x8C, 0x32, 0x00, 0x00,                         // 12940 values
    0x00, 0x00, 0x00, 0x00,                         // reserved
];

#[test]
fn victim_and_mask_headers_are_these_bytes() {
    let img = victim_image();
    assert_eq!(img.get()[..HEADER_LEN], VICTIM_HEADER);
    assert_eq!(VictimBody::IMAGE_LEN, HEADER_LEN + 4 * 22644 + 4);
    let mut flat = vec![0.0f32; MaskBody::LEN];
    firmware::demo::random_mask(
        MaskBody::from_flat_mut(&mut flat).unwrap(),
        &mut FirmwareRng::seed_from_u64(1),
    );
    let mut out = vec![0u8; MaskBody::IMAGE_LEN];
    image::write(RobotId::Anymal, MaskBody::from_flat(&flat).unwrap(), &mut out).unwrap();
    assert_eq!(out[..HEADER_LEN], MASK_HEADER);
    assert_eq!(MaskBody::IMAGE_LEN, HEADER_LEN + 4 * 12940 + 4);
    // The shipped files carry the same headers (robot id aside) and parse.
    let robots = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../robots");
    for (robot, id) in [("anymal", 1u8), ("aliengo", 2)] {
        for (file, header) in [("victim.img", &VICTIM_HEADER), ("mask.img", &MASK_HEADER)] {
            let bytes = std::fs::read(robots.join(robot).join(file)).unwrap();
            let mut want = *header;
            want[12] = id;
            assert_eq!(bytes[..HEADER_LEN], want, "{robot}/{file}");
            let buf = AlignedBuf::from(&bytes);
            let ok = match file {
                "victim.img" => image::parse::<VictimBody>(buf.get()).map(|i| i.robot),
                _ => image::parse::<MaskBody>(buf.get()).map(|i| i.robot),
            };
            assert_eq!(ok.map(|r| r as u8), Ok(id), "{robot}/{file}");
        }
    }
}

/// A body type whose widths do not fit the header's 8 slots (a foreign `ImageBody` impl).
#[repr(C)]
#[derive(Debug)]
struct TooWide([f32; 1]);
firmware::impl_f32_pod!(TooWide => [f32; 1]);

impl ImageBody for TooWide {
    const KIND: ImageKind = ImageKind::VictimPolicy;
    fn widths() -> &'static [u32] {
        &[1; 20]
    }
    fn validate_body(&self) -> Result<(), BodyError> {
        Ok(())
    }
}

#[test]
fn image_write_with_more_widths_than_the_header_holds_is_an_error_not_a_panic() {
    // 20 widths in a 64-byte image used to index past the buffer (a panic) after
    // overwriting the value count and the body.
    let mut out = [0u8; TooWide::IMAGE_LEN];
    assert_eq!(image::write(RobotId::Unspecified, &TooWide([1.0]), &mut out), Err(ImageError::ShapeMismatch));
    // And parse refuses such a type even behind a header that claims 20 widths.
    let mut bytes = TINY_IMAGE[..64].to_vec();
    bytes[14] = 20;
    bytes[48] = 1;
    let n = bytes.len();
    let crc = firmware::crc32::crc32(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    let buf = AlignedBuf::from(&bytes);
    assert_eq!(image::parse::<TooWide>(buf.get()).unwrap_err(), ImageError::ShapeMismatch);
}
