//! JSON with byte spans (RFC 8259): the rewrite patches numbers and strings in place, so every
//! value keeps the range of the text it came from.

// value keeps the range of the text it came from.

#[derive(Debug)]
pub(super) enum J {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<Node>),
    Obj(Vec<(String, Node)>),
}

#[derive(Debug)]
pub(super) struct Node {
    pub(super) v: J,
    pub(super) start: usize,
    pub(super) end: usize,
}

/// Nesting beyond this is refused (a parser recursing on `[[[[...` would overflow its stack).
pub(super) const MAX_DEPTH: usize = 128;

pub(super) struct Parser<'a> {
    b: &'a [u8],
    i: usize,
}

impl Parser<'_> {
    fn err(&self, what: &str) -> String {
        format!("bad glTF JSON at byte {}: {what}", self.i)
    }
    fn ws(&mut self) {
        while self.i < self.b.len() && matches!(self.b[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }
    fn value(&mut self, depth: usize) -> Result<Node, String> {
        if depth > MAX_DEPTH {
            return Err(self.err("nested too deeply"));
        }
        self.ws();
        let start = self.i;
        let v = match self.b.get(self.i) {
            None => return Err(self.err("unexpected end")),
            Some(b'{') => {
                self.i += 1;
                let mut items = Vec::new();
                self.ws();
                if self.b.get(self.i) == Some(&b'}') {
                    self.i += 1;
                } else {
                    loop {
                        self.ws();
                        if self.b.get(self.i) != Some(&b'"') {
                            return Err(self.err("expected a key"));
                        }
                        let k = self.string()?;
                        self.ws();
                        if self.b.get(self.i) != Some(&b':') {
                            return Err(self.err("expected ':'"));
                        }
                        self.i += 1;
                        let v = self.value(depth + 1)?;
                        items.push((k, v));
                        self.ws();
                        match self.b.get(self.i) {
                            Some(b',') => self.i += 1,
                            Some(b'}') => {
                                self.i += 1;
                                break;
                            }
                            _ => return Err(self.err("expected ',' or '}'")),
                        }
                    }
                }
                J::Obj(items)
            }
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                self.ws();
                if self.b.get(self.i) == Some(&b']') {
                    self.i += 1;
                } else {
                    loop {
                        items.push(self.value(depth + 1)?);
                        self.ws();
                        match self.b.get(self.i) {
                            Some(b',') => self.i += 1,
                            Some(b']') => {
                                self.i += 1;
                                break;
                            }
                            _ => return Err(self.err("expected ',' or ']'")),
                        }
                    }
                }
                J::Arr(items)
            }
            Some(b'"') => J::Str(self.string()?),
            Some(b't') => self.word("true", J::Bool(true))?,
            Some(b'f') => self.word("false", J::Bool(false))?,
            Some(b'n') => self.word("null", J::Null)?,
            Some(b'-' | b'0'..=b'9') => J::Num(self.number()?),
            Some(_) => return Err(self.err("unexpected character")),
        };
        Ok(Node {
            v,
            start,
            end: self.i,
        })
    }
    fn word(&mut self, w: &str, v: J) -> Result<J, String> {
        if self.b[self.i..].starts_with(w.as_bytes()) {
            self.i += w.len();
            Ok(v)
        } else {
            Err(self.err("unexpected word"))
        }
    }
    fn number(&mut self) -> Result<f64, String> {
        let s = self.i;
        let digits = |p: &mut Self| {
            let a = p.i;
            while p.i < p.b.len() && p.b[p.i].is_ascii_digit() {
                p.i += 1;
            }
            p.i > a
        };
        if self.b.get(self.i) == Some(&b'-') {
            self.i += 1;
        }
        if self.b.get(self.i) == Some(&b'0') {
            self.i += 1;
        } else if !digits(self) {
            return Err(self.err("bad number"));
        }
        if self.b.get(self.i) == Some(&b'.') {
            self.i += 1;
            if !digits(self) {
                return Err(self.err("bad number"));
            }
        }
        if matches!(self.b.get(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            if matches!(self.b.get(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            if !digits(self) {
                return Err(self.err("bad number"));
            }
        }
        std::str::from_utf8(&self.b[s..self.i])
            .ok()
            .and_then(|t| t.parse().ok())
            .ok_or_else(|| self.err("bad number"))
    }
    fn hex4(&mut self) -> Result<u32, String> {
        let h = self
            .b
            .get(self.i..self.i + 4)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u32::from_str_radix(h, 16).ok())
            .ok_or_else(|| self.err("bad \\u escape"))?;
        self.i += 4;
        Ok(h)
    }
    fn string(&mut self) -> Result<String, String> {
        self.i += 1; // the opening quote
        let mut out = Vec::new();
        loop {
            let c = *self
                .b
                .get(self.i)
                .ok_or_else(|| self.err("unterminated string"))?;
            self.i += 1;
            match c {
                b'"' => break,
                b'\\' => {
                    let e = *self.b.get(self.i).ok_or_else(|| self.err("bad escape"))?;
                    self.i += 1;
                    let ch = match e {
                        b'"' => '"',
                        b'\\' => '\\',
                        b'/' => '/',
                        b'b' => '\u{8}',
                        b'f' => '\u{c}',
                        b'n' => '\n',
                        b'r' => '\r',
                        b't' => '\t',
                        b'u' => {
                            let mut u = self.hex4()?;
                            if (0xD800..0xDC00).contains(&u) && self.b[self.i..].starts_with(b"\\u")
                            {
                                let back = self.i;
                                self.i += 2;
                                let lo = self.hex4()?;
                                if (0xDC00..0xE000).contains(&lo) {
                                    u = 0x10000 + ((u - 0xD800) << 10) + (lo - 0xDC00);
                                } else {
                                    self.i = back;
                                }
                            }
                            char::from_u32(u).unwrap_or('\u{FFFD}')
                        }
                        _ => return Err(self.err("bad escape")),
                    };
                    let mut buf = [0; 4];
                    out.extend_from_slice(ch.encode_utf8(&mut buf).as_bytes());
                }
                0..=0x1f => return Err(self.err("control character in a string")),
                _ => out.push(c),
            }
        }
        // The whole text was checked to be UTF-8 and escapes give whole characters.
        String::from_utf8(out).map_err(|_| self.err("string is not UTF-8"))
    }
}

pub(super) fn parse_json(text: &[u8]) -> Result<Node, String> {
    std::str::from_utf8(text).map_err(|e| format!("glTF JSON is not UTF-8: {e}"))?;
    let mut p = Parser { b: text, i: 0 };
    // A byte order mark is not allowed by the specification but written by some tools.
    if text.starts_with("\u{feff}".as_bytes()) {
        p.i = 3;
    }
    let root = p.value(0)?;
    p.ws();
    // A GLB JSON chunk is padded with spaces (handled by `ws`); some writers pad with NULs.
    while p.i < text.len() && text[p.i] == 0 {
        p.i += 1;
    }
    if p.i != text.len() {
        return Err(p.err("text after the JSON value"));
    }
    Ok(root)
}

impl Node {
    pub(super) fn get(&self, key: &str) -> Option<&Node> {
        match &self.v {
            // The last of duplicate keys, as most JSON readers do.
            J::Obj(items) => items.iter().rev().find(|(k, _)| k == key).map(|(_, v)| v),
            _ => None,
        }
    }
    pub(super) fn arr(&self) -> Option<&[Node]> {
        match &self.v {
            J::Arr(a) => Some(a),
            _ => None,
        }
    }
    pub(super) fn num(&self) -> Option<f64> {
        match self.v {
            J::Num(x) => Some(x),
            _ => None,
        }
    }
    pub(super) fn str(&self) -> Option<&str> {
        match &self.v {
            J::Str(s) => Some(s),
            _ => None,
        }
    }
    /// A non-negative integer (glTF indices, counts, offsets).
    pub(super) fn index(&self) -> Option<usize> {
        self.num()
            .filter(|x| *x >= 0.0 && x.fract() == 0.0 && *x <= 9.007_199_254_740_992e15)
            .map(|x| x as usize)
    }
}

/// The array `root[key]` (absent: empty), refused when not an array.
pub(super) fn list<'a>(root: &'a Node, key: &str) -> Result<&'a [Node], String> {
    match root.get(key) {
        None => Ok(&[]),
        Some(n) => n
            .arr()
            .ok_or_else(|| format!("glTF '{key}' is not an array")),
    }
}

/// `obj[key]` as an index or size; `default` when absent.
pub(super) fn field(
    obj: &Node,
    key: &str,
    default: Option<usize>,
    what: &str,
) -> Result<usize, String> {
    match obj.get(key) {
        None => default.ok_or_else(|| format!("{what} has no '{key}'")),
        Some(n) => n
            .index()
            .ok_or_else(|| format!("{what}: '{key}' is not a non-negative integer")),
    }
}

pub(super) fn has_extension(obj: &Node, names: &[&str]) -> Option<String> {
    let ext = obj.get("extensions")?;
    names
        .iter()
        .find(|n| ext.get(n).is_some())
        .map(|n| n.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_spans_and_values() {
        let t = br#" {"a": [1, -2.5e1, 0.0], "s": "x\u00e9\/y", "n": null, "b": true} "#;
        let r = parse_json(t).unwrap();
        let a = r.get("a").unwrap().arr().unwrap();
        assert_eq!(a[1].num(), Some(-25.0));
        assert_eq!(&t[a[1].start..a[1].end], b"-2.5e1");
        assert_eq!(r.get("s").unwrap().str(), Some("xé/y"));
        for bad in [
            &b"{"[..],
            b"[1,]",
            b"{\"a\" 1}",
            b"01",
            b"[1] x",
            b"\"\x01\"",
            b"-",
            b"1.",
        ] {
            assert!(
                parse_json(bad).is_err(),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
        let deep = "[".repeat(MAX_DEPTH + 2);
        assert!(parse_json(deep.as_bytes()).unwrap_err().contains("deeply"));
    }
}
