//! The broken-scene suite: every malformed scene in `tests/scenes/broken/` must be refused
//! with exactly the first error line in its `.expect` file (`file:line:col: message`, paths
//! relative to that folder; `*` matches any text, for paths that differ between machines).
//! Nothing may panic. `LIFTCELL_BLESS=1 cargo test --test scenes_check` rewrites the
//! `.expect` files from the current output (review the diff before committing).

use std::path::Path;

/// `pattern` with `*` wildcards matches `text` exactly.
fn matches(pattern: &str, text: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == text;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !text.starts_with(first) || !text.ends_with(last) || text.len() < first.len() + last.len() {
        return false;
    }
    let mut rest = &text[first.len()..text.len() - last.len()];
    for p in &parts[1..parts.len() - 1] {
        match rest.find(p) {
            Some(i) => rest = &rest[i + p.len()..],
            None => return false,
        }
    }
    true
}

#[test]
fn every_broken_scene_is_refused_with_its_exact_error_line() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/broken");
    let bless = std::env::var_os("LIFTCELL_BLESS").is_some();
    let mut checked = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    let prefix = format!("{}/", dir.display());
    let mut failures = Vec::new();
    for path in entries {
        if path.extension().is_none_or(|e| e != "ron") {
            continue;
        }
        let err = match liftcell::backends().load_scene(&path, &mut liftcell::foods()) {
            Ok(_) => {
                failures.push(format!("{} was accepted", path.display()));
                continue;
            }
            Err(e) => e,
        };
        let text = err.to_string();
        let first = text.lines().next().unwrap().replace(&prefix, "");
        let expect_path = path.with_extension("expect");
        if bless {
            let keep = std::fs::read_to_string(&expect_path).ok().filter(|old| old.contains('*') && matches(old.trim(), &first));
            std::fs::write(&expect_path, keep.unwrap_or_else(|| first.clone() + "\n")).unwrap();
        }
        let expect = std::fs::read_to_string(&expect_path).unwrap_or_else(|_| panic!("no {}", expect_path.display()));
        if !matches(expect.trim(), &first) {
            failures.push(format!("{}:\n  expected {}\n  got      {first}", path.display(), expect.trim()));
        }
        checked += 1;
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    let all = std::fs::read_dir(&dir).unwrap().filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "ron")).count();
    assert_eq!(checked, all, "every broken scene is checked");
}

#[test]
fn several_problems_are_reported_together() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/broken/two_problems.ron");
    let err = liftcell::backends().load_scene(&path, &mut liftcell::foods()).unwrap_err();
    assert_eq!(err.issues.len(), 2, "{err}");
    assert!(err.issues.iter().all(|i| i.file == path), "{err}");
}

#[test]
fn the_shipped_scenes_are_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (scene, feed) = liftcell::backends().load_scene(&root.join("scenes/lettuce_sim.ron"), &mut liftcell::foods()).unwrap();
    assert_eq!(feed[0].learner.ranges.actions.n, 20);
    assert_eq!(feed[0].learner.ranges.features[0].bins.bins, 10);
    assert_eq!(scene.experiment.rollouts, 10);
    // The URDF named in the shared cell resolves against the cell file, not the scene.
    assert!(scene.urdf_path().is_file(), "{}", scene.urdf_path().display());
    let (scene, feed) = liftcell::backends().load_scene(&root.join("scenes/courgette_sim.ron"), &mut liftcell::foods()).unwrap();
    assert_eq!((scene.experiment.rollouts, scene.experiment.episodes, scene.experiment.success_window), (3, 50, 10));
    assert_eq!((feed[0].learner.ranges.actions.n, feed[0].learner.settings.q0_init, feed[0].learner.settings.epsilon0), (10, 10.0, 1.0));
    // Overridden field by field: the rest of the shared cell's learner is kept.
    assert_eq!((feed[0].learner.settings.alpha0, feed[0].learner.settings.gamma), (0.4, 0.99));
}

/// Every runnable scene the repository ships loads and passes `check` (the shared cell in
/// `scenes/cells/` is an include, loaded through them).
#[test]
fn every_shipped_scene_passes_check() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut names = Vec::new();
    for e in std::fs::read_dir(&root).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_none_or(|x| x != "ron") {
            continue;
        }
        let mut reg = liftcell::foods();
        match liftcell::backends().load_scene(&path, &mut reg) {
            Ok((scene, feed)) => {
                assert!(!feed.is_empty(), "{}: no food", path.display());
                assert!(scene.urdf_path().is_file(), "{}: {}", path.display(), scene.urdf_path().display());
            }
            Err(e) => panic!("{}: {e}", path.display()),
        }
        names.push(path.file_name().unwrap().to_string_lossy().into_owned());
    }
    names.sort();
    assert_eq!(
        names,
        [
            "courgette_real.ron",
            "courgette_real_vision.ron",
            "courgette_sim.ron",
            "lettuce_pick_place.ron",
            "lettuce_sim.ron",
            "lettuce_soft.ron",
            "mixed_sim.ron"
        ]
    );
}
