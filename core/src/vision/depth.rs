//! Depth images (16-bit, millimetres, 0 = no reading) and pinhole intrinsics.

use crate::error::Issues;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Pinhole camera intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl Intrinsics {
    /// Every value problem for a `width × height` image, as `(field, message)`: focal
    /// lengths within `crate::limits::FOCAL_PX` and the principal point on the image.
    pub fn check(&self, width: usize, height: usize) -> Issues {
        let mut out = Issues::new();
        for (field, v) in [("fx", self.fx), ("fy", self.fy)] {
            if let Some(m) = crate::limits::FOCAL_PX.check(v) {
                out.push(field, m);
            }
        }
        for (field, v, side) in [("cx", self.cx, width), ("cy", self.cy, height)] {
            if let Some(m) = crate::limits::Range::new(0.0, side as f64, "px").check(v) {
                out.push(field, format!("{m} (the principal point lies on the {width} × {height} image)"));
            }
        }
        out
    }

    /// The 3D point (mm, camera frame) of pixel `(u, v)` at z-depth `z_mm`.
    pub fn deproject(&self, u: f64, v: f64, z_mm: f64) -> [f64; 3] {
        [(u - self.cx) * z_mm / self.fx, (v - self.cy) * z_mm / self.fy, z_mm]
    }

    /// Parses `fx,fy,cx,cy`.
    pub fn parse(text: &str) -> Result<Self, DepthError> {
        let v: Vec<f64> = text
            .split(',')
            .map(|p| p.trim().parse::<f64>().map_err(|e| DepthError::Intrinsics(format!("`{p}` is not a number: {e}"))))
            .collect::<Result<_, _>>()?;
        match *v.as_slice() {
            [fx, fy, cx, cy] if fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite() => Ok(Self { fx, fy, cx, cy }),
            [_, _, _, _] => Err(DepthError::Intrinsics("focal lengths must be positive and the principal point finite".into())),
            _ => Err(DepthError::Intrinsics(format!("expected four numbers fx,fy,cx,cy, got {}", v.len()))),
        }
    }
}

/// Why a depth image or its intrinsics cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum DepthError {
    /// Intrinsics that are not `fx,fy,cx,cy` with positive focal lengths.
    #[error("{0}")]
    Intrinsics(String),
    /// A FIFO, a device or a folder where the image should be.
    #[error("{}: not a regular file", .0.display())]
    NotRegular(PathBuf),
    /// A file or an image larger than a depth image may be.
    #[error("{}: {why}", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Which bound it passes.
        why: String,
    },
    /// Not a PNG, or not a 16-bit grayscale one.
    #[error("{}: {why}", path.display())]
    NotDepthPng {
        /// The file.
        path: PathBuf,
        /// What it is instead.
        why: String,
    },
    /// Reading or writing failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// An image whose size does not match its data.
    #[error("image size does not match its data")]
    Size,
    /// The PNG encoder failed.
    #[error("{}: {why}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
}

/// A depth image: z-depth in millimetres, row-major, 0 where the sensor has no reading.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DepthImage {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// `height × width` depths, mm.
    pub data: Vec<u16>,
}

impl DepthImage {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: u16) -> Self {
        Self { width, height, data: vec![value; width * height] }
    }

    /// Depth at `(x, y)`, mm.
    pub fn at(&self, x: usize, y: usize) -> u16 {
        self.data[y * self.width + x]
    }

    /// Reads a 16-bit grayscale PNG (millimetres).
    pub fn read_png(path: &Path) -> Result<Self, DepthError> {
        let at = |why: String| DepthError::NotDepthPng { path: path.to_owned(), why };
        match std::fs::metadata(path) {
            Ok(m) if !m.is_file() => return Err(DepthError::NotRegular(path.to_owned())),
            Ok(m) if m.len() > 256 << 20 => {
                return Err(DepthError::TooLarge { path: path.to_owned(), why: format!("{} bytes is too large for a depth image", m.len()) });
            }
            Err(source) => return Err(DepthError::Io { path: path.to_owned(), source }),
            Ok(_) => {}
        }
        // By content, not by extension: a PNG named `.dat` is still a PNG.
        let open = || {
            image::ImageReader::open(path)
                .map_err(|source| DepthError::Io { path: path.to_owned(), source })?
                .with_guessed_format()
                .map_err(|source| DepthError::Io { path: path.to_owned(), source })
        };
        // The size from the header first: a small file may declare a huge image.
        let (w, h) = open()?.into_dimensions().map_err(|e| at(format!("not a readable PNG: {e}")))?;
        let side = crate::limits::MAX_DEPTH_IMAGE_SIDE_PX;
        if w > side || h > side {
            return Err(DepthError::TooLarge { path: path.to_owned(), why: format!("a {w}×{h} px depth image: each side must be at most {side} px") });
        }
        let img = open()?.decode().map_err(|e| at(format!("not a readable PNG: {e}")))?;
        let luma = match img {
            image::DynamicImage::ImageLuma16(l) => l,
            other => return Err(at(format!("expected a 16-bit grayscale depth PNG, got {:?}", other.color()))),
        };
        Ok(Self { width: luma.width() as usize, height: luma.height() as usize, data: luma.into_raw() })
    }

    /// Writes a 16-bit grayscale PNG (millimetres).
    pub fn write_png(&self, path: &Path) -> Result<(), DepthError> {
        let img = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(self.width as u32, self.height as u32, self.data.clone()).ok_or(DepthError::Size)?;
        img.save(path).map_err(|e| DepthError::Encode { path: path.to_owned(), why: e.to_string() })
    }
}
