//! The scene's `backend:` section: kept as written, parsed by the backend it names, its
//! errors located in the scene's file.

use super::*;

/// The scene's `backend:` section as written: `Sim((…))`, `Sdh((…))`. Core knows no
/// backend's settings; the backend the name selects parses and checks what is inside
/// ([`crate::backend::Backend::scene_settings`], through [`Scene::backend_settings`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BackendSection {
    /// The value as written (comments and all), from its name to its closing parenthesis.
    pub(crate) ron: String,
    /// Byte offset of `ron` in the composed scene text.
    pub(crate) offset: usize,
}

impl BackendSection {
    /// The backend's name: the variant written (`Sim`, `Sdh`).
    pub fn name(&self) -> &str {
        let end = self.ron.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(self.ron.len());
        &self.ron[..end]
    }

    /// The section as written.
    pub fn as_ron(&self) -> &str {
        &self.ron
    }
}

impl<'de> Deserialize<'de> for BackendSection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let raw = Box::<ron::value::RawValue>::deserialize(d)?;
        Ok(Self { ron: raw.get_ron().to_owned(), offset: 0 })
    }
}

impl Serialize for BackendSection {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.ron)
    }
}

impl Scene {
    /// Replaces the scene's backend section with `NAME(settings)` (a program that points a
    /// loaded scene somewhere else: tests aiming the SDH backend at an emulator's ports).
    /// Problems found in it later are located at the scene's `backend` field.
    pub fn set_backend_settings(&mut self, name: &str, settings: &impl Serialize) -> Result<(), String> {
        let inner = ron::to_string(settings).map_err(|e| format!("backend {name}: {e}"))?;
        let ron = format!("{name}({inner})");
        self.backend = BackendSection { offset: self.composed.value_offset("backend", ""), ron };
        Ok(())
    }

    /// The settings inside the scene's `backend: NAME(…)`, parsed as `T` by the backend
    /// called `name`; syntax and type errors located at their `file:line:col` like those of
    /// the rest of the scene.
    pub fn backend_settings<T: serde::de::DeserializeOwned>(&self, name: &str) -> Result<T, SceneError> {
        let section = &self.backend;
        let whole = |message: String| {
            let (file, line, col) = self.composed.position(section.offset);
            SceneError { issues: vec![SceneIssue { file, line, col, message: format!("backend: {message}") }] }
        };
        if section.name() != name {
            return Err(whole(format!("the scene selects `{}`, not `{name}`", section.name())));
        }
        let rest = &section.ron[name.len()..];
        let inner = rest.trim_start().strip_prefix('(').and_then(|r| r.strip_suffix(')')).ok_or_else(|| whole(format!("expected `{name}((…settings…))`")))?;
        let inner_offset = section.offset + section.ron.len() - 1 - inner.len();
        let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        options.from_str(inner).map_err(|e| {
            let offset = inner_offset + byte_of_line_col(inner, e.span.start.line.max(1), e.span.start.col.max(1));
            let (file, line, col) = self.composed.position(offset);
            let before = self.composed.text.get(offset.saturating_sub(1)..).unwrap_or("");
            let message = ron_message(&e.code, before, self.composed.field_path_at_offset(offset), |m| format!("backend: {m}"));
            SceneError { issues: vec![SceneIssue { file, line, col, message }] }
        })
    }
}
