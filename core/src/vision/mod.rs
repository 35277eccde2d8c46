//! The vision module (docs/design.md §3, thesis chapter 3): a reference and an object depth image in,
//! object pose and size features out. Backend-agnostic: the simulated camera and a real
//! RGB-D camera feed the same pipeline.
//!
//! Steps: difference (clamped, invalid pixels give 0) → threshold (15 mm) → opening (2×2
//! kernel × 5) → outer contours with an area filter → centre and PCA orientation → the
//! principal axis's intersections with the contour (`p1`, `p2`), points `b` and `c` → length
//! and widths deprojected to millimetres → heights as 5×5 medians of the difference.
//!
//! Two traps of the thesis's OpenCV pipeline are avoided on purpose:
//! * an even kernel shifts the blob when erosion and dilation share the anchor; here the
//!   dilation uses the *reflected* kernel, which makes the opening exact and shift-free;
//! * deprojecting contour points with the depth found *at* the contour reads the support,
//!   not the object; here every length is deprojected at the object's own mid-height depth
//!   (the object surface depth plus half its height above the support), the plane in which a
//!   lying object's outline is widest.

mod depth;
mod pipeline;

pub use depth::{DepthError, DepthImage, Intrinsics};
pub use pipeline::{ObjectFeatures, VisionError, VisionParams, detect, write_debug_images};
