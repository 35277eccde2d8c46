//! RON syntax and type errors in the scene's words.

/// A RON syntax or type error in the scene's words ([`describe_ron_error`]), named by the
/// field it is in; the field errors that name their field themselves (unknown, missing,
/// duplicate) and errors outside any field are worded by `outside`. The scene's parse and the
/// backend section's both say their errors through here.
pub(crate) fn ron_message(code: &ron::Error, at: &str, field: Option<String>, outside: impl FnOnce(String) -> String) -> String {
    let message = describe_ron_error(code, at);
    match (code, field) {
        (ron::Error::NoSuchStructField { .. } | ron::Error::MissingStructField { .. } | ron::Error::DuplicateStructField { .. }, _) | (_, None) => {
            outside(message)
        }
        (_, Some(field)) => format!("{field}: {message}"),
    }
}

fn describe_ron_error(code: &ron::Error, at: &str) -> String {
    // What the parser met where it stopped, for the two messages RON words as syntax errors:
    // a fraction in a whole-number field ("Expected comma" at the `.5` of `1.5`) and a
    // negative or too large whole number ("Integer is out of bounds").
    let number: String = at.chars().take_while(|c| c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')).collect();
    match code {
        ron::Error::ExpectedComma | ron::Error::ExpectedStructLikeEnd if number.contains('.') && number.len() > 1 => {
            return format!("expected a whole number, got a fraction ({number}); write it without a decimal point");
        }
        ron::Error::IntegerOutOfBounds => {
            return format!(
                "whole number out of range{}: this field takes a whole number ≥ 0 (a count or a size cannot be negative) that fits its type",
                if number.is_empty() { String::new() } else { format!(" ({number})") }
            );
        }
        _ => {}
    }
    match code {
        ron::Error::NoSuchStructField { expected, found, outer } => {
            format!("unknown field `{found}`{}, expected one of: {}", outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default(), expected.join(", "))
        }
        ron::Error::ExpectedFloat => "expected a number (e.g. 5.0)".into(),
        ron::Error::ExpectedInteger => "expected a whole number (e.g. 300)".into(),
        ron::Error::ExpectedString => "expected a string in double quotes".into(),
        ron::Error::ExpectedBoolean => "expected true or false".into(),
        ron::Error::MissingStructField { field, outer } => {
            format!("missing field `{field}`{}", outer.as_ref().map(|o| format!(" in `{o}`")).unwrap_or_default())
        }
        other => other.to_string(),
    }
}
