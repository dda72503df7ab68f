//! Weights image: round trip, and every single-byte flip and every truncation of a valid
//! image is rejected with the error that names what broke.

use firmware::demo::random_victim;
use firmware::image::{self, ImageBody, ImageError, RobotId, HEADER_LEN};
use firmware::pod::F32Pod;
use firmware::policy::VictimBody;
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
