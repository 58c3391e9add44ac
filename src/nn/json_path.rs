//! Where in a JSON document a `serde_json` error is: the dotted path of the value (or of the
//! object whose key) it stopped at, so that a model file's error names the part that is wrong
//! (`header: architecture.hidden: ...`) and not only the file.

/// `e`, from reading `text`, prefixed with the JSON path where it stopped (none at the top).
pub fn describe(text: &[u8], e: &serde_json::Error) -> String {
    match path_at(text, offset(text, e.line(), e.column())) {
        p if p.is_empty() => e.to_string(),
        p => format!("{p}: {e}"),
    }
}

/// The byte offset of 1-based `line` and `column` (serde's position, just past the token).
fn offset(text: &[u8], line: usize, column: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match text[start..].iter().position(|&b| b == b'\n') {
            Some(i) => start += i + 1,
            None => return text.len(),
        }
    }
    (start + column).min(text.len())
}

enum Frame {
    /// An object, with the key whose value is being read (none while a key is expected).
    Object(Option<String>),
    /// An array, at this element.
    Array(usize),
}

/// The path of open containers at `end` of `text`: keys, and `[i]` for array elements.
fn path_at(text: &[u8], end: usize) -> String {
    let mut stack: Vec<Frame> = Vec::new();
    let (mut in_string, mut escaped) = (false, false);
    let (mut string, mut last) = (Vec::new(), None::<String>);
    for &b in &text[..end] {
        if in_string {
            match (escaped, b) {
                (true, _) => {
                    escaped = false;
                    string.push(b);
                }
                (false, b'\\') => escaped = true,
                (false, b'"') => {
                    in_string = false;
                    last = Some(String::from_utf8_lossy(&string).into_owned());
                }
                _ => string.push(b),
            }
            continue;
        }
        match b {
            b'"' => {
                in_string = true;
                string.clear();
            }
            b'{' => stack.push(Frame::Object(None)),
            b'[' => stack.push(Frame::Array(0)),
            b'}' | b']' => {
                stack.pop();
            }
            b':' => {
                if let Some(Frame::Object(k)) = stack.last_mut() {
                    *k = last.take();
                }
            }
            b',' => match stack.last_mut() {
                Some(Frame::Object(k)) => *k = None,
                Some(Frame::Array(i)) => *i += 1,
                None => {}
            },
            _ => {}
        }
    }
    let mut path = String::new();
    for f in &stack {
        match f {
            Frame::Object(Some(k)) => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
            }
            Frame::Object(None) => {}
            Frame::Array(i) => path.push_str(&format!("[{i}]")),
        }
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        hidden: Vec<usize>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Outer {
        task: String,
        inner: Inner,
    }

    fn err(text: &str) -> String {
        let e = serde_json::from_str::<Outer>(text).unwrap_err();
        describe(text.as_bytes(), &e)
    }

    #[test]
    fn errors_are_prefixed_with_the_path_of_the_value() {
        let e = err(r#"{"task": "t", "inner": {"hidden": [3, "x"]}}"#);
        assert!(
            e.starts_with("inner.hidden[1]: invalid type: string"),
            "{e}"
        );
        let e = err(r#"{"task": "t, {", "inner": {"hidden": [], "width": 2}}"#);
        assert!(e.starts_with("inner: unknown field `width`"), "{e}");
        let e = err("{\"task\": 3,\n \"inner\": {}}");
        assert!(e.starts_with("task: invalid type: integer"), "{e}");
        let e = err(r#"{"task": "t"}"#);
        assert!(e.starts_with("missing field `inner`"), "{e}");
    }
}
