//! The depth pipeline itself.

use super::depth::{DepthError, DepthImage, Intrinsics};
use crate::error::Issues;
use image::{GrayImage, Luma, Rgb, RgbImage};
use imageproc::contours::{BorderType, find_contours};
use nalgebra::{Matrix2, SymmetricEigen};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Parameters of the pipeline (docs/design.md §3 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionParams {
    /// Keep difference pixels strictly above this, mm.
    pub threshold_mm: u16,
    /// Side of the square opening kernel, px.
    pub kernel_px: u8,
    /// Erosions, then as many dilations.
    pub open_iterations: usize,
    /// Smallest contour area kept, px².
    pub min_area_px: f64,
    /// Largest contour area kept, px².
    pub max_area_px: f64,
    /// Side of the median window for heights and depths, px.
    pub median_window_px: usize,
}

impl Default for VisionParams {
    fn default() -> Self {
        Self { threshold_mm: 15, kernel_px: 2, open_iterations: 5, min_area_px: 500.0, max_area_px: 1e5, median_window_px: 5 }
    }
}

impl VisionParams {
    /// Every value problem, as `(field, message)`: the bounds of `crate::limits`, and a
    /// contour-area range that keeps something. The scene's food types, `liftcell vision`
    /// and Python's `vision.measure` all check parameters here.
    pub fn check(&self) -> Issues {
        let mut out = Issues::new();
        out.count("open_iterations", self.open_iterations as u64, crate::limits::OPEN_ITERATIONS);
        out.count("median_window_px", self.median_window_px as u64, crate::limits::MEDIAN_WINDOW_PX);
        out.count("kernel_px", u64::from(self.kernel_px), crate::limits::KERNEL_PX);
        if !(self.min_area_px.is_finite() && self.max_area_px.is_finite() && 0.0 <= self.min_area_px && self.min_area_px < self.max_area_px) {
            out.push("min_area_px", format!("contour areas must satisfy 0 ≤ min_area_px < max_area_px, got [{}, {}]", self.min_area_px, self.max_area_px));
        }
        out
    }
}

/// Why no features came out. Each is an answer the episode handles, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// An image has no pixels.
    #[error("empty depth image")]
    EmptyImage,
    /// An image too small to hold an object (the opening and the contour search need an
    /// interior).
    #[error("depth image of {width}×{height} px is too small; at least {min}×{min}")]
    TooSmall {
        /// Width, px.
        width: usize,
        /// Height, px.
        height: usize,
        /// Smallest side accepted, px.
        min: usize,
    },
    /// Reference and object images differ in size.
    #[error("reference is {ref_w}×{ref_h} but the object image is {obj_w}×{obj_h}")]
    SizeMismatch {
        /// Reference width.
        ref_w: usize,
        /// Reference height.
        ref_h: usize,
        /// Object width.
        obj_w: usize,
        /// Object height.
        obj_h: usize,
    },
    /// Nothing rises above the threshold.
    #[error("no object: no pixel is more than the threshold closer than the reference")]
    NoObject,
    /// Every candidate touches the image border (it may be cut off).
    #[error("the object touches the image border")]
    TouchesBorder,
    /// Every contour is below the area filter.
    #[error("contour too small: largest area {area_px:.0} px² < {min_px:.0} px²")]
    ContourTooSmall {
        /// Largest area found.
        area_px: f64,
        /// The filter's minimum.
        min_px: f64,
    },
    /// Every contour is above the area filter.
    #[error("contour too large: area {area_px:.0} px² > {max_px:.0} px²")]
    ContourTooLarge {
        /// Smallest area found.
        area_px: f64,
        /// The filter's maximum.
        max_px: f64,
    },
    /// The object's pixels have no valid depth to deproject with.
    #[error("missing depth at the object centre")]
    MissingDepth,
}

/// The features of one detected object (docs/design.md §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectFeatures {
    /// Centre `a`, px.
    pub center_px: [f64; 2],
    /// Orientation of the principal axis in the image, rad, in (−π/2, π/2].
    pub angle_rad: f64,
    /// Length along the principal axis, mm.
    pub l_a_mm: f64,
    /// Width through `a`, mm.
    pub w_a_mm: f64,
    /// Width through `b`, mm.
    pub w_b_mm: f64,
    /// Width through `c`, mm.
    pub w_c_mm: f64,
    /// Height at `a` (5×5 median of the difference), mm.
    pub h_a_mm: f64,
    /// Height at `b`, mm.
    pub h_b_mm: f64,
    /// Height at `c`, mm.
    pub h_c_mm: f64,
    /// Contour area, px².
    pub area_px: f64,
    /// End points `p1`, `p2` and points `b`, `c`, px (for drawing).
    #[serde(skip)]
    pub points: [[f64; 2]; 4],
}

impl ObjectFeatures {
    /// A feature by its docs/design.md §3 name (`l_a`, `w_a`, …), mm.
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "l_a" => self.l_a_mm,
            "w_a" => self.w_a_mm,
            "w_b" => self.w_b_mm,
            "w_c" => self.w_c_mm,
            "h_a" => self.h_a_mm,
            "h_b" => self.h_b_mm,
            "h_c" => self.h_c_mm,
            _ => return None,
        })
    }
}

/// A binary mask of the frame, kept as the part of it that can hold foreground: a crop
/// at `origin` of a `frame`-sized image that is 0 everywhere else.
struct Crop {
    img: GrayImage,
    origin: (u32, u32),
    frame: (u32, u32),
}

impl Crop {
    /// The whole frame-sized mask.
    fn full(&self) -> GrayImage {
        let mut out = GrayImage::new(self.frame.0, self.frame.1);
        image::imageops::replace(&mut out, &self.img, i64::from(self.origin.0), i64::from(self.origin.1));
        out
    }

    /// The crop's `(x0, y0, x1, y1)` in frame coordinates, inclusive.
    fn rect(&self) -> (u32, u32, u32, u32) {
        (self.origin.0, self.origin.1, self.origin.0 + self.img.width() - 1, self.origin.1 + self.img.height() - 1)
    }
}

/// The difference of one pixel: how much closer the object frame reads than the reference,
/// mm (0 where either has no reading).
#[inline]
fn difference(r: u16, o: u16) -> u16 {
    if r > 0 && o > 0 { r.saturating_sub(o) } else { 0 }
}

/// The stages of one run: the thresholded difference and its opening, each as the crop that
/// holds its foreground (`None`: no pixel rises above the threshold). The difference image
/// itself is never stored: it is two frames' pixels away (`difference`).
struct Stages {
    threshold: Option<Crop>,
    opened: Option<Crop>,
}

/// Runs the whole pipeline; objects are returned largest first.
pub fn detect(reference: &DepthImage, object: &DepthImage, k: &Intrinsics, p: &VisionParams) -> Result<Vec<ObjectFeatures>, VisionError> {
    check_sizes(reference, object)?;
    measure(&stage_images(reference, object, p), reference, object, k, p)
}

/// Runs the pipeline and writes each stage as a PNG into `dir` (difference, threshold,
/// opening, and the contour with the axis and the points a, b, c drawn).
pub fn write_debug_images(
    reference: &DepthImage,
    object: &DepthImage,
    k: &Intrinsics,
    p: &VisionParams,
    dir: &Path,
) -> Result<Result<Vec<ObjectFeatures>, VisionError>, DepthError> {
    std::fs::create_dir_all(dir).map_err(|source| DepthError::Io { path: dir.to_owned(), source })?;
    if let Err(e) = check_sizes(reference, object) {
        return Ok(Err(e));
    }
    let (w, h) = (reference.width as u32, reference.height as u32);
    let stages = stage_images(reference, object, p);
    let diff: Vec<u16> = reference.data.iter().zip(&object.data).map(|(&r, &o)| difference(r, o)).collect();
    let max = diff.iter().copied().max().unwrap_or(1).max(1) as f64;
    let diff = GrayImage::from_fn(w, h, |x, y| Luma([(diff[(y * w + x) as usize] as f64 / max * 255.0) as u8]));
    let full = |c: &Option<Crop>| c.as_ref().map_or_else(|| GrayImage::new(w, h), Crop::full);
    let (threshold, opened) = (full(&stages.threshold), full(&stages.opened));
    let save = |img: &dyn Fn(&Path) -> image::ImageResult<()>, name: &str| {
        img(&dir.join(name)).map_err(|e| DepthError::Encode { path: dir.join(name), why: e.to_string() })
    };
    save(&|path| diff.save(path), "1_difference.png")?;
    save(&|path| threshold.save(path), "2_threshold.png")?;
    save(&|path| opened.save(path), "3_opening.png")?;
    let result = measure(&stages, reference, object, k, p);
    let mut overlay = RgbImage::from_fn(w, h, |x, y| {
        let v = if opened.get_pixel(x, y)[0] > 0 { 90 } else { 0 };
        Rgb([v, v, v])
    });
    for c in find_contours::<i32>(&opened).iter().filter(|c| c.border_type == BorderType::Outer) {
        for pt in &c.points {
            overlay.put_pixel(pt.x as u32, pt.y as u32, Rgb([255, 40, 40]));
        }
    }
    if let Ok(objects) = &result {
        for o in objects {
            let [p1, p2, b, c] = o.points;
            draw_line(&mut overlay, p1, p2, Rgb([40, 200, 255]));
            for (pt, colour) in [(o.center_px, Rgb([255, 255, 0])), (b, Rgb([0, 255, 0])), (c, Rgb([255, 0, 255]))] {
                draw_dot(&mut overlay, pt, colour);
            }
        }
    }
    save(&|path| overlay.save(path), "4_contour.png")?;
    Ok(result)
}

fn draw_line(img: &mut RgbImage, a: [f64; 2], b: [f64; 2], colour: Rgb<u8>) {
    let n = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        draw_px(img, a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), colour);
    }
}

fn draw_dot(img: &mut RgbImage, c: [f64; 2], colour: Rgb<u8>) {
    for dy in -1..=1 {
        for dx in -1..=1 {
            draw_px(img, c[0] + f64::from(dx), c[1] + f64::from(dy), colour);
        }
    }
}

fn draw_px(img: &mut RgbImage, x: f64, y: f64, colour: Rgb<u8>) {
    let (x, y) = (x.round(), y.round());
    if x >= 0.0 && y >= 0.0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, colour);
    }
}

fn check_sizes(r: &DepthImage, o: &DepthImage) -> Result<(), VisionError> {
    if r.width == 0 || r.height == 0 || o.width == 0 || o.height == 0 || r.data.is_empty() || o.data.is_empty() {
        return Err(VisionError::EmptyImage);
    }
    if r.width != o.width || r.height != o.height || r.data.len() != o.data.len() || r.data.len() != r.width * r.height {
        return Err(VisionError::SizeMismatch { ref_w: r.width, ref_h: r.height, obj_w: o.width, obj_h: o.height });
    }
    let min = crate::limits::MIN_IMAGE_SIDE_PX as usize;
    if r.width < min || r.height < min {
        return Err(VisionError::TooSmall { width: r.width, height: r.height, min });
    }
    Ok(())
}

/// Threshold and the shift-free opening, inside the threshold's bounding box (plus the
/// opening's reach); the rest of the frame is background.
fn stage_images(reference: &DepthImage, object: &DepthImage, p: &VisionParams) -> Stages {
    let (w, h) = (reference.width, reference.height);
    let t = p.threshold_mm;
    // One pass over the frame: each row's mask (255 where the object reads more than the
    // threshold closer, in arithmetic that vectorises), kept for the rows that hold some, and
    // the foreground's bounding box from those rows' ends.
    let mut row = vec![0u8; w];
    // The rows that hold foreground: their indices, and their masks one after the other.
    let (mut rows, mut kept) = (Vec::<usize>::new(), Vec::<u8>::new());
    let mut bbox: Option<(usize, usize, usize, usize)> = None;
    for (y, (rr, or)) in reference.data.chunks_exact(w).zip(object.data.chunks_exact(w)).enumerate() {
        let mut any = 0u8;
        for ((m, &r), &o) in row.iter_mut().zip(rr).zip(or) {
            *m = u8::from(difference(r, o) > t).wrapping_neg();
            any |= *m;
        }
        if any == 0 {
            continue;
        }
        let (first, last) = (first_set(&row).unwrap_or(0), last_set(&row).unwrap_or(w - 1));
        bbox = Some(bbox.map_or((first, y, last, y), |(x0, y0, x1, _)| (x0.min(first), y0, x1.max(last), y)));
        rows.push(y);
        kept.extend_from_slice(&row);
    }
    let Some((x0, y0, x1, y1)) = bbox else { return Stages { threshold: None, opened: None } };
    let (k, iterations) = (p.kernel_px.max(1), p.open_iterations);
    let margin = usize::from(k) * iterations + 2;
    let (cx0, cy0) = (x0.saturating_sub(margin), y0.saturating_sub(margin));
    let (cx1, cy1) = ((x1 + margin).min(w - 1), (y1 + margin).min(h - 1));
    let cw = cx1 - cx0 + 1;
    let mut threshold = GrayImage::new(cw as u32, (cy1 - cy0 + 1) as u32);
    for (&y, mask) in rows.iter().zip(kept.chunks_exact(w)) {
        let at = (y - cy0) * cw;
        threshold.as_mut()[at..at + cw].copy_from_slice(&mask[cx0..=cx1]);
    }
    let opened = open_shift_free(&threshold, k, iterations);
    let (origin, frame) = ((cx0 as u32, cy0 as u32), (w as u32, h as u32));
    Stages { threshold: Some(Crop { img: threshold, origin, frame }), opened: Some(Crop { img: opened, origin, frame }) }
}

/// Index of the first non-zero byte (32 at a time: the or of a block vectorises).
fn first_set(v: &[u8]) -> Option<usize> {
    let block = v.chunks(32).position(|c| c.iter().fold(0, |a, &b| a | b) != 0)?;
    v[block * 32..].iter().position(|&b| b != 0).map(|i| block * 32 + i)
}

/// Index of the last non-zero byte.
fn last_set(v: &[u8]) -> Option<usize> {
    let tail = v.len() % 32;
    if let Some(i) = v[v.len() - tail..].iter().rposition(|&b| b != 0) {
        return Some(v.len() - tail + i);
    }
    let block = v[..v.len() - tail].chunks_exact(32).rposition(|c| c.iter().fold(0, |a, &b| a | b) != 0)?;
    v[block * 32..block * 32 + 32].iter().rposition(|&b| b != 0).map(|i| block * 32 + i)
}

/// Opening with a k×k kernel, `iterations` erosions then `iterations` dilations. The
/// erosion is anchored at the kernel's first corner and the dilation uses the reflected
/// kernel (anchored at the opposite corner): that is the exact morphological opening
/// `(A ⊖ B) ⊕ B`, so even kernels do not shift the blob. `mask` is the foreground's bounding
/// box with a margin of the opening's reach (or the frame's edge).
///
/// Pixels outside the image take no part (imageproc's `grayscale_erode`/`_dilate`, which the
/// tests compare against). With that rule `iterations` erosions by the k×k square anchored at
/// its corner are one erosion by the `(n + 1)`-square, `n = (k − 1) · iterations`: the minimum
/// over `[x, x + n] × [y, y + n]` clipped to the image, and the dilations the maximum over
/// `[x − n, x] × [y − n, y]`. Both are separable (the clipped window is a product), and each
/// 1-D pass is built by doubling the window, every step the minimum of two shifted rows.
fn open_shift_free(mask: &GrayImage, k: u8, iterations: usize) -> GrayImage {
    let n = (usize::from(k.max(1)) - 1) * iterations;
    let mut out = mask.clone();
    let (w, h) = (out.width() as usize, out.height() as usize);
    window_pass(out.as_mut(), w, h, n, true, u8::min);
    window_pass(out.as_mut(), w, h, n, false, u8::max);
    out
}

/// Replaces every pixel of the `w × h` image `img` by `op` over the window of `n + 1` pixels
/// in both directions, forward (`[x, x + n]`) or backward (`[x − n, x]`), clipped to the image.
///
/// Each doubling step is one pass over the whole image against a copy of it shifted by `s`
/// pixels (along a row) or `s` rows (down the columns), so the loop is long enough to run
/// vector-wide; along a row, the `s` pixels at each row's clipped end then take back their
/// old value (their window does not reach into the next row).
fn window_pass(img: &mut [u8], w: usize, h: usize, n: usize, forward: bool, op: impl Fn(u8, u8) -> u8 + Copy) {
    if n == 0 || w == 0 || h == 0 {
        return;
    }
    let len = n + 1;
    let mut old = img.to_vec();
    for along_rows in [true, false] {
        let mut span = 1;
        while span < len {
            let s = if 2 * span <= len { span } else { len - span };
            if along_rows {
                if s < w {
                    shifted_op(img, &mut old, s, forward, op);
                    // The ends the shifted pass reached across: their window is clipped here.
                    for (row, was) in img.chunks_exact_mut(w).zip(old.chunks_exact(w)) {
                        let end = if forward { w - s..w } else { 0..s };
                        row[end.clone()].copy_from_slice(&was[end]);
                    }
                }
            } else if s < h {
                shifted_op(img, &mut old, s * w, forward, op);
            }
            span += s;
        }
    }
}

/// `img[i] = op(img[i], img[i ± shift])` over the whole slice, from a copy kept in `old`.
fn shifted_op(img: &mut [u8], old: &mut [u8], shift: usize, forward: bool, op: impl Fn(u8, u8) -> u8) {
    let total = img.len();
    if shift >= total {
        return;
    }
    old.copy_from_slice(img);
    if forward {
        img[..total - shift].iter_mut().zip(&old[shift..]).for_each(|(a, &b)| *a = op(*a, b));
    } else {
        img[shift..].iter_mut().zip(&old[..total - shift]).for_each(|(a, &b)| *a = op(*a, b));
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// Median of the `side × side` window at `(x, y)` of a `w × h` image whose pixel `i` (row
/// major) is `data(i)`; `valid` filters the samples.
fn window_median(data: impl Fn(usize) -> u16, w: usize, h: usize, at: [f64; 2], side: usize, valid: impl Fn(u16) -> bool) -> Option<f64> {
    let (cx, cy) = (at[0].round() as i64, at[1].round() as i64);
    let r = (side / 2) as i64;
    let mut v = Vec::with_capacity(side * side);
    for y in (cy - r)..=(cy + r) {
        for x in (cx - r)..=(cx + r) {
            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                let d = data(y as usize * w + x as usize);
                if valid(d) {
                    v.push(f64::from(d));
                }
            }
        }
    }
    median(v)
}

/// The foreground's 8-connected regions, labelled and traced inside its bounding box (plus a
/// pixel; the rest of the image is empty), with each region's pixel moments
/// `[n, Σx, Σy, Σx², Σy², Σxy]` (image coordinates) and whether it touches the image border.
struct Regions {
    labels: image::ImageBuffer<Luma<u32>, Vec<u32>>,
    contours: Vec<imageproc::contours::Contour<i32>>,
    origin: (u32, u32),
    moments: Vec<[f64; 6]>,
    touching: Vec<bool>,
}

impl Regions {
    /// The regions of the opened mask; `None` when it holds no foreground pixel.
    fn of(opened: &Crop) -> Option<Self> {
        let (w, h) = opened.frame;
        let cw = opened.img.width() as usize;
        let mut bbox: Option<(u32, u32, u32, u32)> = None;
        for (y, row) in opened.img.as_raw().chunks_exact(cw).enumerate() {
            if let (Some(first), Some(last)) = (first_set(row), last_set(row)) {
                let (y, x0, x1) = (y as u32 + opened.origin.1, first as u32 + opened.origin.0, last as u32 + opened.origin.0);
                bbox = Some(bbox.map_or((x0, y, x1, y), |(bx0, by0, bx1, _)| (bx0.min(x0), by0, bx1.max(x1), y)));
            }
        }
        let (x0, y0, x1, y1) = bbox?;
        let (ox, oy) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let (ex, ey) = ((x1 + 1).min(w - 1), (y1 + 1).min(h - 1));
        // The region's box and its pixel of margin lie inside the opening's crop (the opening
        // never grows the foreground past the threshold's box, and the crop has a margin);
        // the whole frame is the fallback should that not hold.
        let (cx0, cy0, cx1, cy1) = opened.rect();
        let crop = if cx0 <= ox && cy0 <= oy && ex <= cx1 && ey <= cy1 {
            image::imageops::crop_imm(&opened.img, ox - cx0, oy - cy0, ex - ox + 1, ey - oy + 1).to_image()
        } else {
            image::imageops::crop_imm(&opened.full(), ox, oy, ex - ox + 1, ey - oy + 1).to_image()
        };
        let (labels, runs) = label_runs(&crop);
        let contours = find_contours::<i32>(&crop);
        let n_labels = runs.iter().map(|r| r.label).max().unwrap_or(0) as usize;
        // Each run's pixel moments in closed form, in integers (exact, as the per-pixel sums
        // in f64 are below 2⁵³).
        let mut sums = vec![[0u64; 6]; n_labels + 1];
        let mut touching = vec![false; n_labels + 1];
        for r in &runs {
            let (y, a, b) = (u64::from(r.y + oy), u64::from(r.x0 + ox), u64::from(r.x1 + ox));
            let n = b - a + 1;
            let sx = (a + b) * n / 2;
            let sq = |m: u64| m * (m + 1) * (2 * m + 1) / 6;
            let sxx = sq(b) - if a == 0 { 0 } else { sq(a - 1) };
            let m = &mut sums[r.label as usize];
            m[0] += n;
            m[1] += sx;
            m[2] += y * n;
            m[3] += sxx;
            m[4] += y * y * n;
            m[5] += y * sx;
            touching[r.label as usize] |= a == 0 || y == 0 || b == u64::from(w - 1) || y == u64::from(h - 1);
        }
        let moments = sums.iter().map(|m| m.map(|v| v as f64)).collect();
        Some(Self { labels, contours, origin: (ox, oy), moments, touching })
    }

    /// The number of regions (labels run 1..=count).
    fn count(&self) -> u32 {
        (self.moments.len() - 1) as u32
    }

    /// The label at a pixel of the whole image (0: background, or outside the box).
    fn label_at(&self, x: i64, y: i64) -> u32 {
        let (cx, cy) = (x - i64::from(self.origin.0), y - i64::from(self.origin.1));
        if cx >= 0 && cy >= 0 && (cx as u32) < self.labels.width() && (cy as u32) < self.labels.height() {
            self.labels.get_pixel(cx as u32, cy as u32)[0]
        } else {
            0
        }
    }

    /// The area enclosed by a region's outer contour, px².
    fn contour_area(&self, label: u32) -> Option<f64> {
        let c = self
            .contours
            .iter()
            .filter(|c| c.border_type == BorderType::Outer)
            .find(|c| self.labels.get_pixel(c.points[0].x as u32, c.points[0].y as u32)[0] == label)?;
        Some(imageproc::geometry::contour_area(&c.points).abs())
    }
}

/// A row's run of foreground pixels `x0..=x1` and the region it belongs to.
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
    label: u32,
}

/// The 8-connected regions of a mask's non-zero pixels, found run by run (a run touches a run
/// of the row above when their extents overlap or meet diagonally), labelled 1, 2, … in the
/// raster order of their first pixel, as imageproc's `connected_components` labels a binary
/// mask (the tests compare the two): the label image and the runs.
fn label_runs(mask: &GrayImage) -> (image::ImageBuffer<Luma<u32>, Vec<u32>>, Vec<Run>) {
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let mut runs: Vec<Run> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            let up = parent[parent[i as usize] as usize];
            parent[i as usize] = up;
            i = up;
        }
        i
    }
    let mut above = 0..0;
    for (y, row) in mask.as_raw().chunks_exact(w.max(1)).enumerate().take(h) {
        let start = runs.len();
        let mut x = 0;
        while let Some(first) = first_set(&row[x..]) {
            let x0 = x + first;
            let x1 = row[x0..].iter().position(|&b| b == 0).map_or(w, |n| x0 + n) - 1;
            let id = runs.len() as u32;
            parent.push(id);
            // The runs above that this one touches: they overlap [x0 − 1, x1 + 1].
            for j in above.clone() {
                let r: &Run = &runs[j];
                if r.x1 as usize + 1 >= x0 && r.x0 as usize <= x1 + 1 {
                    let (a, b) = (root(&mut parent, id), root(&mut parent, j as u32));
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
            runs.push(Run { y: y as u32, x0: x0 as u32, x1: x1 as u32, label: 0 });
            x = x1 + 1;
            if x >= w {
                break;
            }
        }
        above = start..runs.len();
    }
    // Labels in the order each region's first run appears (runs are in raster order).
    let mut label_of_root = vec![0u32; runs.len()];
    let mut next = 0;
    let mut labels = image::ImageBuffer::<Luma<u32>, Vec<u32>>::new(w as u32, h as u32);
    for (i, run) in runs.iter_mut().enumerate() {
        let r = root(&mut parent, i as u32) as usize;
        if label_of_root[r] == 0 {
            next += 1;
            label_of_root[r] = next;
        }
        run.label = label_of_root[r];
        let at = run.y as usize * w;
        labels.as_mut()[at + run.x0 as usize..=at + run.x1 as usize].fill(run.label);
    }
    (labels, runs)
}

/// The centroid `a` and principal axis angle of a region from its moments (the major
/// eigenvector of the pixel covariance), the angle in (−π/2, π/2].
fn principal_axis(m: [f64; 6]) -> ([f64; 2], f64) {
    let [n, sx, sy, sxx, syy, sxy] = m;
    let a = [sx / n, sy / n];
    let cov = Matrix2::new(sxx / n - a[0] * a[0], sxy / n - a[0] * a[1], sxy / n - a[0] * a[1], syy / n - a[1] * a[1]);
    let eig = SymmetricEigen::new(cov);
    let major = if eig.eigenvalues[0] >= eig.eigenvalues[1] { 0 } else { 1 };
    let e1 = [eig.eigenvectors[(0, major)], eig.eigenvectors[(1, major)]];
    let mut angle = e1[1].atan2(e1[0]);
    if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    } else if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    }
    (a, angle)
}

/// Contours, region statistics and features from the stages (sizes already checked): every
/// region inside the area bounds and off the border, largest first.
fn measure(stages: &Stages, reference: &DepthImage, object: &DepthImage, k: &Intrinsics, p: &VisionParams) -> Result<Vec<ObjectFeatures>, VisionError> {
    let Some(regions) = stages.opened.as_ref().and_then(Regions::of) else { return Err(VisionError::NoObject) };
    let mut objects = Vec::new();
    let (mut too_small, mut too_large, mut on_border) = (None::<f64>, None::<f64>, false);
    for label in 1..=regions.count() {
        if regions.moments[label as usize][0] == 0.0 {
            continue;
        }
        if regions.touching[label as usize] {
            on_border = true;
            continue;
        }
        let Some(area) = regions.contour_area(label) else { continue };
        if area < p.min_area_px {
            too_small = Some(too_small.map_or(area, |a: f64| a.max(area)));
            continue;
        }
        if area > p.max_area_px {
            too_large = Some(too_large.map_or(area, |a: f64| a.min(area)));
            continue;
        }
        objects.push(region_features(&regions, label, area, reference, object, k, p)?);
    }
    if objects.is_empty() {
        return Err(if on_border {
            VisionError::TouchesBorder
        } else if let Some(a) = too_large {
            VisionError::ContourTooLarge { area_px: a, max_px: p.max_area_px }
        } else if let Some(a) = too_small {
            VisionError::ContourTooSmall { area_px: a, min_px: p.min_area_px }
        } else {
            VisionError::NoObject
        });
    }
    objects.sort_by(|x, y| y.area_px.total_cmp(&x.area_px));
    Ok(objects)
}

/// One region's features (docs/design.md §3): the principal axis through the centroid `a`,
/// the outline points where it and its perpendiculars leave the region, the lengths between
/// them deprojected with the object's own depth, and the heights at a, b, c.
fn region_features(
    regions: &Regions,
    label: u32,
    area: f64,
    reference: &DepthImage,
    object: &DepthImage,
    k: &Intrinsics,
    p: &VisionParams,
) -> Result<ObjectFeatures, VisionError> {
    let (w, h) = (object.width, object.height);
    let inside = |x: f64, y: f64| -> bool { regions.label_at(x.round() as i64, y.round() as i64) == label };
    let (a, angle) = principal_axis(regions.moments[label as usize]);
    let dir = [angle.cos(), angle.sin()];
    let perp = [-dir[1], dir[0]];
    // Where the line from `from` along `d` leaves the region: midway between the last
    // sample inside and the first outside (the pixel edge, to a quarter pixel).
    let exit = |from: [f64; 2], d: [f64; 2]| -> [f64; 2] {
        let step = 0.25;
        let mut t = 0.0;
        while inside(from[0] + (t + step) * d[0], from[1] + (t + step) * d[1]) && t < (w + h) as f64 {
            t += step;
        }
        let t = t + 0.5 * step;
        [from[0] + t * d[0], from[1] + t * d[1]]
    };
    let p1 = exit(a, dir);
    let p2 = exit(a, [-dir[0], -dir[1]]);
    let b = [((p1[0] + a[0]) / 2.0).round(), ((p1[1] + a[1]) / 2.0).round()];
    let cpt = [((p2[0] + a[0]) / 2.0).round(), ((p2[1] + a[1]) / 2.0).round()];
    let side = p.median_window_px.max(1);
    let height = |at: [f64; 2]| window_median(|i| difference(reference.data[i], object.data[i]), w, h, at, side, |d| d > p.threshold_mm).unwrap_or(0.0);
    // Each outline point is deprojected with the object's own depth next to it: the
    // deepest valid depth of the region's pixels in a window 2 px inside the outline —
    // the tangent of a curved flank, the top edge of a flat end. (The support's depth at
    // the outline itself would inflate every length.)
    let own_depth = |q: [f64; 2], outward: [f64; 2]| -> Option<f64> {
        let c = [q[0] - 2.0 * outward[0], q[1] - 2.0 * outward[1]];
        let r = (side / 2) as i64;
        let mut v = Vec::with_capacity(side * side);
        for y in (c[1].round() as i64 - r)..=(c[1].round() as i64 + r) {
            for x in (c[0].round() as i64 - r)..=(c[0].round() as i64 + r) {
                if regions.label_at(x, y) == label {
                    let d = object.data[y as usize * w + x as usize];
                    if d > 0 {
                        v.push(f64::from(d));
                    }
                }
            }
        }
        v.into_iter().reduce(f64::max)
    };
    let z_a = window_median(|i| object.data[i], w, h, a, side, |d| d > 0).ok_or(VisionError::MissingDepth)?;
    let span = |from: [f64; 2], d: [f64; 2]| -> f64 {
        let (q1, q2) = (exit(from, d), exit(from, [-d[0], -d[1]]));
        let z1 = own_depth(q1, d).unwrap_or(z_a);
        let z2 = own_depth(q2, [-d[0], -d[1]]).unwrap_or(z_a);
        let (u, v) = (k.deproject(q1[0], q1[1], z1), k.deproject(q2[0], q2[1], z2));
        // The lateral extent: the depth difference between the two ends is not length.
        ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2)).sqrt()
    };
    Ok(ObjectFeatures {
        center_px: a,
        angle_rad: angle,
        l_a_mm: span(a, dir),
        w_a_mm: span(a, perp),
        w_b_mm: span(b, perp),
        w_c_mm: span(cpt, perp),
        h_a_mm: height(a),
        h_b_mm: height(b),
        h_c_mm: height(cpt),
        area_px: area,
        points: [p1, p2, b, cpt],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    const K: Intrinsics = Intrinsics { fx: 600.0, fy: 600.0, cx: 320.0, cy: 240.0 };
    const TABLE: u16 = 1000;

    /// A box of `length × width × height` mm lying on the table (1 m away), centred at pixel
    /// `c`, rotated by `angle`: seen from above its outline is its top face.
    fn draw_box(img: &mut DepthImage, c: [f64; 2], angle: f64, length: f64, width: f64, height: f64) {
        let z_top = f64::from(TABLE) - height;
        let (hl, hw) = (0.5 * length * K.fx / z_top, 0.5 * width * K.fx / z_top);
        let (ca, sa) = (angle.cos(), angle.sin());
        for y in 0..img.height {
            for x in 0..img.width {
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                let (u, v) = (dx * ca + dy * sa, -dx * sa + dy * ca);
                if u.abs() <= hl && v.abs() <= hw {
                    img.data[y * img.width + x] = TABLE - height as u16;
                }
            }
        }
    }

    fn table() -> DepthImage {
        DepthImage::filled(640, 480, TABLE)
    }

    #[test]
    fn a_rotated_rectangle_gives_its_size_and_orientation() {
        let reference = table();
        let mut obj = table();
        draw_box(&mut obj, [300.0, 250.0], 0.5, 140.0, 60.0, 40.0);
        let found = detect(&reference, &obj, &K, &VisionParams::default()).unwrap();
        assert_eq!(found.len(), 1);
        let o = &found[0];
        assert!((o.angle_rad - 0.5).abs() < 1f64.to_radians(), "angle {}", o.angle_rad);
        assert!((o.l_a_mm - 140.0).abs() < 3.0, "l_a {}", o.l_a_mm);
        assert!((o.w_a_mm - 60.0).abs() < 3.0, "w_a {}", o.w_a_mm);
        assert!((o.w_b_mm - 60.0).abs() < 3.0 && (o.w_c_mm - 60.0).abs() < 3.0);
        assert!((o.h_a_mm - 40.0).abs() < 1e-9 && (o.h_b_mm - 40.0).abs() < 1e-9);
        assert!((o.center_px[0] - 300.0).abs() < 0.6 && (o.center_px[1] - 250.0).abs() < 0.6);
    }

    #[test]
    fn the_opening_does_not_shift_the_blob() {
        let reference = table();
        let mut obj = table();
        draw_box(&mut obj, [200.5, 150.5], 0.0, 120.0, 50.0, 30.0);
        let p = VisionParams::default();
        let stages = stage_images(&reference, &obj, &p);
        let centroid = |img: &GrayImage| {
            let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for (x, y, px) in img.enumerate_pixels() {
                if px[0] > 0 {
                    n += 1.0;
                    sx += f64::from(x);
                    sy += f64::from(y);
                }
            }
            (sx / n, sy / n, n)
        };
        let (tx, ty, tn) = centroid(&stages.threshold.as_ref().expect("a box").full());
        let (ox, oy, on) = centroid(&stages.opened.as_ref().expect("a box").full());
        assert!((tx - ox).abs() < 1e-9 && (ty - oy).abs() < 1e-9, "moved from ({tx}, {ty}) to ({ox}, {oy})");
        assert_eq!(tn, on, "a rectangle is open already: the opening keeps every pixel");
    }

    #[test]
    fn a_noisy_ellipse_is_measured_within_a_few_millimetres() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut reference = table();
        let mut obj = table();
        let (a_mm, b_mm, h) = (130.0, 55.0, 45.0);
        // A flat-topped elliptic prism: its outline is the top face.
        let z_top = f64::from(TABLE) - h;
        let (ra, rb) = (0.5 * a_mm * K.fx / z_top, 0.5 * b_mm * K.fx / z_top);
        let (c, ang) = ([330.0, 230.0], -0.3f64);
        for y in 0..480 {
            for x in 0..640 {
                let noise = |rng: &mut rand_chacha::ChaCha8Rng| rng.random_range(-3i32..=3);
                reference.data[y * 640 + x] = (i32::from(TABLE) + noise(&mut rng)) as u16;
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                let (u, v) = (dx * ang.cos() + dy * ang.sin(), -dx * ang.sin() + dy * ang.cos());
                let base = if (u / ra).powi(2) + (v / rb).powi(2) <= 1.0 { TABLE - h as u16 } else { TABLE };
                obj.data[y * 640 + x] = (i32::from(base) + noise(&mut rng)) as u16;
                if rng.random::<f64>() < 0.01 {
                    obj.data[y * 640 + x] = 0; // missing readings
                }
            }
        }
        let o = &detect(&reference, &obj, &K, &VisionParams::default()).unwrap()[0];
        assert!((o.angle_rad - ang).abs() < 2f64.to_radians(), "angle {}", o.angle_rad);
        assert!((o.l_a_mm - a_mm).abs() < 4.0, "l_a {}", o.l_a_mm);
        assert!((o.w_a_mm - b_mm).abs() < 4.0, "w_a {}", o.w_a_mm);
        // Through b and c the ellipse is narrower: √(1 − ¼) of the width at the centre.
        assert!((o.w_b_mm - b_mm * 0.75f64.sqrt()).abs() < 5.0, "w_b {}", o.w_b_mm);
        assert!((o.h_a_mm - h).abs() < 3.0);
    }

    #[test]
    fn two_objects_come_out_largest_first() {
        let reference = table();
        let mut obj = table();
        draw_box(&mut obj, [150.0, 150.0], 0.2, 100.0, 40.0, 30.0);
        draw_box(&mut obj, [450.0, 300.0], -1.0, 150.0, 70.0, 50.0);
        let found = detect(&reference, &obj, &K, &VisionParams::default()).unwrap();
        assert_eq!(found.len(), 2);
        assert!(found[0].area_px > found[1].area_px);
        assert!((found[0].l_a_mm - 150.0).abs() < 3.0 && (found[1].l_a_mm - 100.0).abs() < 3.0, "{} {}", found[0].l_a_mm, found[1].l_a_mm);
    }

    #[test]
    fn failures_are_typed_answers() {
        let reference = table();
        let p = VisionParams::default();
        assert_eq!(detect(&reference, &table(), &K, &p), Err(VisionError::NoObject));
        let mut edge = table();
        draw_box(&mut edge, [5.0, 240.0], 0.0, 120.0, 60.0, 40.0);
        assert_eq!(detect(&reference, &edge, &K, &p), Err(VisionError::TouchesBorder));
        let mut tiny = table();
        draw_box(&mut tiny, [300.0, 200.0], 0.0, 25.0, 25.0, 40.0);
        assert!(matches!(detect(&reference, &tiny, &K, &p), Err(VisionError::ContourTooSmall { .. })));
        let mut huge = table();
        draw_box(&mut huge, [320.0, 240.0], 0.0, 700.0, 500.0, 40.0);
        assert!(matches!(detect(&reference, &huge, &K, &p), Err(VisionError::ContourTooLarge { .. }) | Err(VisionError::TouchesBorder)));
        let small = DepthImage::filled(320, 240, TABLE);
        assert!(matches!(detect(&reference, &small, &K, &p), Err(VisionError::SizeMismatch { .. })));
        let empty = DepthImage { width: 0, height: 0, data: vec![] };
        assert_eq!(detect(&empty, &empty, &K, &p), Err(VisionError::EmptyImage));
        // No valid reference depth at all: nothing can be differenced.
        let blind = DepthImage::filled(640, 480, 0);
        let mut obj = table();
        draw_box(&mut obj, [300.0, 250.0], 0.0, 140.0, 60.0, 40.0);
        assert_eq!(detect(&blind, &obj, &K, &p), Err(VisionError::NoObject));
    }

    /// The opening as imageproc computes it, one k×k erosion or dilation at a time.
    fn imageproc_opening(mask: &GrayImage, k: u8, iterations: usize) -> GrayImage {
        use imageproc::morphology::{Mask, grayscale_dilate, grayscale_erode};
        let kernel = GrayImage::from_pixel(u32::from(k), u32::from(k), Luma([255]));
        let (erode, dilate) = (Mask::from_image(&kernel, 0, 0), Mask::from_image(&kernel, k - 1, k - 1));
        let mut out = mask.clone();
        for _ in 0..iterations {
            out = grayscale_erode(&out, &erode);
        }
        for _ in 0..iterations {
            out = grayscale_dilate(&out, &dilate);
        }
        out
    }

    #[test]
    fn the_separable_opening_equals_imageprocs_iterated_one() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for case in 0..300 {
            let (w, h) = (rng.random_range(1..70u32), rng.random_range(1..70u32));
            let (k, iterations) = (rng.random_range(1..=4u8), rng.random_range(0..=6usize));
            // Binary masks of several densities (what the pipeline opens) and grey levels.
            let density = rng.random::<f64>();
            let grey = case % 5 == 0;
            let img = GrayImage::from_fn(w, h, |_, _| {
                Luma([if grey {
                    rng.random()
                } else if rng.random::<f64>() < density {
                    255
                } else {
                    0
                }])
            });
            assert_eq!(open_shift_free(&img, k, iterations), imageproc_opening(&img, k, iterations), "case {case}: {w}×{h}, k {k}, {iterations} iterations");
        }
    }

    #[test]
    fn the_run_labelling_equals_imageprocs_connected_components() {
        use imageproc::region_labelling::{Connectivity, connected_components};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        for case in 0..400 {
            let (w, h) = (rng.random_range(1..60u32), rng.random_range(1..60u32));
            let density = rng.random::<f64>();
            let mask = GrayImage::from_fn(w, h, |_, _| Luma([if rng.random::<f64>() < density { 255 } else { 0 }]));
            let (labels, runs) = label_runs(&mask);
            assert_eq!(labels, connected_components(&mask, Connectivity::Eight, Luma([0u8])), "case {case}: {w}×{h}, density {density:.2}");
            assert_eq!(runs.iter().map(|r| r.x1 - r.x0 + 1).sum::<u32>() as usize, mask.pixels().filter(|p| p[0] > 0).count());
            // The regions' moments and border flags in closed form against pixel by pixel, the
            // mask placed at an offset in a larger frame (or at its corner).
            let (ox, oy) = if case % 3 == 0 { (0, 0) } else { (rng.random_range(0..50u32), rng.random_range(0..50u32)) };
            let frame = (ox + w + rng.random_range(0..3u32), oy + h + rng.random_range(0..3u32));
            let Some(regions) = Regions::of(&Crop { img: mask.clone(), origin: (ox, oy), frame }) else {
                assert!(runs.is_empty());
                continue;
            };
            let mut moments = vec![[0.0f64; 6]; regions.moments.len()];
            let mut touching = vec![false; regions.moments.len()];
            for (x, y, l) in connected_components(&mask, Connectivity::Eight, Luma([0u8])).enumerate_pixels() {
                let (x, y, l) = (x + ox, y + oy, l[0] as usize);
                if l > 0 {
                    let (fx, fy) = (f64::from(x), f64::from(y));
                    let m = &mut moments[l];
                    m[0] += 1.0;
                    m[1] += fx;
                    m[2] += fy;
                    m[3] += fx * fx;
                    m[4] += fy * fy;
                    m[5] += fx * fy;
                    touching[l] |= x == 0 || y == 0 || x == frame.0 - 1 || y == frame.1 - 1;
                }
            }
            assert_eq!(regions.moments, moments, "case {case}");
            assert_eq!(regions.touching, touching, "case {case}");
        }
    }

    #[test]
    fn the_first_and_last_set_bytes_are_found_in_every_block() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..2000 {
            let len = rng.random_range(1..200usize);
            let mut v = vec![0u8; len];
            for _ in 0..rng.random_range(0..4) {
                v[rng.random_range(0..len)] = rng.random_range(1..=255);
            }
            assert_eq!(first_set(&v), v.iter().position(|&b| b != 0), "{v:?}");
            assert_eq!(last_set(&v), v.iter().rposition(|&b| b != 0), "{v:?}");
        }
    }

    #[test]
    fn intrinsics_parse_and_reject() {
        assert_eq!(Intrinsics::parse("600, 600,320,240").unwrap(), K);
        assert!(Intrinsics::parse("600,600,320").is_err());
        assert!(Intrinsics::parse("0,600,320,240").is_err());
        assert!(Intrinsics::parse("a,600,320,240").is_err());
    }
}
