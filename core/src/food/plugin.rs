//! Food types loaded at run time: a `liftcell-food-abi` descriptor turned into a
//! [`FoodSpec`] and checked like a compiled-in one.

use super::{BodyKind, Compliance, FoodShape, FoodSpec, FoodType, Mass, ScaleDistribution};
use crate::learn::{ActionSpace, Discretiser, FeatureBins, LearnerRanges};
use crate::vision::VisionParams;
use liftcell_food_abi as abi;
use std::path::{Path, PathBuf};

/// A food type from a plugin library.
#[derive(Debug, Clone)]
pub struct PluginFoodType {
    spec: FoodSpec,
    version: String,
    path: PathBuf,
}

/// Why a run-time food plugin is not loaded. Each says which library.
#[derive(Debug, thiserror::Error)]
pub enum PluginError {
    /// A FIFO, a device or a folder where the library should be.
    #[error("food plugin {}: not a regular file", .0.display())]
    NotRegular(PathBuf),
    /// The file cannot be read.
    #[error("food plugin {}: {source}", path.display())]
    Io {
        /// The library.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The probe in a child process refused it (it crashed, hung or failed to load there);
    /// the probe's own message.
    #[error("{0}")]
    Probed(String),
    /// Not a liftcell food plugin: no library, no entry point, another ABI version.
    #[error("{0}")]
    Load(#[from] abi::LoadError),
    /// Its descriptor holds values the cell cannot use.
    #[error("food plugin {}: {why}", path.display())]
    Descriptor {
        /// The library.
        path: PathBuf,
        /// What is wrong (the field and the value).
        why: String,
    },
    /// Its type has the name of a compiled-in type.
    #[error("food plugin {}: its type `{name}` would replace the compiled-in `{name}`; a plugin may not shadow a compiled-in type (rename the plugin's type)", path.display())]
    Shadows {
        /// The library.
        path: PathBuf,
        /// The type's name.
        name: String,
    },
}

impl PluginFoodType {
    /// Loads and checks the plugin at `path`.
    pub fn load(path: &Path) -> Result<Self, PluginError> {
        let loaded = abi::load(path)?;
        Self::from_descriptor(&loaded.descriptor, path)
    }

    /// Converts and validates a descriptor.
    pub fn from_descriptor(d: &abi::FoodDescriptor, path: &Path) -> Result<Self, PluginError> {
        let fail = |why: String| PluginError::Descriptor { path: path.to_owned(), why };
        let name = d.name.as_str().map_err(|e| fail(format!("name: {e}")))?.to_owned();
        if name.is_empty() {
            return Err(fail("name is empty".into()));
        }
        let version = d.version.as_str().map_err(|e| fail(format!("version: {e}")))?.to_owned();
        let shape = match d.shape {
            abi::SHAPE_CYLINDER | abi::SHAPE_CAPSULE if d.width_m != d.height_m => {
                return Err(fail(format!("a cylinder or capsule needs width_m == height_m, got {} and {}", d.width_m, d.height_m)));
            }
            abi::SHAPE_CYLINDER => FoodShape::Cylinder { radius_m: 0.5 * d.width_m, length_m: d.length_m },
            abi::SHAPE_CAPSULE => FoodShape::Capsule { radius_m: 0.5 * d.width_m, length_m: d.length_m },
            abi::SHAPE_ELLIPSOID => FoodShape::Ellipsoid { length_m: d.length_m, width_m: d.width_m, height_m: d.height_m },
            other => return Err(fail(format!("unknown shape family {other} (expected 1 cylinder, 2 capsule, 3 ellipsoid)"))),
        };
        let count = d.feature_count as usize;
        if count > abi::MAX_FEATURES {
            return Err(fail(format!("feature_count {count} exceeds the {} slots", abi::MAX_FEATURES)));
        }
        let features = d.features[..count]
            .iter()
            .map(|f| Ok(FeatureBins { name: f.name.as_str().map_err(|e| fail(format!("feature name: {e}")))?.to_owned(), bins: bins(&f.bins) }))
            .collect::<Result<Vec<_>, PluginError>>()?;
        let spec = FoodSpec {
            name,
            shape,
            mass: if d.mass_kg > 0.0 { Mass::Kg(d.mass_kg) } else { Mass::DensityKgM3(d.density_kg_m3) },
            friction: d.friction,
            scale: ScaleDistribution { mean: d.scale_mean, std: d.scale_std, min: d.scale_min, max: d.scale_max },
            compliance: Compliance { stiffness_n_per_m: d.stiffness_n_per_m, damping_ratio: d.damping_ratio },
            damage_pressure_kpa: d.damage_pressure_kpa,
            // The C ABI (version 1) carries no tissue: a run-time type is rigid unless a scene
            // gives it one (`soft: Some(…)` in its feed entry).
            body: BodyKind::Rigid,
            soft: None,
            max_grasp_force_n: d.max_grasp_force_n,
            learning: LearnerRanges {
                actions: ActionSpace { n: d.actions_n as usize, min_n: d.actions_min_n, max_n: d.actions_max_n },
                features,
                grasp_force: bins(&d.grasp_force),
                disturbance: bins(&d.disturbance),
            },
            vision: VisionParams {
                threshold_mm: u16::try_from(d.vision_threshold_mm)
                    .map_err(|_| fail(format!("vision_threshold_mm {} is out of range", d.vision_threshold_mm)))?,
                kernel_px: u8::try_from(d.vision_kernel_px).map_err(|_| fail(format!("vision_kernel_px {} is out of range", d.vision_kernel_px)))?,
                open_iterations: d.vision_open_iterations as usize,
                min_area_px: d.vision_min_area_px,
                max_area_px: d.vision_max_area_px,
                median_window_px: d.vision_median_window_px as usize,
            },
        };
        let issues = spec.check("descriptor");
        if !issues.is_empty() {
            let list: Vec<String> = issues.iter().map(|(f, m)| format!("{f}: {m}")).collect();
            return Err(fail(list.join("; ")));
        }
        Ok(Self { spec, version, path: path.to_owned() })
    }

    /// The library it came from.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn bins(b: &abi::Bins) -> Discretiser {
    Discretiser { min: b.min, max: b.max, bins: b.bins as usize }
}

impl FoodType for PluginFoodType {
    fn name(&self) -> &str {
        &self.spec.name
    }

    fn version(&self) -> &str {
        &self.version
    }

    fn spec(&self) -> FoodSpec {
        self.spec.clone()
    }
}
