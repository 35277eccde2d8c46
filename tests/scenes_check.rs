//! The broken-scene suite: every malformed scene in `tests/scenes/broken/` must be refused
//! with `file:line:col: message`, the message containing the text in its `.expect` file, and
//! the reported line must be the one that holds the problem. Nothing may panic.

use liftcell_core::scene::Scene;
use std::path::Path;

#[test]
fn every_broken_scene_is_refused_with_its_location() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/broken");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "ron") {
            continue;
        }
        let expect = std::fs::read_to_string(path.with_extension("expect")).unwrap();
        let expect = expect.trim();
        let err = Scene::load(&path).expect_err(&format!("{} must be refused", path.display()));
        let text = err.to_string();
        let first = text.lines().next().unwrap();
        let prefix = format!("{}:", path.display());
        assert!(first.starts_with(&prefix), "{first}");
        let rest = &first[prefix.len()..];
        let mut parts = rest.splitn(3, ':');
        let line: usize = parts.next().unwrap().parse().unwrap_or_else(|_| panic!("no line in {first}"));
        let col: usize = parts.next().unwrap().parse().unwrap_or_else(|_| panic!("no column in {first}"));
        assert!(line >= 1 && col >= 1);
        assert!(text.contains(expect), "{}: expected `{expect}` in:\n{text}", path.display());
        // Value errors name a field path; the reported line must hold that field.
        if let Some((field, _)) = parts.next().unwrap().trim().split_once(": ") {
            if field.contains('.') && !field.contains(' ') {
                let key = field.rsplit('.').next().unwrap();
                let source = std::fs::read_to_string(&path).unwrap();
                let at = source.lines().nth(line - 1).unwrap_or_default();
                assert!(at.contains(key), "{}: line {line} `{at}` does not hold `{key}`", path.display());
            }
        }
        checked += 1;
    }
    assert!(checked >= 15, "only {checked} broken scenes");
}

#[test]
fn several_problems_are_reported_together() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/lettuce_fast.ron");
    let text = std::fs::read_to_string(&path).unwrap().replace("epsilon: 0.9,", "epsilon: 1.9,").replace("gamma: 0.99,", "gamma: -1.0,");
    let err = Scene::from_str_at(&text, &path).unwrap_err();
    assert_eq!(err.issues.len(), 2, "{err}");
}

#[test]
fn the_shipped_scene_is_valid() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/lettuce_sim.ron");
    let scene = Scene::load(&path).unwrap();
    assert_eq!(scene.learner.actions.n, 20);
    assert_eq!(scene.experiment.rollouts, 10);
}
