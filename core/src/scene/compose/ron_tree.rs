//! A structural RON reader: finds structs, fields and values (with their byte spans)
//! without interpreting them, for composing and for locating fields.

#[derive(Debug, Clone)]
pub(super) enum Node {
    /// `Name(key: value, …)` or `(key: value, …)`.
    Struct { name: Option<Span>, fields: Vec<(Span, Node)> },
    /// `Name(value)` whose value is itself a struct or a wrapper (newtype variants).
    Wrapped { name: Span, inner: Box<Node> },
    /// Anything else, as written.
    Leaf(Span),
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub(super) file: usize,
    pub(super) start: usize,
    pub(super) end: usize,
}

pub(super) fn value_span(n: &Node) -> Span {
    match n {
        Node::Leaf(s) => *s,
        Node::Wrapped { name, .. } => *name,
        Node::Struct { name, .. } => name.unwrap_or(Span { file: 0, start: 0, end: 0 }),
    }
}

/// A structural RON reader: finds structs, fields and values without interpreting them.
pub(super) struct Parser<'a> {
    pub(super) text: &'a str,
    pub(super) file: usize,
}

pub(super) type ParseResult<T> = Result<T, (usize, String)>;

impl Parser<'_> {
    pub(super) fn bytes(&self) -> &[u8] {
        self.text.as_bytes()
    }

    /// Skips whitespace and comments (`//`, nested `/* */`).
    pub(super) fn skip(&self, mut at: usize) -> usize {
        let b = self.bytes();
        loop {
            while at < b.len() && b[at].is_ascii_whitespace() {
                at += 1;
            }
            if b[at..].starts_with(b"//") {
                while at < b.len() && b[at] != b'\n' {
                    at += 1;
                }
            } else if b[at..].starts_with(b"/*") {
                let mut depth = 0;
                while at < b.len() {
                    if b[at..].starts_with(b"/*") {
                        depth += 1;
                        at += 2;
                    } else if b[at..].starts_with(b"*/") {
                        depth -= 1;
                        at += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        at += 1;
                    }
                }
            } else {
                return at;
            }
        }
    }

    pub(super) fn document(&self, start: usize) -> ParseResult<Node> {
        let at = self.skip(start);
        let (node, end) = self.value(at)?;
        let end = self.skip(end);
        if end < self.text.len() {
            return Err((end, "unexpected text after the scene's closing parenthesis".into()));
        }
        Ok(node)
    }

    pub(super) fn ident_end(&self, at: usize) -> usize {
        let b = self.bytes();
        let mut e = at;
        while e < b.len() && (b[e].is_ascii_alphanumeric() || b[e] == b'_') {
            e += 1;
        }
        e
    }

    pub(super) fn span(&self, start: usize, end: usize) -> Span {
        Span { file: self.file, start, end }
    }

    /// One value starting at `at` (whitespace skipped); returns it and the end offset.
    pub(super) fn value(&self, at: usize) -> ParseResult<(Node, usize)> {
        let b = self.bytes();
        if at >= b.len() {
            return Err((at, "unexpected end of file: a value is missing".into()));
        }
        let c = b[at];
        if c == b'(' {
            return self.group(None, at);
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            // `r"…"` / `r#"…"#` raw strings start like identifiers.
            if c == b'r' && matches!(b.get(at + 1), Some(b'"' | b'#')) {
                let end = self.raw_string(at)?;
                return Ok((Node::Leaf(self.span(at, end)), end));
            }
            let name_end = self.ident_end(at);
            let next = self.skip(name_end);
            if b.get(next) == Some(&b'(') {
                return self.group(Some(self.span(at, name_end)), next);
            }
            return Ok((Node::Leaf(self.span(at, name_end)), name_end));
        }
        let end = match c {
            b'[' | b'{' => self.balanced(at)?,
            b'"' => self.string(at)?,
            b'\'' => self.char_lit(at)?,
            b')' | b']' | b'}' | b',' => return Err((at, format!("expected a value, found `{}`", c as char))),
            _ => {
                let mut e = at;
                while e < b.len() && !matches!(b[e], b',' | b')' | b']' | b'}') && !b[e].is_ascii_whitespace() && !b[e..].starts_with(b"//") {
                    e += 1;
                }
                e
            }
        };
        Ok((Node::Leaf(self.span(at, end)), end))
    }

    /// A parenthesised group at `open` (the `(`), optionally named.
    pub(super) fn group(&self, name: Option<Span>, open: usize) -> ParseResult<(Node, usize)> {
        let b = self.bytes();
        let first = self.skip(open + 1);
        let is_struct = {
            let e = self.ident_end(first);
            e > first && !b[first].is_ascii_digit() && {
                let after = self.skip(e);
                b.get(after) == Some(&b':') && b.get(after + 1) != Some(&b':')
            }
        };
        let whole = |end: usize| Node::Leaf(self.span(name.map_or(open, |n| n.start), end));
        if is_struct {
            let mut fields: Vec<(Span, Node)> = Vec::new();
            let mut at = first;
            loop {
                at = self.skip(at);
                match b.get(at) {
                    None => return Err((open, "this parenthesis is never closed".into())),
                    Some(b')') => return Ok((Node::Struct { name, fields }, at + 1)),
                    _ => {}
                }
                let key_end = self.ident_end(at);
                if key_end == at {
                    return Err((at, format!("expected a field name, found `{}`", self.text[at..].chars().next().unwrap_or(' '))));
                }
                let colon = self.skip(key_end);
                if b.get(colon) != Some(&b':') {
                    return Err((colon, format!("expected `:` after field `{}`", &self.text[at..key_end])));
                }
                let key = self.span(at, key_end);
                if fields.iter().any(|(k, _)| self.text[k.start..k.end] == self.text[at..key_end]) {
                    return Err((at, format!("field `{}` is given twice", &self.text[at..key_end])));
                }
                let (value, end) = self.value(self.skip(colon + 1))?;
                fields.push((key, value));
                at = self.skip(end);
                match b.get(at) {
                    Some(b',') => at += 1,
                    Some(b')') => {}
                    None => return Err((open, "this parenthesis is never closed".into())),
                    Some(&c) => return Err((at, format!("expected `,` or `)` after a field, found `{}`", c as char))),
                }
            }
        }
        // A newtype wrapper around one struct (`Sim((…))`, `Some((…))`) can merge its inside.
        if let (Some(name), true) = (name, b.get(first) == Some(&b'(') || (b.get(first).is_some_and(|c| c.is_ascii_alphabetic())))
            && let Ok((inner, end)) = self.value(first)
        {
            let close = self.skip(end);
            let trailing = if b.get(close) == Some(&b',') { self.skip(close + 1) } else { close };
            if b.get(trailing) == Some(&b')') && matches!(inner, Node::Struct { .. } | Node::Wrapped { .. }) {
                return Ok((Node::Wrapped { name, inner: Box::new(inner) }, trailing + 1));
            }
        }
        let end = self.balanced(open)?;
        Ok((whole(end), end))
    }

    /// End offset (exclusive) of the bracketed group opening at `open`.
    pub(super) fn balanced(&self, open: usize) -> ParseResult<usize> {
        let b = self.bytes();
        let mut stack = vec![b[open]];
        let mut at = open + 1;
        while let Some(&top) = stack.last() {
            at = self.skip(at);
            let Some(&c) = b.get(at) else {
                return Err((open, format!("this `{}` is never closed", top as char)));
            };
            match c {
                b'(' | b'[' | b'{' => {
                    stack.push(c);
                    at += 1;
                }
                b')' | b']' | b'}' => {
                    let want = match top {
                        b'(' => b')',
                        b'[' => b']',
                        _ => b'}',
                    };
                    if c != want {
                        return Err((at, format!("expected `{}`, found `{}`", want as char, c as char)));
                    }
                    stack.pop();
                    at += 1;
                }
                b'"' => at = self.string(at)?,
                b'\'' => at = self.char_lit(at)?,
                b'r' if matches!(b.get(at + 1), Some(b'"' | b'#')) => at = self.raw_string(at)?,
                _ => at += 1,
            }
        }
        Ok(at)
    }

    pub(super) fn string(&self, open: usize) -> ParseResult<usize> {
        let b = self.bytes();
        let mut at = open + 1;
        while at < b.len() {
            match b[at] {
                b'\\' => at += 2,
                b'"' => return Ok(at + 1),
                _ => at += 1,
            }
        }
        Err((open, "this string is never closed".into()))
    }

    pub(super) fn raw_string(&self, open: usize) -> ParseResult<usize> {
        let b = self.bytes();
        let mut at = open + 1;
        let mut hashes = 0;
        while b.get(at) == Some(&b'#') {
            hashes += 1;
            at += 1;
        }
        if b.get(at) != Some(&b'"') {
            return Err((open, "malformed raw string".into()));
        }
        let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
        match self.text.as_bytes()[at + 1..].windows(close.len()).position(|w| w == close.as_slice()) {
            Some(p) => Ok(at + 1 + p + close.len()),
            None => Err((open, "this raw string is never closed".into())),
        }
    }

    pub(super) fn char_lit(&self, open: usize) -> ParseResult<usize> {
        let b = self.bytes();
        let mut at = open + 1;
        while at < b.len() {
            match b[at] {
                b'\\' => at += 2,
                b'\'' => return Ok(at + 1),
                b'\n' => break,
                _ => at += 1,
            }
        }
        Err((open, "this character literal is never closed".into()))
    }
}

/// From `key: [ (a: 1, b: …` up to an offset: the index of the list entry the offset is in and
/// the last field name written in that entry, if the key's value is a list.
pub(super) fn list_entry_field(tail: &str) -> Option<(usize, Option<String>)> {
    let after_key = tail.find(':').map(|i| &tail[i + 1..])?;
    let trimmed = after_key.trim_start();
    let body = trimmed.strip_prefix('[')?;
    let (mut depth, mut index, mut in_string, mut escaped) = (0i32, 0usize, false, false);
    let mut ident = String::new();
    let mut field: Option<String> = None;
    for c in body.chars() {
        if in_string {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '(' | '[' | '{' => {
                depth += 1;
                ident.clear();
            }
            ')' | ']' | '}' => {
                depth -= 1;
                if depth < 0 {
                    return None;
                }
            }
            ',' if depth == 0 => {
                index += 1;
                field = None;
            }
            ':' if depth == 1 && !ident.is_empty() => field = Some(std::mem::take(&mut ident)),
            c if c.is_alphanumeric() || c == '_' => ident.push(c),
            _ => ident.clear(),
        }
    }
    Some((index, field))
}
