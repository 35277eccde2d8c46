//! Food types from the outside: the bell pepper loaded from its `cdylib` at run time, a plugin
//! built against another ABI refused, a mixed feed learning one value-function pair per type.

use liftcell_core::food::{FoodShape, Mass};
use liftcell_core::learn::Algorithm;
use liftcell_core::scene::find_plugin;
use liftcell_study::rollouts::{RolloutPlan, summarise};
use std::path::Path;
use std::sync::Arc;

mod common;
use common::backend;

#[test]
fn the_bell_pepper_loads_from_its_shared_library() {
    let path = find_plugin(Path::new("liftcell_food_bell_pepper")).expect("the bell-pepper plugin is built with the workspace");
    let mut reg = liftcell::foods();
    assert_eq!(reg.load_plugin(&path).unwrap(), "bell-pepper");
    let pepper = reg.get("bell-pepper").unwrap();
    assert_eq!(pepper.version(), env!("CARGO_PKG_VERSION"));
    let spec = pepper.spec();
    assert_eq!(spec.shape, FoodShape::Cylinder { radius_m: 0.040, length_m: 0.095 });
    assert_eq!(spec.mass, Mass::Kg(0.170));
    assert_eq!(spec.learning.actions.n, 10);
    assert_eq!(spec.learning.features.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), ["l_a", "w_a"]);
    assert!(spec.check("pepper").is_empty());
    // Loading twice is harmless (the library stays mapped; the type is replaced by itself).
    assert_eq!(reg.load_plugin(&path).unwrap(), "bell-pepper");
    assert_eq!(reg.names(), ["lettuce", "courgette", "bell-pepper"]);
}

#[test]
fn a_plugin_built_against_another_abi_is_refused_with_both_versions() {
    let path = find_plugin(Path::new("liftcell_test_food_wrong_abi")).expect("the fixture is built with the workspace");
    let err = liftcell::foods().load_plugin(&path).unwrap_err().to_string();
    assert!(err.contains("food ABI version 2") && err.contains("speaks version 1"), "{err}");
}

#[test]
fn files_that_are_not_plugins_are_refused_without_a_panic() {
    let dir = std::env::temp_dir().join(format!("liftcell-plugins-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let garbage = dir.join(liftcell_food_abi::plugin_file_name("garbage"));
    std::fs::write(&garbage, b"not a shared library").unwrap();
    let err = liftcell::foods().load_plugin(&garbage).unwrap_err().to_string();
    assert!(err.contains("cannot load food plugin"), "{err}");
    assert!(liftcell::foods().load_plugin(&dir.join("missing.so")).is_err());
}

#[test]
fn a_descriptor_with_bad_values_is_refused_field_by_field() {
    use liftcell_food_abi::{FixedStr, FoodDescriptor, SHAPE_CAPSULE};
    let d = FoodDescriptor {
        name: FixedStr::new("odd"),
        shape: SHAPE_CAPSULE,
        length_m: 0.2,
        width_m: 0.05,
        height_m: 0.05,
        mass_kg: -1.0,
        friction: 0.5,
        ..FoodDescriptor::TEMPLATE
    };
    let err = liftcell_core::food::PluginFoodType::from_descriptor(&d, Path::new("odd.so")).unwrap_err().to_string().to_string();
    for field in ["descriptor.mass", "descriptor.learning.actions.n", "descriptor.max_grasp_force_n"] {
        assert!(err.contains(field), "{field} not named in: {err}");
    }
    // Vision settings that used to overflow or never return.
    let huge = FoodDescriptor { vision_median_window_px: u32::MAX, vision_open_iterations: u32::MAX, ..d };
    let err = liftcell_core::food::PluginFoodType::from_descriptor(&huge, Path::new("huge.so")).unwrap_err().to_string().to_string();
    assert!(err.contains("vision.median_window_px") && err.contains("vision.open_iterations"), "{err}");
    let bad_shape = FoodDescriptor { shape: 9, ..d };
    assert!(
        liftcell_core::food::PluginFoodType::from_descriptor(&bad_shape, Path::new("odd.so"))
            .unwrap_err()
            .to_string()
            .to_string()
            .contains("unknown shape family 9")
    );
}

#[test]
fn a_mixed_feed_keeps_one_learner_per_type_and_summarises_each() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mixed_sim.ron");
    let (scene, feed) = liftcell::backends().load_scene(&path, &mut liftcell::foods()).unwrap();
    assert_eq!(feed.iter().map(|t| t.spec.name.as_str()).collect::<Vec<_>>(), ["lettuce", "courgette", "bell-pepper"]);
    // Each type brings its own ranges: the courgette learns over the thesis's real-world table.
    assert_eq!((feed[0].learner.ranges.actions.n, feed[1].learner.ranges.actions.n, feed[2].learner.ranges.actions.n), (20, 10, 10));
    let scene = Arc::new(scene);
    let r =
        RolloutPlan { scene: &scene, feed: &feed, algorithm: Algorithm::Lift, episodes: 15, seed: 7, backend: backend(&scene).as_ref() }.rollouts(1, &|_| {});
    let types: std::collections::BTreeSet<&str> = r.records.iter().map(|e| e.food.as_str()).collect();
    assert_eq!(types.len(), 3, "fifteen random draws should see all three types: {types:?}");
    for e in &r.records {
        // Vision measured each object near its true length (lettuce 140·s, courgette
        // 215–250 mm, pepper 95·s mm).
        let expected = match e.food.as_str() {
            "lettuce" => 140.0 * e.scale,
            "courgette" => 235.0 * e.scale,
            _ => 95.0 * e.scale,
        };
        assert!((e.features[0] - expected).abs() < 6.0, "{}: l_a {} vs {expected}", e.food, e.features[0]);
        assert_eq!(e.food_index, feed.iter().position(|t| t.spec.name == e.food).unwrap());
    }
    let s = summarise(&r, 3, 0.0);
    assert_eq!(s.per_type.len(), 3);
    let total: f64 = s.per_type.iter().map(|t| t.objects_per_rollout).sum();
    assert_eq!(total, 15.0);
}

/// A plugin whose entry point aborts or never returns cannot take the host down:
/// `liftcell plugins` probes unknown libraries in a child process with a time limit and
/// refuses them with the reason; `check` of a scene naming one reports it and exits 2.
#[test]
fn a_plugin_that_aborts_or_hangs_is_refused_and_the_host_goes_on() {
    let lib = find_plugin(Path::new("liftcell_test_food_crash")).expect("the fixture is built with the workspace");
    let dir = lib.parent().unwrap().to_owned();
    for (mode, reason) in [("abort", "crashed the probe process"), ("hang", "did not return within")] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_liftcell"))
            .args(["plugins", "--dir"])
            .arg(&dir)
            .env("LIFTCELL_TEST_PLUGIN", mode)
            .env("LIFTCELL_PLUGIN_PROBE_TIMEOUT_S", "1")
            .output()
            .unwrap();
        assert!(out.status.success(), "{mode}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        assert!(text.contains("liftcell_test_food_crash") && text.contains(reason), "{mode}: {text}");
        assert!(text.contains("lettuce"), "the compiled-in types are still listed: {text}");
    }
    let scene = std::env::temp_dir().join(format!("liftcell-crash-scene-{}.ron", std::process::id()));
    std::fs::write(
        &scene,
        format!(
            "Scene(include: [\"{}\"], name: \"crash\", food: (plugins: [\"{}\"], types: [(type: \"lettuce\")]))",
            Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lettuce_sim.ron").display(),
            lib.display()
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_liftcell")).arg("check").arg(&scene).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("crashed the probe process"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A run-time plugin may not silently replace a compiled-in food type.
#[test]
fn a_plugin_may_not_shadow_a_compiled_in_type() {
    #[derive(Debug)]
    struct FakePepper;
    impl liftcell_core::food::FoodType for FakePepper {
        fn name(&self) -> &str {
            "bell-pepper"
        }
        fn version(&self) -> &str {
            "compiled"
        }
        fn spec(&self) -> liftcell_core::food::FoodSpec {
            liftcell_food_lettuce::Lettuce.spec()
        }
    }
    let mut reg = liftcell::foods();
    reg.register(Arc::new(FakePepper));
    let path = find_plugin(Path::new("liftcell_food_bell_pepper")).unwrap();
    let err = reg.load_plugin(&path).unwrap_err().to_string();
    assert!(err.contains("would replace the compiled-in `bell-pepper`"), "{err}");
    assert_eq!(reg.get("bell-pepper").unwrap().version(), "compiled");
}
