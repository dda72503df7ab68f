//! The weights image: a little-endian binary format for a trained network.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `b"STARWIMG"` |
//! | 8 | 2 | format version (u16, currently 1) |
//! | 10 | 2 | kind (u16): 1 = victim policy, 2 = STAR mask network, 3 = victim critic, 4 = optimal-attack adversary, 5 = PA-AD director |
//! | 12 | 2 | robot id (u16): 0 = unspecified, 1 = ANYmal, 2 = Aliengo |
//! | 14 | 2 | number of layer widths `n` (u16, 2..=8) |
//! | 16 | 32 | layer widths (8 x u32; the first `n` used, the rest 0), e.g. 34, 128, 128, 12 |
//! | 48 | 4 | number of f32 values `N` that follow (u32) |
//! | 52 | 4 | reserved, 0 |
//! | 56 | 4N | the body: `obs_mean[I]`, `obs_var[I]`, `out_offset[O]`, `out_scale[O]`, `out_std[O]`, then each layer's weights (row-major, `w[out][in]`) and biases, first layer first |
//! | 56 + 4N | 4 | CRC-32 (IEEE) of bytes `0 .. 56 + 4N` |
//!
//! Parsing checks, in this order: length (truncated), magic, version, declared length, CRC,
//! kind, shape, alignment, finiteness and variances. The body is then viewed in place: no
//! copy, no allocation (it stays in flash on the MCU). The slice must start 4-byte aligned:
//! wrap an `include_bytes!` in [`Aligned`].

use core::fmt;

use crate::crc32::crc32;
use crate::pod::{self, F32Pod};
use crate::policy::BodyError;

/// The 8 magic bytes.
pub const MAGIC: [u8; 8] = *b"STARWIMG";
/// The format version this firmware reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Header length (bytes); the body starts here, 4-byte aligned.
pub const HEADER_LEN: usize = 56;
/// Most layer widths a header can list.
pub const MAX_WIDTHS: usize = 8;

/// What an image holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum ImageKind {
    /// A victim policy ([`crate::policy::VictimBody`]).
    VictimPolicy = 1,
    /// A STAR mask network.
    StarMask = 2,
    /// The victim's value network ([`crate::attack::critic::CriticBody`]).
    VictimCritic = 3,
    /// An optimal-attack adversary ([`crate::attack::optimal::AdversaryBody`]).
    OptimalAdversary = 4,
    /// A PA-AD director ([`crate::attack::paad::DirectorBody`]).
    PaAdDirector = 5,
}

/// Which robot an image was trained for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum RobotId {
    /// Not tied to a robot (tests, demos).
    Unspecified = 0,
    /// ANYmal B.
    Anymal = 1,
    /// Unitree Aliengo.
    Aliengo = 2,
}

impl RobotId {
    fn from_u16(v: u16) -> Option<Self> {
        match v {
            0 => Some(Self::Unspecified),
            1 => Some(Self::Anymal),
            2 => Some(Self::Aliengo),
            _ => None,
        }
    }
}

/// Why an image was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageError {
    /// Shorter than its header, or than the length its header declares.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// Longer than the length its header declares.
    TrailingBytes {
        /// Bytes expected.
        expected: usize,
        /// Bytes given.
        got: usize,
    },
    /// The first 8 bytes are not `STARWIMG`.
    BadMagic,
    /// A format version this firmware does not read.
    UnsupportedVersion(u16),
    /// The stored CRC does not match the content.
    CrcMismatch {
        /// CRC stored in the image.
        stored: u32,
        /// CRC of the content.
        computed: u32,
    },
    /// The image holds another kind of network.
    WrongKind {
        /// Kind expected.
        expected: u16,
        /// Kind found.
        found: u16,
    },
    /// An unknown robot id.
    UnknownRobot(u16),
    /// The layer widths or value count differ from the firmware's network.
    ShapeMismatch,
    /// The image does not start on a 4-byte boundary (see [`Aligned`]).
    Misaligned,
    /// A value (index into the body) is NaN or infinite.
    NonFinite(usize),
    /// A normaliser variance (input index) is negative.
    NegativeVariance(usize),
    /// An output standard deviation (output index) is negative.
    NegativeStd(usize),
    /// Layer `k`'s activation code or parameter is unknown or out of range (shaped images).
    BadActivation(usize),
    /// Layout source `k`'s code is unknown, or a non-command carries a value (shaped images).
    BadSource(usize),
    /// The observation layout is invalid (shaped images).
    BadLayout(crate::layout::LayoutError),
    /// The layout builds another number of inputs than the network takes (shaped images).
    LayoutWidth {
        /// Values the layout builds.
        layout: usize,
        /// The network's input width.
        inputs: usize,
    },
    /// The output buffer is too small to write the image.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, got } => {
                write!(f, "truncated weights image: {got} bytes, need {needed}")
            }
            Self::TrailingBytes { expected, got } => {
                write!(f, "weights image has {got} bytes, its header declares {expected}")
            }
            Self::BadMagic => f.write_str("not a weights image (bad magic)"),
            Self::UnsupportedVersion(v) => write!(
                f,
                "weights image format version {v}, this firmware reads {FORMAT_VERSION} (and {} for shaped policies)",
                crate::shaped_image::SHAPED_VERSION
            ),
            Self::CrcMismatch { stored, computed } => {
                write!(f, "weights image is corrupt: CRC {computed:#010x}, stored {stored:#010x}")
            }
            Self::WrongKind { expected, found } => {
                write!(f, "weights image holds kind {found}, expected kind {expected}")
            }
            Self::UnknownRobot(r) => write!(f, "weights image names unknown robot id {r}"),
            Self::ShapeMismatch => {
                f.write_str("weights image layer shapes differ from the firmware's network")
            }
            Self::Misaligned => f.write_str("weights image is not 4-byte aligned in memory"),
            Self::NonFinite(i) => write!(f, "weights image value {i} is not finite"),
            Self::NegativeVariance(i) => write!(f, "weights image variance {i} is negative"),
            Self::NegativeStd(i) => write!(f, "weights image output std {i} is negative"),
            Self::BadActivation(k) => write!(f, "weights image layer {k} has an unknown or invalid activation"),
            Self::BadSource(k) => write!(f, "weights image layout source {k} has an unknown code or a stray value"),
            Self::BadLayout(e) => write!(f, "weights image layout: {e}"),
            Self::LayoutWidth { layout, inputs } => {
                write!(f, "the observation layout builds {layout} values, the network takes {inputs}")
            }
            Self::BufferTooSmall { needed } => write!(f, "need a {needed}-byte buffer"),
        }
    }
}

impl core::error::Error for ImageError {}

impl From<BodyError> for ImageError {
    fn from(e: BodyError) -> Self {
        match e {
            BodyError::NonFinite(i) => Self::NonFinite(i),
            BodyError::NegativeVariance(i) => Self::NegativeVariance(i),
            BodyError::NegativeStd(i) => Self::NegativeStd(i),
        }
    }
}

/// A network type that a weights image can carry.
pub trait ImageBody: F32Pod {
    /// The kind tag.
    const KIND: ImageKind;
    /// Layer widths, input first.
    fn widths() -> &'static [u32];
    /// Semantic checks after the structural ones.
    fn validate_body(&self) -> Result<(), BodyError>;
    /// Total image length in bytes.
    const IMAGE_LEN: usize = HEADER_LEN + 4 * Self::LEN + 4;
}

/// Widths of an `Mlp<I, H, O, M>`: I, H (M + 1 times), O.
pub const fn mlp_widths<const I: usize, const H: usize, const O: usize, const M: usize>() -> [u32; MAX_WIDTHS]
{
    let mut w = [0u32; MAX_WIDTHS];
    w[0] = I as u32;
    let mut k = 0;
    while k <= M {
        w[1 + k] = H as u32;
        k += 1;
    }
    w[M + 2] = O as u32;
    w
}

/// Implements [`ImageBody`] for a concrete [`NetBody`] type alias.
#[macro_export]
#[doc(hidden)]
macro_rules! impl_image_body {
    ($ty:ty, $kind:expr, $i:expr, $h:expr, $o:expr, $m:expr) => {
        impl $crate::image::ImageBody for $ty {
            const KIND: $crate::image::ImageKind = $kind;
            fn widths() -> &'static [u32] {
                const W: [u32; $crate::image::MAX_WIDTHS] = $crate::image::mlp_widths::<$i, $h, $o, $m>();
                &W[..$m + 3]
            }
            fn validate_body(&self) -> Result<(), $crate::policy::BodyError> {
                self.validate()
            }
        }
    };
}

crate::impl_image_body!(crate::policy::VictimBody, ImageKind::VictimPolicy, 34, 128, 12, 1);

/// A parsed image: its header fields and the body, viewed in place.
#[derive(Debug)]
pub struct Image<'a, B> {
    /// The robot the image was made for.
    pub robot: RobotId,
    /// The network and its statistics.
    pub body: &'a B,
}

pub(crate) fn u16_at(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(&[x, y]) => u16::from_le_bytes([x, y]),
        _ => 0,
    }
}

pub(crate) fn u32_at(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(&[x, y, z, w]) => u32::from_le_bytes([x, y, z, w]),
        _ => 0,
    }
}

/// The checks every image shares, in order: length (truncated), magic, `version`, declared
/// length, CRC, `kind`, robot id. Returns the robot, the declared value count and the body's
/// bytes (between the header and the CRC).
pub(crate) fn open_frame(
    bytes: &[u8],
    version: u16,
    kind: u16,
) -> Result<(RobotId, usize, &[u8]), ImageError> {
    if bytes.len() < HEADER_LEN + 4 {
        return Err(ImageError::Truncated { needed: HEADER_LEN + 4, got: bytes.len() });
    }
    if bytes[..8] != MAGIC {
        return Err(ImageError::BadMagic);
    }
    let found = u16_at(bytes, 8);
    if found != version {
        return Err(ImageError::UnsupportedVersion(found));
    }
    let count = u32_at(bytes, 48) as usize;
    let expected = count.saturating_mul(4).saturating_add(HEADER_LEN + 4);
    if bytes.len() < expected {
        return Err(ImageError::Truncated { needed: expected, got: bytes.len() });
    }
    if bytes.len() > expected {
        return Err(ImageError::TrailingBytes { expected, got: bytes.len() });
    }
    let (content, crc) = bytes.split_at(expected - 4);
    let (stored, computed) = (u32_at(crc, 0), crc32(content));
    if stored != computed {
        return Err(ImageError::CrcMismatch { stored, computed });
    }
    let found = u16_at(bytes, 10);
    if found != kind {
        return Err(ImageError::WrongKind { expected: kind, found });
    }
    let robot = RobotId::from_u16(u16_at(bytes, 12)).ok_or(ImageError::UnknownRobot(u16_at(bytes, 12)))?;
    Ok((robot, count, &content[HEADER_LEN..]))
}

/// Parses and validates an image holding a `B`.
pub fn parse<B: ImageBody>(bytes: &[u8]) -> Result<Image<'_, B>, ImageError> {
    let (robot, count, body) = open_frame(bytes, FORMAT_VERSION, B::KIND as u16)?;
    check_shape::<B>(bytes, count)?;
    let body: &B = match pod::from_le_bytes(body) {
        Ok(b) => b,
        Err(pod::BytesError::Misaligned) => return Err(ImageError::Misaligned),
        Err(pod::BytesError::WrongLength) => return Err(ImageError::ShapeMismatch),
    };
    body.validate_body()?;
    Ok(Image { robot, body })
}

/// Whether a network's layer widths fit the header (2 to [`MAX_WIDTHS`] of them). The
/// firmware's own networks do; [`ImageBody`] is a public trait, so the image code checks.
fn widths_fit(widths: &[u32]) -> bool {
    (2..=MAX_WIDTHS).contains(&widths.len())
}

fn check_shape<B: ImageBody>(bytes: &[u8], count: usize) -> Result<(), ImageError> {
    let widths = B::widths();
    if !widths_fit(widths) {
        return Err(ImageError::ShapeMismatch);
    }
    if u16_at(bytes, 14) as usize != widths.len() || count != B::LEN || u32_at(bytes, 52) != 0 {
        return Err(ImageError::ShapeMismatch);
    }
    for k in 0..MAX_WIDTHS {
        if u32_at(bytes, 16 + 4 * k) != widths.get(k).copied().unwrap_or(0) {
            return Err(ImageError::ShapeMismatch);
        }
    }
    Ok(())
}

/// Writes an image of `body` into `out`; returns the number of bytes written
/// (`B::IMAGE_LEN`). A body type whose layer widths do not fit the header (more than
/// [`MAX_WIDTHS`], or fewer than 2) or whose value count does not fit its u32 is
/// [`ImageError::ShapeMismatch`]: the widths would otherwise overwrite the count and the body,
/// or run past a small buffer.
pub fn write<B: ImageBody>(robot: RobotId, body: &B, out: &mut [u8]) -> Result<usize, ImageError> {
    let widths = B::widths();
    let count = u32::try_from(B::LEN).map_err(|_| ImageError::ShapeMismatch)?;
    if !widths_fit(widths) {
        return Err(ImageError::ShapeMismatch);
    }
    let len = B::IMAGE_LEN;
    let out = out.get_mut(..len).ok_or(ImageError::BufferTooSmall { needed: len })?;
    out.fill(0);
    out[..8].copy_from_slice(&MAGIC);
    out[8..10].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    out[10..12].copy_from_slice(&(B::KIND as u16).to_le_bytes());
    out[12..14].copy_from_slice(&(robot as u16).to_le_bytes());
    out[14..16].copy_from_slice(&(widths.len() as u16).to_le_bytes());
    for (k, w) in widths.iter().enumerate() {
        out[16 + 4 * k..20 + 4 * k].copy_from_slice(&w.to_le_bytes());
    }
    out[48..52].copy_from_slice(&count.to_le_bytes());
    out[HEADER_LEN..len - 4].copy_from_slice(pod::as_le_bytes(body));
    let crc = crc32(&out[..len - 4]);
    out[len - 4..].copy_from_slice(&crc.to_le_bytes());
    Ok(len)
}

/// A 4-byte aligned wrapper for data embedded with `include_bytes!`:
/// `static IMG: &Aligned<[u8]> = &Aligned(*include_bytes!("victim.img"));`
#[repr(C, align(4))]
pub struct Aligned<T: ?Sized>(pub T);
