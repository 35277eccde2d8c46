//! A ROS 2 depth frame made into the cell's: `sensor_msgs/Image` in `16UC1` (mm) or `32FC1`
//! (m), as REP 118 defines them, with the intrinsics from its `sensor_msgs/CameraInfo` K.
//! Everything a driver (or a hostile peer) can get wrong is a [`FrameError`] that says what,
//! never a panic: a wrong encoding, sizes that disagree with each other or with CameraInfo, a
//! frame beyond the size bound, no valid depth at all, an unusable K.

use crate::msgs::{CameraInfo, Image};
use liftcell_core::limits::{MAX_DEPTH_IMAGE_BYTES, MAX_DEPTH_IMAGE_SIDE_PX, MIN_IMAGE_SIDE_PX};
use liftcell_core::vision::{DepthImage, Intrinsics};

/// Why a frame was not used.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameError {
    /// Not a depth encoding REP 118 defines.
    Encoding(String),
    /// The image's own fields disagree (step, data length) or are out of bounds.
    Shape(String),
    /// The image and its CameraInfo disagree on the size.
    InfoMismatch {
        /// The image's width × height.
        image: (u32, u32),
        /// CameraInfo's.
        info: (u32, u32),
    },
    /// No CameraInfo has arrived (the intrinsics come from it, not from the scene).
    NoInfo,
    /// CameraInfo's K is not a usable pinhole matrix.
    Intrinsics(String),
    /// Not one pixel holds a valid depth (all zero, NaN or out of range).
    NoDepth,
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Encoding(e) => write!(f, "encoding `{e}` is not a depth encoding (16UC1 in mm or 32FC1 in m, REP 118)"),
            FrameError::Shape(m) => write!(f, "{m}"),
            FrameError::InfoMismatch { image, info } => write!(f, "the image is {}×{} px but its CameraInfo says {}×{}", image.0, image.1, info.0, info.1),
            FrameError::NoInfo => write!(f, "no CameraInfo has arrived (the intrinsics come from its K)"),
            FrameError::Intrinsics(m) => write!(f, "CameraInfo K: {m}"),
            FrameError::NoDepth => write!(f, "not one pixel holds a valid depth (all zero or NaN)"),
        }
    }
}

/// The intrinsics in a CameraInfo's K (`[fx 0 cx; 0 fy cy; 0 0 1]`), checked: finite,
/// positive focal lengths, the principal point inside the image.
pub fn intrinsics(info: &CameraInfo) -> Result<Intrinsics, FrameError> {
    let k = &info.k;
    let (fx, fy, cx, cy) = (k[0], k[4], k[2], k[5]);
    if k.iter().any(|v| !v.is_finite()) {
        return Err(FrameError::Intrinsics("not finite".into()));
    }
    if !(fx > 0.0 && fy > 0.0 && fx < 1e6 && fy < 1e6) {
        return Err(FrameError::Intrinsics(format!("focal lengths fx = {fx}, fy = {fy} px must be positive and below 10⁶")));
    }
    if !(0.0..=f64::from(info.width)).contains(&cx) || !(0.0..=f64::from(info.height)).contains(&cy) {
        return Err(FrameError::Intrinsics(format!("principal point ({cx}, {cy}) lies outside the {}×{} image", info.width, info.height)));
    }
    Ok(Intrinsics { fx, fy, cx, cy })
}

/// The frame as the cell's depth image (mm, 0 = no reading) and intrinsics.
pub fn depth_frame(image: &Image, info: Option<&CameraInfo>) -> Result<(DepthImage, Intrinsics), FrameError> {
    let info = info.ok_or(FrameError::NoInfo)?;
    let (w, h) = (image.width, image.height);
    if (w, h) != (info.width, info.height) {
        return Err(FrameError::InfoMismatch { image: (w, h), info: (info.width, info.height) });
    }
    let k = intrinsics(info)?;
    let bytes_per_px = match image.encoding.as_str() {
        "16UC1" | "mono16" => 2u64,
        "32FC1" => 4,
        other => return Err(FrameError::Encoding(other.chars().take(40).collect())),
    };
    if w < MIN_IMAGE_SIDE_PX || h < MIN_IMAGE_SIDE_PX || w > MAX_DEPTH_IMAGE_SIDE_PX || h > MAX_DEPTH_IMAGE_SIDE_PX {
        return Err(FrameError::Shape(format!("a {w}×{h} px image: each side must be {MIN_IMAGE_SIDE_PX}–{MAX_DEPTH_IMAGE_SIDE_PX} px")));
    }
    let row = u64::from(w) * bytes_per_px;
    if u64::from(image.step) < row {
        return Err(FrameError::Shape(format!("step {} bytes is shorter than a row of {w} px ({row} bytes)", image.step)));
    }
    let need = u64::from(image.step) * u64::from(h);
    if need > MAX_DEPTH_IMAGE_BYTES {
        return Err(FrameError::Shape(format!("{need} bytes: more than the {MAX_DEPTH_IMAGE_BYTES}-byte bound")));
    }
    if image.data.0.len() as u64 != need {
        return Err(FrameError::Shape(format!("{} data bytes, but step × height = {need}", image.data.0.len())));
    }
    let big = image.is_bigendian != 0;
    let mut data = Vec::with_capacity((w * h) as usize);
    for r in 0..h as usize {
        let line = &image.data.0[r * image.step as usize..][..row as usize];
        if bytes_per_px == 2 {
            data.extend(line.chunks_exact(2).map(|b| if big { u16::from_be_bytes([b[0], b[1]]) } else { u16::from_le_bytes([b[0], b[1]]) }));
        } else {
            data.extend(line.chunks_exact(4).map(|b| {
                let m = if big { f32::from_be_bytes([b[0], b[1], b[2], b[3]]) } else { f32::from_le_bytes([b[0], b[1], b[2], b[3]]) };
                // REP 118: NaN and ±inf are "no reading"; metres to millimetres.
                if m.is_finite() && m > 0.0 { (f64::from(m) * 1000.0).round().min(f64::from(u16::MAX)) as u16 } else { 0 }
            }));
        }
    }
    if data.iter().all(|&v| v == 0) {
        return Err(FrameError::NoDepth);
    }
    Ok((DepthImage { width: w as usize, height: h as usize, data }, k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Header, ImageData};

    fn info(w: u32, h: u32) -> CameraInfo {
        CameraInfo::pinhole(Header::default(), w, h, &Intrinsics { fx: 385.0, fy: 385.0, cx: f64::from(w) / 2.0, cy: f64::from(h) / 2.0 })
    }

    fn image(w: u32, h: u32, encoding: &str, px: &[u8]) -> Image {
        let bpp = px.len() as u32;
        let data = (0..w * h).flat_map(|_| px.iter().copied()).collect();
        Image { header: Header::default(), height: h, width: w, encoding: encoding.into(), is_bigendian: 0, step: w * bpp, data: ImageData(data) }
    }

    #[test]
    fn sixteen_bit_millimetres_and_float_metres_read_the_same() {
        let mm = image(16, 8, "16UC1", &500u16.to_le_bytes());
        let m = image(16, 8, "32FC1", &0.5f32.to_le_bytes());
        let (a, k) = depth_frame(&mm, Some(&info(16, 8))).unwrap();
        let (b, _) = depth_frame(&m, Some(&info(16, 8))).unwrap();
        assert_eq!(a, b);
        assert!(a.data.iter().all(|&v| v == 500));
        assert_eq!((k.fx, k.cx, k.cy), (385.0, 8.0, 4.0));
        // Big-endian data says so.
        let mut be = image(16, 8, "16UC1", &500u16.to_be_bytes());
        be.is_bigendian = 1;
        assert_eq!(depth_frame(&be, Some(&info(16, 8))).unwrap().0, a);
    }

    #[test]
    fn every_bad_frame_is_an_error_that_says_what() {
        let i = info(16, 8);
        let e = |img: &Image, info: Option<&CameraInfo>| depth_frame(img, info).unwrap_err().to_string();
        assert!(e(&image(16, 8, "rgb8", &[1, 2, 3]), Some(&i)).contains("`rgb8` is not a depth encoding"));
        assert!(e(&image(32, 8, "16UC1", &[1, 0]), Some(&i)).contains("32×8 px but its CameraInfo says 16×8"));
        assert!(e(&image(16, 8, "16UC1", &[0, 0]), Some(&i)).contains("not one pixel"));
        assert!(e(&image(16, 8, "32FC1", &f32::NAN.to_le_bytes()), Some(&i)).contains("not one pixel"));
        assert!(e(&image(16, 8, "16UC1", &[1, 0]), None).contains("no CameraInfo"));
        let mut short = image(16, 8, "16UC1", &[1, 0]);
        short.data.0.truncate(100);
        assert!(e(&short, Some(&i)).contains("100 data bytes"));
        let mut narrow = image(16, 8, "16UC1", &[1, 0]);
        narrow.step = 4;
        assert!(e(&narrow, Some(&i)).contains("shorter than a row"));
        let mut bad_k = info(16, 8);
        bad_k.k[0] = f64::NAN;
        assert!(e(&image(16, 8, "16UC1", &[1, 0]), Some(&bad_k)).contains("not finite"));
        let huge = Image { width: 8000, height: 8000, encoding: "16UC1".into(), step: 16000, ..Default::default() };
        assert!(e(&huge, Some(&info(8000, 8000))).contains("4096"));
    }
}
