//! Weights images of run-time-shaped policies (imported networks): format version 2,
//! kind 3. The header is the version-1 header ([`crate::image`]) with version 2 and kind 3;
//! the layer widths in it give the [`Shape`] (2 to 7 widths: 1 to 6 layers), and its
//! reserved word (offset 52, u32) the number of observation-layout sources (1 to 16). The
//! body:
//!
//! | values | field |
//! |---|---|
//! | 2 per layer | activation code and parameter: 0 identity, 1 ReLU, 2 LeakyReLU (slope), 3 ELU (alpha), 4 tanh; the parameter is 0 for the others |
//! | 4 per source | the [`Layout`]: source code ([`SourceKind::code`]), scale, offset, and the constant of a command (0 for the others) |
//! | I, I | `obs_mean`, `obs_var` (the input normaliser; variance >= 0) |
//! | O, O, O | `out_offset`, `out_scale`, `out_std` (`result = offset + scale * y`; std >= 0) |
//! | per layer | weights row-major (`w[out][in]`), then biases |
//!
//! Parsing checks what [`crate::image::parse`] checks (length, magic, version, CRC, kind,
//! robot, alignment, finiteness, variances) plus the shape's bounds, the activations, and a
//! layout as wide as the network's input. The body is viewed in place, as version-1 images
//! are.

use crate::crc32::crc32;
use crate::image::{open_frame, u16_at, u32_at, ImageError, RobotId, HEADER_LEN, MAGIC, MAX_WIDTHS};
use crate::layout::{Layout, LayoutError, Source, SourceKind, MAX_SOURCES};
use crate::pod;
use crate::shaped::{Activation, Layer, Shape, ShapeError, ShapedMlp, MAX_LAYERS};

/// The format version of shaped images.
pub const SHAPED_VERSION: u16 = 2;
/// The kind tag of a shaped policy.
pub const SHAPED_KIND: u16 = 3;

/// A shaped policy's parts, borrowed (from a parsed image, or to be written).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapedParts<'a> {
    /// The network's shape.
    pub shape: Shape,
    /// How the network's input is built (as wide as the shape's input).
    pub layout: Layout,
    /// Normaliser mean of the raw input (length I).
    pub obs_mean: &'a [f32],
    /// Normaliser variance of the raw input (length I, each >= 0).
    pub obs_var: &'a [f32],
    /// Added to the scaled output (length O).
    pub out_offset: &'a [f32],
    /// Multiplies the output (length O).
    pub out_scale: &'a [f32],
    /// The action std in network output units (length O, each >= 0).
    pub out_std: &'a [f32],
    /// The layers' weights and biases ([`ShapedMlp`]'s layout).
    pub params: &'a [f32],
}

/// A parsed shaped image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapedImage<'a> {
    /// The robot the image was made for.
    pub robot: RobotId,
    /// The policy, viewed in place.
    pub parts: ShapedParts<'a>,
}

impl<'a> ShapedImage<'a> {
    /// The network over the image's parameters.
    pub fn network(&self) -> Result<ShapedMlp<'a>, ShapeError> {
        ShapedMlp::new(self.parts.shape, self.parts.params)
    }
}

fn code(a: Activation) -> (f32, f32) {
    match a {
        Activation::Identity => (0.0, 0.0),
        Activation::Relu => (1.0, 0.0),
        Activation::LeakyRelu(slope) => (2.0, slope),
        Activation::Elu(alpha) => (3.0, alpha),
        Activation::Tanh => (4.0, 0.0),
    }
}

/// The activation of a code and parameter; `None` for an unknown code, or a parameter on
/// an activation that takes none. (Slope and alpha ranges are [`Shape::new`]'s to check.)
///
/// Codes and empty parameters are compared bit for bit (so `-0.0` is not `0.0`): a parsed
/// image writes back to the same bytes.
fn activation(code: f32, param: f32) -> Option<Activation> {
    let is = |v: f32| code.to_bits() == v.to_bits();
    let none = param.to_bits() == 0;
    if is(0.0) && none {
        Some(Activation::Identity)
    } else if is(1.0) && none {
        Some(Activation::Relu)
    } else if is(2.0) {
        Some(Activation::LeakyRelu(param))
    } else if is(3.0) {
        Some(Activation::Elu(param))
    } else if is(4.0) && none {
        Some(Activation::Tanh)
    } else {
        None
    }
}

/// Values in the body of a shaped image of `shape` with `layout`.
pub fn body_len(shape: &Shape, layout: &Layout) -> usize {
    2 * shape.layers().len()
        + 4 * layout.sources().len()
        + 2 * shape.inputs()
        + 3 * shape.outputs()
        + shape.param_len()
}

/// Bytes of a shaped image of `shape` with `layout`.
pub fn image_len(shape: &Shape, layout: &Layout) -> usize {
    HEADER_LEN + 4 * body_len(shape, layout) + 4
}

/// Parses and validates a shaped policy image.
pub fn parse(bytes: &[u8]) -> Result<ShapedImage<'_>, ImageError> {
    let (robot, _, body) = open_frame(bytes, SHAPED_VERSION, SHAPED_KIND)?;
    let body = match pod::f32s_from_le_bytes(body) {
        Ok(b) => b,
        Err(pod::BytesError::Misaligned) => return Err(ImageError::Misaligned),
        Err(pod::BytesError::WrongLength) => return Err(ImageError::ShapeMismatch),
    };
    let shape = shape_of(bytes, body)?;
    if let Some(i) = body.iter().position(|v| !v.is_finite()) {
        return Err(ImageError::NonFinite(i));
    }
    let layout = layout_of(bytes, body, &shape)?;
    if body.len() != body_len(&shape, &layout) {
        return Err(ImageError::ShapeMismatch);
    }
    let parts = split(shape, layout, body);
    if let Some(i) = parts.obs_var.iter().position(|v| *v < 0.0) {
        return Err(ImageError::NegativeVariance(i));
    }
    if let Some(i) = parts.out_std.iter().position(|v| *v < 0.0) {
        return Err(ImageError::NegativeStd(i));
    }
    Ok(ShapedImage { robot, parts })
}

/// The shape from the header's widths and the body's activation table.
fn shape_of(bytes: &[u8], body: &[f32]) -> Result<Shape, ImageError> {
    let n = usize::from(u16_at(bytes, 14));
    if !(2..=MAX_WIDTHS).contains(&n) || n - 1 > MAX_LAYERS {
        return Err(ImageError::ShapeMismatch);
    }
    // The header's unused width slots are 0, as `write` leaves them.
    if (n..MAX_WIDTHS).any(|k| u32_at(bytes, 16 + 4 * k) != 0) {
        return Err(ImageError::ShapeMismatch);
    }
    let mut layers = [Layer { inputs: 0, outputs: 0, activation: Activation::Identity }; MAX_LAYERS];
    for (k, layer) in layers.iter_mut().enumerate().take(n - 1) {
        let width =
            |j: usize| u16::try_from(u32_at(bytes, 16 + 4 * j)).map_err(|_| ImageError::ShapeMismatch);
        let (c, p) = match (body.get(2 * k), body.get(2 * k + 1)) {
            (Some(c), Some(p)) => (*c, *p),
            _ => return Err(ImageError::ShapeMismatch),
        };
        let activation = activation(c, p).ok_or(ImageError::BadActivation(k))?;
        *layer = Layer { inputs: width(k)?, outputs: width(k + 1)?, activation };
    }
    Shape::new(&layers[..n - 1]).map_err(|e| match e {
        ShapeError::Activation(k) => ImageError::BadActivation(k),
        _ => ImageError::ShapeMismatch,
    })
}

/// The layout from the header's source count and the body's source table, checked against
/// the network's input width.
fn layout_of(bytes: &[u8], body: &[f32], shape: &Shape) -> Result<Layout, ImageError> {
    let count = u32_at(bytes, 52) as usize;
    if !(1..=MAX_SOURCES).contains(&count) {
        return Err(ImageError::BadLayout(LayoutError::SourceCount(count)));
    }
    let start = 2 * shape.layers().len();
    let table = body.get(start..start + 4 * count).ok_or(ImageError::ShapeMismatch)?;
    let mut sources = [Source::plain(SourceKind::Height); MAX_SOURCES];
    for (k, (s, v)) in sources.iter_mut().zip(table.chunks_exact(4)).enumerate() {
        let code = v[0] as u8;
        // Codes are small integers stored exactly; an empty parameter is +0.0, bit for bit.
        let kind = match SourceKind::from_code(code, v[3]) {
            Some(kind) if f32::from(code).to_bits() == v[0].to_bits() => kind,
            _ => return Err(ImageError::BadSource(k)),
        };
        if !matches!(kind, SourceKind::Command(_)) && v[3].to_bits() != 0 {
            return Err(ImageError::BadSource(k));
        }
        *s = Source { kind, scale: v[1], offset: v[2] };
    }
    let layout = Layout::new(&sources[..count]).map_err(ImageError::BadLayout)?;
    if layout.width() != shape.inputs() {
        return Err(ImageError::LayoutWidth { layout: layout.width(), inputs: shape.inputs() });
    }
    Ok(layout)
}

/// The body's parts (its length checked against `shape` and `layout` first).
fn split(shape: Shape, layout: Layout, body: &[f32]) -> ShapedParts<'_> {
    let (i, o) = (shape.inputs(), shape.outputs());
    let rest = body.get(2 * shape.layers().len() + 4 * layout.sources().len()..).unwrap_or(&[]);
    let (obs_mean, rest) = rest.split_at(i.min(rest.len()));
    let (obs_var, rest) = rest.split_at(i.min(rest.len()));
    let (out_offset, rest) = rest.split_at(o.min(rest.len()));
    let (out_scale, rest) = rest.split_at(o.min(rest.len()));
    let (out_std, params) = rest.split_at(o.min(rest.len()));
    ShapedParts { shape, layout, obs_mean, obs_var, out_offset, out_scale, out_std, params }
}

/// Writes a shaped image of `parts` into `out`; returns the bytes written
/// ([`image_len`]). Parts whose lengths disagree with the shape are
/// [`ImageError::ShapeMismatch`].
pub fn write(robot: RobotId, parts: &ShapedParts<'_>, out: &mut [u8]) -> Result<usize, ImageError> {
    let shape = &parts.shape;
    let (i, o) = (shape.inputs(), shape.outputs());
    let lengths_ok = parts.obs_mean.len() == i
        && parts.obs_var.len() == i
        && [parts.out_offset, parts.out_scale, parts.out_std].iter().all(|v| v.len() == o)
        && parts.params.len() == shape.param_len()
        && !shape.layers().is_empty();
    if !lengths_ok {
        return Err(ImageError::ShapeMismatch);
    }
    let layout = &parts.layout;
    if layout.width() != i {
        return Err(ImageError::LayoutWidth { layout: layout.width(), inputs: i });
    }
    let len = image_len(shape, layout);
    let count = u32::try_from(body_len(shape, layout)).map_err(|_| ImageError::ShapeMismatch)?;
    let out = out.get_mut(..len).ok_or(ImageError::BufferTooSmall { needed: len })?;
    out.fill(0);
    out[..8].copy_from_slice(&MAGIC);
    out[8..10].copy_from_slice(&SHAPED_VERSION.to_le_bytes());
    out[10..12].copy_from_slice(&SHAPED_KIND.to_le_bytes());
    out[12..14].copy_from_slice(&(robot as u16).to_le_bytes());
    let layers = shape.layers();
    out[14..16].copy_from_slice(&(layers.len() as u16 + 1).to_le_bytes());
    let widths = core::iter::once(layers[0].inputs).chain(layers.iter().map(|l| l.outputs));
    for (k, w) in widths.enumerate() {
        out[16 + 4 * k..20 + 4 * k].copy_from_slice(&u32::from(w).to_le_bytes());
    }
    out[48..52].copy_from_slice(&count.to_le_bytes());
    out[52..56].copy_from_slice(&(layout.sources().len() as u32).to_le_bytes());
    let mut at = HEADER_LEN;
    let mut put = |v: f32| {
        out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        at += 4;
    };
    for l in layers {
        let (c, p) = code(l.activation);
        put(c);
        put(p);
    }
    for s in layout.sources() {
        [f32::from(s.kind.code()), s.scale, s.offset, s.kind.param()].into_iter().for_each(&mut put);
    }
    for part in
        [parts.obs_mean, parts.obs_var, parts.out_offset, parts.out_scale, parts.out_std, parts.params]
    {
        part.iter().for_each(|v| put(*v));
    }
    let crc = crc32(&out[..len - 4]);
    out[len - 4..].copy_from_slice(&crc.to_le_bytes());
    Ok(len)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec;
    use std::vec::Vec;

    use super::*;
    use crate::image::Aligned;

    fn small() -> Shape {
        let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
        Shape::new(&[l(5, 7, Activation::Elu(1.0)), l(7, 3, Activation::Identity)])
            .unwrap_or_else(|e| panic!("{e:?}"))
    }

    /// Five inputs: the up axis, the height and one command.
    fn small_layout() -> Layout {
        let s = |kind, scale| Source { kind, scale, offset: 0.0 };
        Layout::new(&[
            s(SourceKind::UpAxis, -1.0),
            s(SourceKind::Height, 2.0),
            s(SourceKind::Command(0.5), 1.0),
        ])
        .unwrap_or_else(|e| panic!("{e}"))
    }

    /// 2 * 2 activation values + 4 * 3 layout values + 2 * 5 + 3 * 3 + (5 * 7 + 7) + (7 * 3
    /// + 3) = 101 values.
    const SMALL_LEN: usize = HEADER_LEN + 4 * 101 + 4;

    struct Owned {
        shape: Shape,
        values: Vec<Vec<f32>>,
    }

    impl Owned {
        fn new(shape: Shape) -> Self {
            let (i, o) = (shape.inputs(), shape.outputs());
            let params: Vec<f32> = (0..shape.param_len()).map(|k| ((k % 97) as f32 - 48.0) * 1e-3).collect();
            Self {
                shape,
                values: vec![vec![0.1; i], vec![2.0; i], vec![0.5; o], vec![0.25; o], vec![1.0; o], params],
            }
        }
        fn parts(&self) -> ShapedParts<'_> {
            let v = &self.values;
            ShapedParts {
                shape: self.shape,
                layout: if self.shape.inputs() == 5 { small_layout() } else { Layout::victim() },
                obs_mean: &v[0],
                obs_var: &v[1],
                out_offset: &v[2],
                out_scale: &v[3],
                out_std: &v[4],
                params: &v[5],
            }
        }
    }

    fn written(owned: &Owned) -> Aligned<[u8; SMALL_LEN]> {
        let mut buf = Aligned([0u8; SMALL_LEN]);
        let n = write(RobotId::Aliengo, &owned.parts(), &mut buf.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(n, SMALL_LEN);
        buf
    }

    fn refix(b: &mut [u8]) {
        let len = b.len();
        let crc = crc32(&b[..len - 4]);
        b[len - 4..].copy_from_slice(&crc.to_le_bytes());
    }

    #[test]
    fn round_trip_keeps_every_value_and_the_shape() {
        let owned = Owned::new(small());
        assert_eq!(image_len(&owned.shape, &small_layout()), SMALL_LEN);
        let buf = written(&owned);
        let img = parse(&buf.0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(img.robot, RobotId::Aliengo);
        assert_eq!(img.parts, owned.parts());
        assert_eq!(img.network().map(|n| n.shape().macs()), Ok(5 * 7 + 7 * 3));
        // A legged_gym actor (48 -> 512 -> 256 -> 128 -> 12, ELU) fits the format.
        let e = Activation::Elu(1.0);
        let l = |i, o, a| Layer { inputs: i, outputs: o, activation: a };
        let big =
            Shape::new(&[l(48, 512, e), l(512, 256, e), l(256, 128, e), l(128, 12, Activation::Identity)]);
        let big = big.unwrap_or_else(|e| panic!("{e:?}"));
        let legged = Layout::new(&[Source::plain(SourceKind::JointVel); 4]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(body_len(&big, &legged), 2 * 4 + 4 * 4 + 2 * 48 + 3 * 12 + big.param_len());
    }

    #[test]
    fn corrupt_or_inconsistent_images_are_refused() {
        let owned = Owned::new(small());
        let good = written(&owned);
        let check = |edit: &dyn Fn(&mut [u8]), fix_crc: bool| {
            let mut b = Aligned(good.0);
            edit(&mut b.0);
            if fix_crc {
                refix(&mut b.0);
            }
            parse(&b.0).map(|_| ())
        };
        let at = |k: usize| HEADER_LEN + 4 * k;
        let put = |b: &mut [u8], k: usize, v: f32| b[at(k)..at(k) + 4].copy_from_slice(&v.to_le_bytes());
        assert!(matches!(check(&|b| b[at(20)] ^= 1, false), Err(ImageError::CrcMismatch { .. })));
        assert_eq!(check(&|b| put(b, 2, 9.0), true), Err(ImageError::BadActivation(1)), "unknown code");
        assert_eq!(
            check(&|b| put(b, 1, -1.0), true),
            Err(ImageError::BadActivation(0)),
            "negative ELU alpha"
        );
        assert!(matches!(check(&|b| put(b, 80, f32::NAN), true), Err(ImageError::NonFinite(80))));
        assert_eq!(check(&|b| put(b, 16 + 5, -1.0), true), Err(ImageError::NegativeVariance(0)));
        // The layout: an unknown source code, a fractional one, a value on a non-command,
        // no sources, and one source too few for the network's five inputs.
        assert_eq!(check(&|b| put(b, 4, 9.0), true), Err(ImageError::BadSource(0)));
        assert_eq!(check(&|b| put(b, 4, 1.5), true), Err(ImageError::BadSource(0)));
        assert_eq!(check(&|b| put(b, 4 + 3, 1.0), true), Err(ImageError::BadSource(0)));
        let sources = |n: u32| move |b: &mut [u8]| b[52..56].copy_from_slice(&n.to_le_bytes());
        assert_eq!(
            check(&sources(0), true),
            Err(ImageError::BadLayout(crate::layout::LayoutError::SourceCount(0)))
        );
        assert_eq!(check(&sources(2), true), Err(ImageError::LayoutWidth { layout: 4, inputs: 5 }));
        let wrong = ShapedParts { layout: Layout::victim(), ..owned.parts() };
        assert_eq!(
            write(RobotId::Anymal, &wrong, &mut [0u8; SMALL_LEN]),
            Err(ImageError::LayoutWidth { layout: 34, inputs: 5 })
        );
        let width = |b: &mut [u8]| b[20..24].copy_from_slice(&8u32.to_le_bytes());
        assert_eq!(check(&width, true), Err(ImageError::ShapeMismatch), "widths against the body");
        let slot = |b: &mut [u8]| b[16 + 4 * 6..20 + 4 * 6].copy_from_slice(&1u32.to_le_bytes());
        assert_eq!(check(&slot, true), Err(ImageError::ShapeMismatch), "an unused width slot set");
        assert_eq!(check(&|b| put(b, 0, -0.0), true), Err(ImageError::BadActivation(0)), "-0.0 is no code");
        let v1 = |b: &mut [u8]| b[8..10].copy_from_slice(&1u16.to_le_bytes());
        assert_eq!(check(&v1, true), Err(ImageError::UnsupportedVersion(1)));
        let victim = |b: &mut [u8]| b[10..12].copy_from_slice(&1u16.to_le_bytes());
        assert_eq!(check(&victim, true), Err(ImageError::WrongKind { expected: 3, found: 1 }));
        assert!(matches!(parse(&good.0[..SMALL_LEN - 1]), Err(ImageError::Truncated { .. })));
        let mut buf = [0u8; SMALL_LEN];
        let short = ShapedParts { obs_mean: &[0.0; 3], ..owned.parts() };
        assert_eq!(write(RobotId::Anymal, &short, &mut buf), Err(ImageError::ShapeMismatch));
        let needed = SMALL_LEN;
        assert_eq!(
            write(RobotId::Anymal, &owned.parts(), &mut [0u8; 10]),
            Err(ImageError::BufferTooSmall { needed })
        );
    }
}
