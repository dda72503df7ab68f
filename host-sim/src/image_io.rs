//! Weights image files on the host: read into 4-byte aligned memory (the firmware parser
//! views the body in place) and written atomically (temp file + rename).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use firmware::image::{self, Image, ImageBody, ImageError, RobotId};

/// Why an image file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ImageFileError {
    /// Reading or writing failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, not chained: printed once).
        cause: std::io::Error,
    },
    /// The bytes are not a valid image of the expected kind.
    #[error("{path}: {cause}")]
    Image {
        /// The file.
        path: PathBuf,
        /// The cause (in the message, not chained: printed once).
        cause: ImageError,
    },
}

/// The bytes of an image file, starting on a 4-byte boundary.
#[derive(Clone, Debug)]
pub struct ImageBytes {
    raw: Vec<u8>,
    offset: usize,
    len: usize,
    path: PathBuf,
}

impl ImageBytes {
    /// Copies `bytes` into aligned storage (`path` names them in errors).
    pub fn from_bytes(bytes: &[u8], path: impl Into<PathBuf>) -> Self {
        let mut raw = vec![0u8; bytes.len() + 3];
        let offset = raw.as_ptr().align_offset(4);
        raw[offset..offset + bytes.len()].copy_from_slice(bytes);
        Self { raw, offset, len: bytes.len(), path: path.into() }
    }

    /// Reads a file.
    pub fn read(path: &Path) -> Result<Self, ImageFileError> {
        let bytes = fs::read(path).map_err(|cause| ImageFileError::Io { path: path.into(), cause })?;
        Ok(Self::from_bytes(&bytes, path))
    }

    /// The aligned bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.raw[self.offset..self.offset + self.len]
    }

    /// Parses the image as a `B`.
    pub fn parse<B: ImageBody>(&self) -> Result<Image<'_, B>, ImageFileError> {
        image::parse(self.bytes()).map_err(|cause| ImageFileError::Image { path: self.path.clone(), cause })
    }
}

/// Encodes `body` as an image.
pub fn encode<B: ImageBody>(robot: RobotId, body: &B) -> Vec<u8> {
    let mut out = vec![0u8; B::IMAGE_LEN];
    // The buffer has exactly the needed length, so writing cannot fail.
    let n = image::write(robot, body, &mut out).unwrap_or(0);
    out.truncate(n);
    out
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    let tmp = path.with_extension(format!("{}.tmp", std::process::id()));
    {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)
}

/// Encodes and writes an image atomically.
pub fn write_image<B: ImageBody>(path: &Path, robot: RobotId, body: &B) -> Result<(), ImageFileError> {
    write_atomic(path, &encode(robot, body)).map_err(|cause| ImageFileError::Io { path: path.into(), cause })
}
