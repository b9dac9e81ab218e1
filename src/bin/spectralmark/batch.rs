//! Batch mode (issue 24): `embed --batch MANIFEST` and `detect --batch MANIFEST [--keys FILE]`.
//!
//! A manifest is CSV with a header (`input,output,key,payload` for embed, `input,key` for
//! detect; any column order, other columns ignored) or JSON lines (one object per row with
//! the same fields), told apart by the extension (.csv / .jsonl). Relative paths in it are
//! relative to the manifest's directory. Files are processed in parallel, one per task on the
//! global thread pool (`--threads`); the library's results do not depend on the thread count,
//! and the report is written in manifest order, so a run gives the same outputs and report
//! for any `--threads`.
//!
//! The report has one JSON object per row (`--report FILE`, default stdout): `row` (0-based
//! data row), `line` (in the manifest), `input` (and `output`) as written in the manifest,
//! `status` ("ok", "error" or "skipped"), then the results (embed: `method`, `carriers`,
//! `payload_bits`, `check_bits`, `digest`, `output_digest`; detect: `verdict`, `method`,
//! `payload`, `p_false`, `readings`, with `--keys` also `keys_found` and `matches`, and
//! `digest`), or for an error its exit `code` and `error` message. With several keys a row's
//! `p_false` (and each match's) is the family's: the chance that any of the keys tried is
//! reported found on a file without its mark (the union bound, each key's own times the
//! keys), and each match also has `p_false_per_key`. No timings: the report is the same for
//! any run of the same inputs (the rate, files per second and per thread, goes to stderr).
//!
//! Resuming: `digest` is the SHA-256 of the input file's bytes, the key(s), the payload, the
//! output path and the tool's version. A run with `--report FILE` reads FILE first, and a row
//! whose digest matches a row done there ("ok" or "skipped"), and for embed whose output file
//! still has the recorded `output_digest`, is not done again: it is reported "skipped" with
//! the results recorded then. While it runs, each finished row is appended to FILE at once (a
//! killed run leaves the rows done so far there); at the end FILE is replaced atomically by
//! the report in manifest order. Outputs are written atomically (`formats::atomic_write`).
//!
//! Exit code: 0 if every row is "ok" or "skipped" (detect: and every file carries a mark); else
//! the code of the first failed row in manifest order (1 a file cannot be written, 2 a bad row
//! such as an invalid payload, 3 input, 4 capacity); else 5 (detect: some file carries no mark
//! of its key(s)). 2 also for a manifest that cannot be used at all (no such column), 3 for
//! one that cannot be read; 130 after Ctrl-C (the rows done so far are in the report file).

use super::{
    CAPACITY, Fail, INPUT, INTERRUPTED, NOT_FOUND, OTHER, SIGINT_SEEN, bits_to_hex, hex_to_bits,
};
use rayon::prelude::*;
use sha2::{Digest, Sha256};
use spectralmark::{Mesh, Verdict, formats};
use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::Ordering;

const USAGE: u8 = 2;

// ---------------------------------------------------------------------------------------
// A small JSON reader and writer (manifest rows, report lines).

/// A JSON value; numbers keep their text, objects their order.
#[derive(Clone, Debug, PartialEq)]
enum Json {
    Null,
    Bool(bool),
    Num(String),
    Str(String),
    Arr(Vec<Json>),
    Obj(Vec<(String, Json)>),
}

impl Json {
    fn get(&self, name: &str) -> Option<&Json> {
        match self {
            Json::Obj(fields) => fields.iter().find(|(k, _)| k == name).map(|(_, v)| v),
            _ => None,
        }
    }

    fn as_str(&self) -> Option<&str> {
        match self {
            Json::Str(s) => Some(s),
            _ => None,
        }
    }

    fn str(s: impl Into<String>) -> Json {
        Json::Str(s.into())
    }

    fn num(x: impl std::fmt::Debug) -> Json {
        Json::Num(format!("{x:?}"))
    }

    fn write(&self, out: &mut String) {
        match self {
            Json::Null => out.push_str("null"),
            Json::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Json::Num(n) => out.push_str(n),
            Json::Str(s) => write_str(s, out),
            Json::Arr(items) => {
                out.push('[');
                for (i, v) in items.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    v.write(out);
                }
                out.push(']');
            }
            Json::Obj(fields) => {
                out.push('{');
                for (i, (k, v)) in fields.iter().enumerate() {
                    if i > 0 {
                        out.push(',');
                    }
                    write_str(k, out);
                    out.push(':');
                    v.write(out);
                }
                out.push('}');
            }
        }
    }

    fn to_line(&self) -> String {
        let mut s = String::new();
        self.write(&mut s);
        s
    }
}

fn write_str(s: &str, out: &mut String) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
}

/// Parses one JSON value that makes up the whole of `text`.
fn parse_json(text: &str) -> Result<Json, String> {
    let mut p = JsonParser {
        s: text.as_bytes(),
        i: 0,
        depth: 0,
    };
    let v = p.value()?;
    p.ws();
    if p.i != p.s.len() {
        return Err(format!("unexpected text at column {}", p.i + 1));
    }
    Ok(v)
}

struct JsonParser<'a> {
    s: &'a [u8],
    i: usize,
    depth: usize,
}

impl JsonParser<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && matches!(self.s[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn err<T>(&self, what: &str) -> Result<T, String> {
        Err(format!("{what} at column {}", self.i + 1))
    }

    fn eat(&mut self, c: u8) -> bool {
        self.ws();
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn value(&mut self) -> Result<Json, String> {
        self.ws();
        self.depth += 1;
        if self.depth > 64 {
            return self.err("nested too deeply");
        }
        let v = match self.s.get(self.i) {
            None => self.err("unexpected end"),
            Some(b'{') => {
                self.i += 1;
                let mut fields = Vec::new();
                if !self.eat(b'}') {
                    loop {
                        self.ws();
                        if self.s.get(self.i) != Some(&b'"') {
                            return self.err("expected a string key");
                        }
                        let k = self.string()?;
                        if !self.eat(b':') {
                            return self.err("expected ':'");
                        }
                        let v = self.value()?;
                        fields.push((k, v));
                        if self.eat(b'}') {
                            break;
                        }
                        if !self.eat(b',') {
                            return self.err("expected ',' or '}'");
                        }
                    }
                }
                Ok(Json::Obj(fields))
            }
            Some(b'[') => {
                self.i += 1;
                let mut items = Vec::new();
                if !self.eat(b']') {
                    loop {
                        items.push(self.value()?);
                        if self.eat(b']') {
                            break;
                        }
                        if !self.eat(b',') {
                            return self.err("expected ',' or ']'");
                        }
                    }
                }
                Ok(Json::Arr(items))
            }
            Some(b'"') => self.string().map(Json::Str),
            Some(b't') if self.s[self.i..].starts_with(b"true") => {
                self.i += 4;
                Ok(Json::Bool(true))
            }
            Some(b'f') if self.s[self.i..].starts_with(b"false") => {
                self.i += 5;
                Ok(Json::Bool(false))
            }
            Some(b'n') if self.s[self.i..].starts_with(b"null") => {
                self.i += 4;
                Ok(Json::Null)
            }
            Some(c) if *c == b'-' || c.is_ascii_digit() => {
                let start = self.i;
                while self.i < self.s.len()
                    && matches!(
                        self.s[self.i],
                        b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9'
                    )
                {
                    self.i += 1;
                }
                let text = std::str::from_utf8(&self.s[start..self.i]).expect("ASCII");
                if text.parse::<f64>().is_err() {
                    return self.err("invalid number");
                }
                Ok(Json::Num(text.to_string()))
            }
            Some(_) => self.err("unexpected character"),
        };
        self.depth -= 1;
        v
    }

    /// A string; `self.i` is at its opening quote.
    fn string(&mut self) -> Result<String, String> {
        self.i += 1;
        let mut out: Vec<u8> = Vec::new();
        loop {
            let Some(&c) = self.s.get(self.i) else {
                return self.err("unterminated string");
            };
            self.i += 1;
            match c {
                b'"' => break,
                b'\\' => {
                    let Some(&e) = self.s.get(self.i) else {
                        return self.err("unterminated string");
                    };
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
                            let hi = self.hex4()?;
                            let code = if (0xd800..0xdc00).contains(&hi)
                                && self.s[self.i..].starts_with(b"\\u")
                            {
                                self.i += 2;
                                let lo = self.hex4()?;
                                if !(0xdc00..0xe000).contains(&lo) {
                                    return self.err("invalid surrogate pair");
                                }
                                0x10000 + ((hi - 0xd800) << 10) + (lo - 0xdc00)
                            } else {
                                hi
                            };
                            match char::from_u32(code) {
                                Some(ch) => ch,
                                None => return self.err("invalid \\u escape"),
                            }
                        }
                        _ => return self.err("invalid escape"),
                    };
                    let mut buf = [0u8; 4];
                    out.extend_from_slice(ch.encode_utf8(&mut buf).as_bytes());
                }
                c if c < 0x20 => return self.err("control character in a string"),
                c => out.push(c),
            }
        }
        String::from_utf8(out).or_else(|_| self.err("invalid UTF-8"))
    }

    fn hex4(&mut self) -> Result<u32, String> {
        let digits = self
            .s
            .get(self.i..self.i + 4)
            .ok_or("unterminated \\u escape")?;
        let text = std::str::from_utf8(digits).map_err(|_| "invalid \\u escape".to_string())?;
        let v = u32::from_str_radix(text, 16).map_err(|_| "invalid \\u escape".to_string())?;
        self.i += 4;
        Ok(v)
    }
}

// ---------------------------------------------------------------------------------------
// The manifest.

/// One data row of the manifest: its fields by column name, or why it cannot be used.
struct Row {
    /// Line of the manifest it starts on (1-based).
    line: usize,
    fields: HashMap<String, String>,
    problem: Option<String>,
}

impl Row {
    /// A field, `None` when missing or empty.
    fn field(&self, name: &str) -> Option<&str> {
        self.fields
            .get(name)
            .map(String::as_str)
            .filter(|s| !s.is_empty())
    }

    /// A field as written, "" when missing (for the report).
    fn shown(&self, name: &str) -> &str {
        self.fields.get(name).map_or("", String::as_str)
    }
}

/// CSV records (RFC 4180: quoted fields with "" for a quote, CRLF or LF) with the line each
/// starts on; unquoted fields are trimmed of surrounding spaces and tabs, blank lines skipped.
fn csv_records(text: &str) -> Result<Vec<(usize, Vec<String>)>, String> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut records = Vec::new();
    let mut chars = text.chars().peekable();
    let mut line = 1;
    while chars.peek().is_some() {
        let start = line;
        let mut fields = Vec::new();
        let mut field = String::new();
        let mut quoted = false;
        loop {
            match chars.next() {
                None => {
                    fields.push(finish(field, quoted));
                    break;
                }
                Some('"') if field.trim().is_empty() && !quoted => {
                    quoted = true;
                    field.clear();
                    loop {
                        match chars.next() {
                            None => return Err(format!("line {start}: unterminated quoted field")),
                            Some('"') if chars.peek() == Some(&'"') => {
                                chars.next();
                                field.push('"');
                            }
                            Some('"') => break,
                            Some(c) => {
                                if c == '\n' {
                                    line += 1;
                                }
                                field.push(c);
                            }
                        }
                    }
                    // Only spaces may follow the closing quote.
                    while matches!(chars.peek(), Some(' ' | '\t')) {
                        chars.next();
                    }
                    if !matches!(chars.peek(), None | Some(',' | '\r' | '\n')) {
                        return Err(format!("line {line}: text after a closing quote"));
                    }
                }
                Some(',') => {
                    fields.push(finish(std::mem::take(&mut field), quoted));
                    quoted = false;
                }
                Some('\r') if chars.peek() == Some(&'\n') => {}
                Some('\n') => {
                    line += 1;
                    fields.push(finish(field, quoted));
                    break;
                }
                Some(c) => field.push(c),
            }
        }
        if !(fields.len() == 1 && fields[0].is_empty()) {
            records.push((start, fields));
        }
    }
    Ok(records)
}

fn finish(field: String, quoted: bool) -> String {
    if quoted {
        field
    } else {
        field.trim_matches([' ', '\t', '\r']).to_string()
    }
}

/// The manifest's rows; `required` are the columns a CSV header must name.
fn read_manifest(path: &str, required: &[&str]) -> Result<Vec<Row>, Fail> {
    let text = std::fs::read(path).map_err(|e| Fail {
        code: INPUT,
        msg: format!("cannot read the manifest {path}: {e}"),
    })?;
    let text = String::from_utf8(text).map_err(|_| Fail {
        code: INPUT,
        msg: format!("{path}: the manifest is not UTF-8 text"),
    })?;
    let ext = Path::new(path)
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "csv" => {
            let records = csv_records(&text).map_err(|e| Fail {
                code: INPUT,
                msg: format!("{path}: {e}"),
            })?;
            let Some(((_, header), data)) = records.split_first() else {
                return Err(Fail {
                    code: USAGE,
                    msg: format!(
                        "{path}: empty manifest (a header line is needed: {})",
                        required.join(",")
                    ),
                });
            };
            let header: Vec<String> = header.iter().map(|h| h.to_ascii_lowercase()).collect();
            for col in required {
                if !header.iter().any(|h| h == col) {
                    return Err(Fail {
                        code: USAGE,
                        msg: format!(
                            "{path}: the header has no column '{col}' (it needs {})",
                            required.join(",")
                        ),
                    });
                }
            }
            Ok(data
                .iter()
                .map(|(line, values)| {
                    let problem = (values.len() != header.len()).then(|| {
                        format!(
                            "{} fields where the header has {}",
                            values.len(),
                            header.len()
                        )
                    });
                    Row {
                        line: *line,
                        fields: header.iter().cloned().zip(values.iter().cloned()).collect(),
                        problem,
                    }
                })
                .collect())
        }
        "jsonl" => Ok(text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                let mut row = Row {
                    line: i + 1,
                    fields: HashMap::new(),
                    problem: None,
                };
                match parse_json(l.trim_start_matches('\u{feff}')) {
                    Ok(Json::Obj(fields)) => {
                        for (k, v) in fields {
                            let v = match v {
                                Json::Str(s) => s,
                                Json::Num(n) => n,
                                Json::Null => continue,
                                _ => {
                                    row.problem = Some(format!("field '{k}' is not a string"));
                                    continue;
                                }
                            };
                            row.fields.insert(k.to_ascii_lowercase(), v);
                        }
                    }
                    Ok(_) => row.problem = Some("not a JSON object".into()),
                    Err(e) => row.problem = Some(format!("invalid JSON: {e}")),
                }
                row
            })
            .collect()),
        _ => Err(Fail {
            code: USAGE,
            msg: format!("{path}: a manifest is .csv (with a header) or .jsonl (JSON lines)"),
        }),
    }
}

/// `p` relative to `base` (the manifest's directory) unless absolute, made absolute
/// lexically (for telling rows that name the same file).
fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    let joined = if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    };
    let abs = std::path::absolute(&joined).unwrap_or(joined);
    let mut out = PathBuf::new();
    for c in abs.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// Digests and the earlier report.

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn sha256(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// The SHA-256 of a row's inputs: the mode, the tool's version, the input file's bytes and
/// each of `parts` (keys, payload, output path), each length-prefixed.
fn digest(mode: &str, input: &[u8], parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    let mut put = |b: &[u8]| {
        h.update((b.len() as u64).to_le_bytes());
        h.update(b);
    };
    put(b"spectralmark batch 1");
    put(mode.as_bytes());
    put(env!("CARGO_PKG_VERSION").as_bytes());
    put(input);
    for p in parts {
        put(p);
    }
    hex(&h.finalize())
}

/// The rows done in an earlier report ("ok" or "skipped"), by digest (the last wins). Lines
/// that are not such objects (a line cut by a kill) are passed over.
fn earlier_report(path: &str) -> HashMap<String, Json> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return HashMap::new();
    };
    let mut done = HashMap::new();
    for line in text.lines() {
        let Ok(v) = parse_json(line) else { continue };
        let status = v.get("status").and_then(Json::as_str);
        if !matches!(status, Some("ok" | "skipped")) {
            continue;
        }
        if let Some(d) = v.get("digest").and_then(Json::as_str) {
            done.insert(d.to_string(), v.clone());
        }
    }
    done
}

// ---------------------------------------------------------------------------------------
// Rows.

/// What became of a row.
enum Outcome {
    /// Results (after row, line, input, output, status).
    Ok(Vec<(String, Json)>),
    /// Done in an earlier run: its recorded results.
    Skipped(Vec<(String, Json)>),
    Error(u8, String),
    /// Not done: Ctrl-C.
    Interrupted,
    /// Done, but (detect) no mark of the key(s): exit 5 if nothing failed.
    NotFound(Vec<(String, Json)>),
}

/// The report line of row `index`.
fn report_line(index: usize, row: &Row, embed: bool, outcome: &Outcome) -> Option<String> {
    let mut fields = vec![
        ("row".to_string(), Json::num(index)),
        ("line".to_string(), Json::num(row.line)),
        ("input".to_string(), Json::str(row.shown("input"))),
    ];
    if embed {
        fields.push(("output".into(), Json::str(row.shown("output"))));
    }
    let (status, rest) = match outcome {
        Outcome::Ok(r) | Outcome::NotFound(r) => ("ok", r.clone()),
        Outcome::Skipped(r) => ("skipped", r.clone()),
        Outcome::Error(code, msg) => (
            "error",
            vec![
                ("code".to_string(), Json::num(*code)),
                ("error".to_string(), Json::str(msg.clone())),
            ],
        ),
        Outcome::Interrupted => return None,
    };
    fields.push(("status".into(), Json::str(status)));
    fields.extend(rest);
    Some(Json::Obj(fields).to_line())
}

/// The recorded results of an earlier report line: everything after its status.
fn recorded(v: &Json) -> Vec<(String, Json)> {
    match v {
        Json::Obj(fields) => fields
            .iter()
            .filter(|(k, _)| !matches!(k.as_str(), "row" | "line" | "input" | "output" | "status"))
            .cloned()
            .collect(),
        _ => Vec::new(),
    }
}

/// What every row's task shares.
struct Ctx<'a> {
    base: PathBuf,
    earlier: HashMap<String, Json>,
    /// `--keys`: the keys to try on every file (detect).
    keys: Option<Vec<String>>,
    /// Rows refused before any work (the same output as an earlier row, ...).
    refused: HashMap<usize, String>,
    journal: Option<Mutex<std::fs::File>>,
    quiet: bool,
    rows: &'a [Row],
    embed: bool,
}

fn interrupted() -> bool {
    SIGINT_SEEN.load(Ordering::SeqCst)
}

fn read_input(path: &Path, shown: &str) -> Result<Vec<u8>, Outcome> {
    std::fs::read(path).map_err(|e| Outcome::Error(INPUT, format!("cannot read {shown}: {e}")))
}

fn parse_mesh(bytes: &[u8], shown: &str) -> Result<formats::MeshFile, Outcome> {
    let kind = formats::Kind::of(shown).map_err(|e| Outcome::Error(INPUT, e))?;
    formats::parse(kind, bytes).map_err(|e| Outcome::Error(INPUT, format!("{shown}: {e}")))
}

fn lib_error(shown: &str, e: spectralmark::Error) -> Outcome {
    if matches!(e, spectralmark::Error::Cancelled) {
        return Outcome::Interrupted;
    }
    let f = super::lib(shown)(e);
    Outcome::Error(f.code, f.msg)
}

fn embed_row(row: &Row, ctx: &Ctx) -> Result<Vec<(String, Json)>, Outcome> {
    let (input, output) = (row.field("input"), row.field("output"));
    let (Some(input), Some(output)) = (input, output) else {
        return Err(Outcome::Error(
            USAGE,
            "the row needs an input and an output".into(),
        ));
    };
    let key = row
        .field("key")
        .ok_or_else(|| Outcome::Error(USAGE, "the row has no key".into()))?;
    let payload = row
        .field("payload")
        .ok_or_else(|| Outcome::Error(USAGE, "the row has no payload".into()))?;
    let bits = hex_to_bits(payload).map_err(|e| Outcome::Error(USAGE, format!("payload: {e}")))?;
    // Batch detection reads with the key alone, which finds payloads of up to 64 bits (the
    // defaults' carrier counts): a longer one would embed and never be found again.
    let longest = spectralmark::MAX_KEY_ONLY_PAYLOAD_BITS;
    if bits.len() > longest {
        return Err(Outcome::Error(
            USAGE,
            format!(
                "payload: {} bits, but batch mode carries at most {longest} (16 hex digits), which batch detection finds with the key alone",
                bits.len()
            ),
        ));
    }
    let out_kind = formats::Kind::of(output).map_err(|e| Outcome::Error(USAGE, e))?;
    let (in_path, out_path) = (resolve(&ctx.base, input), resolve(&ctx.base, output));
    let bytes = read_input(&in_path, input)?;
    let hex_payload = bits_to_hex(&bits);
    let d = digest(
        "embed",
        &bytes,
        &[
            key.as_bytes(),
            hex_payload.as_bytes(),
            out_path.as_os_str().as_encoded_bytes(),
        ],
    );
    if let Some(prev) = ctx.earlier.get(&d) {
        let want = prev.get("output_digest").and_then(Json::as_str);
        let have = std::fs::read(&out_path).ok().map(|b| sha256(&b));
        if want.is_some() && want == have.as_deref() {
            return Err(Outcome::Skipped(recorded(prev)));
        }
    }
    let file = parse_mesh(&bytes, input)?;
    drop(bytes);
    if out_kind == file.kind {
        file.rewritable()
            .map_err(|e| Outcome::Error(INPUT, format!("{input}: {e}")))?;
    }
    let mesh = Mesh::new(&file.positions, &file.triangles).map_err(|e| lib_error(input, e))?;
    let cb = |_: &spectralmark::Progress| !interrupted();
    let ctl = spectralmark::Control::new(&cb);
    let chosen = spectralmark::embed_recommended(&mesh, key.as_bytes(), &bits, &ctl)
        .map_err(|e| lib_error(input, e))?;
    let positions = &chosen.embedding.positions;
    // A quantised glTF re-encodes the moved positions: the mark is read back from what the
    // output will hold before it is written (as `embed` does).
    if out_kind == file.kind {
        if let Some(words) = file.reencoding() {
            let (held, _) = file
                .as_written(positions)
                .map_err(|e| Outcome::Error(OTHER, e))?;
            let m2 = Mesh::new(&held, &file.triangles).map_err(|e| lib_error(input, e))?;
            let d = spectralmark::detect(&m2, key.as_bytes(), &chosen.params)
                .map_err(|e| lib_error(input, e))?;
            if d.payload() != &bits[..] || d.verdict != Verdict::Found {
                return Err(Outcome::Error(
                    CAPACITY,
                    format!(
                        "{input}: the mark does not survive the file's own re-encoding ({words}); nothing written"
                    ),
                ));
            }
        }
    }
    let out = if out_kind == file.kind {
        file.rewrite(positions)
            .map_err(|e| Outcome::Error(OTHER, e))?
    } else {
        formats::plain(out_kind, positions, &file.triangles)
    };
    if interrupted() {
        return Err(Outcome::Interrupted);
    }
    // An asset library's output tree is made as needed.
    if let Some(dir) = out_path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| Outcome::Error(OTHER, format!("cannot write {output}: {e}")))?;
    }
    formats::atomic_write_bytes(&out_path, &out)
        .map_err(|e| Outcome::Error(OTHER, format!("cannot write {output}: {e}")))?;
    let p = chosen.params;
    Ok(vec![
        ("method".into(), Json::str(p.method.method().name())),
        ("carriers".into(), Json::num(p.bits)),
        ("payload_bits".into(), Json::num(bits.len())),
        ("check_bits".into(), Json::num(p.check_bits)),
        ("payload".into(), Json::str(hex_payload)),
        ("digest".into(), Json::str(d)),
        ("output_digest".into(), Json::str(sha256(&out))),
    ])
}

/// `Ok` with `found`: whether any key's mark is there.
fn detect_row(row: &Row, ctx: &Ctx) -> Result<(bool, Vec<(String, Json)>), Outcome> {
    let Some(input) = row.field("input") else {
        return Err(Outcome::Error(USAGE, "the row has no input".into()));
    };
    // The keys to try: the row's, then those of --keys (each once).
    let mut keys: Vec<&str> = Vec::new();
    if let Some(k) = row.field("key") {
        keys.push(k);
    }
    for k in ctx.keys.iter().flatten() {
        if !keys.contains(&k.as_str()) {
            keys.push(k);
        }
    }
    if keys.is_empty() {
        return Err(Outcome::Error(
            USAGE,
            "the row has no key (give one, or --keys FILE)".into(),
        ));
    }
    let in_path = resolve(&ctx.base, input);
    let bytes = read_input(&in_path, input)?;
    let parts: Vec<&[u8]> = keys.iter().map(|k| k.as_bytes()).collect();
    let d = digest(
        if ctx.keys.is_some() {
            "detect --keys"
        } else {
            "detect"
        },
        &bytes,
        &parts,
    );
    if let Some(prev) = ctx.earlier.get(&d) {
        return Err(Outcome::Skipped(recorded(prev)));
    }
    let file = parse_mesh(&bytes, input)?;
    drop(bytes);
    let mesh = Mesh::new(&file.positions, &file.triangles).map_err(|e| lib_error(input, e))?;
    let results = if keys.len() == 1 {
        let cb = |_: &spectralmark::Progress| !interrupted();
        let ctl = spectralmark::Control::new(&cb);
        vec![
            spectralmark::detect_any(&mesh, keys[0].as_bytes(), &ctl)
                .map_err(|e| lib_error(input, e))?,
        ]
    } else {
        spectralmark::detect_any_many(&mesh, &parts).map_err(|e| lib_error(input, e))?
    };
    if interrupted() {
        return Err(Outcome::Interrupted);
    }
    let found: Vec<(&str, &spectralmark::KeyOnly)> = keys
        .iter()
        .zip(&results)
        .filter(|(_, ko)| ko.detection.verdict == Verdict::Found)
        .map(|(k, ko)| (*k, ko))
        .collect();
    // Every key read is one more chance that some key passes on a file without its mark: with
    // several keys, p_false is the family's, the union bound over all of them (each key's
    // own, the same plan on the same mesh, times the keys), and `p_false_per_key` the one
    // key's.
    let n_keys = keys.len() as f64;
    let describe = |ko: &spectralmark::KeyOnly| {
        let mut v = vec![
            (
                "method".to_string(),
                Json::str(ko.params.method.method().name()),
            ),
            (
                "payload".to_string(),
                Json::str(bits_to_hex(ko.detection.payload())),
            ),
            (
                "p_false".to_string(),
                Json::num((ko.detection.p_false * n_keys).min(1.0)),
            ),
        ];
        if keys.len() > 1 {
            v.push((
                "p_false_per_key".to_string(),
                Json::num(ko.detection.p_false),
            ));
        }
        v
    };
    let mut fields = vec![(
        "verdict".to_string(),
        Json::str(if found.is_empty() {
            "not found"
        } else {
            "found"
        }),
    )];
    match found.first() {
        Some((_, ko)) => fields.extend(describe(ko)),
        None => fields.extend([
            ("method".to_string(), Json::Null),
            ("payload".to_string(), Json::Null),
            (
                "p_false".to_string(),
                Json::num(results[0].detection.p_false),
            ),
        ]),
    }
    fields.push(("readings".into(), Json::num(results[0].readings)));
    if ctx.keys.is_some() {
        fields.push((
            "keys_found".into(),
            Json::Arr(found.iter().map(|(k, _)| Json::str(*k)).collect()),
        ));
        fields.push((
            "matches".into(),
            Json::Arr(
                found
                    .iter()
                    .map(|(k, ko)| {
                        let mut m = vec![("key".to_string(), Json::str(*k))];
                        m.extend(describe(ko));
                        Json::Obj(m)
                    })
                    .collect(),
            ),
        ));
    }
    fields.push(("digest".into(), Json::str(d)));
    Ok((!found.is_empty(), fields))
}

fn run_row(index: usize, ctx: &Ctx) -> Outcome {
    let row = &ctx.rows[index];
    if interrupted() {
        return Outcome::Interrupted;
    }
    if let Some(p) = &row.problem {
        return Outcome::Error(USAGE, p.clone());
    }
    if let Some(why) = ctx.refused.get(&index) {
        return Outcome::Error(USAGE, why.clone());
    }
    // A panic in one file's work is that row's error, not the batch's end.
    let work = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if ctx.embed {
            match embed_row(row, ctx) {
                Ok(r) => Outcome::Ok(r),
                Err(o) => o,
            }
        } else {
            match detect_row(row, ctx) {
                Ok((true, r)) => Outcome::Ok(r),
                Ok((false, r)) => Outcome::NotFound(r),
                Err(o) => o,
            }
        }
    }));
    let outcome = work.unwrap_or_else(|_| Outcome::Error(OTHER, "internal error (panic)".into()));
    if let Some(line) = report_line(index, row, ctx.embed, &outcome) {
        if let Some(j) = &ctx.journal {
            let mut f = j.lock().unwrap_or_else(|e| e.into_inner());
            // One write per line, flushed at once: a kill cuts at most this line.
            let _ = f.write_all(format!("{line}\n").as_bytes());
        }
        if !ctx.quiet {
            let what = match &outcome {
                Outcome::Ok(_) => "ok".to_string(),
                Outcome::NotFound(_) => "ok (no mark found)".to_string(),
                Outcome::Skipped(_) => "skipped (done earlier)".to_string(),
                Outcome::Error(_, m) => format!("error: {m}"),
                Outcome::Interrupted => unreachable!(),
            };
            eprintln!("row {index} ({}): {what}", row.shown("input"));
        }
    }
    outcome
}

/// Refuses rows whose output is another row's input or output (their result would depend on
/// the order the tasks run in) or their own input (a re-run could not tell the row done).
fn refusals(rows: &[Row], base: &Path) -> HashMap<usize, String> {
    let mut refused = HashMap::new();
    let inputs: HashMap<PathBuf, usize> = rows
        .iter()
        .enumerate()
        .rev()
        .filter_map(|(i, r)| r.field("input").map(|p| (resolve(base, p), i)))
        .collect();
    let mut outputs: HashMap<PathBuf, usize> = HashMap::new();
    for (i, r) in rows.iter().enumerate() {
        let Some(out) = r.field("output") else {
            continue;
        };
        let out = resolve(base, out);
        if let Some(&j) = outputs.get(&out) {
            refused.insert(i, format!("row {j} writes the same output"));
        } else if let Some(&j) = inputs.get(&out) {
            refused.insert(
                i,
                if j == i {
                    "the output is the input: batch mode writes a new file (so that a re-run can tell the row done)".to_string()
                } else {
                    format!("the output is the input of row {j}")
                },
            );
        }
        outputs.entry(out).or_insert(i);
    }
    refused
}

fn read_keys(path: &str) -> Result<Vec<String>, Fail> {
    let text = std::fs::read_to_string(path).map_err(|e| Fail {
        code: INPUT,
        msg: format!("cannot read the keys file {path}: {e}"),
    })?;
    let mut keys: Vec<String> = Vec::new();
    for l in text.lines() {
        let k = l.strip_suffix('\r').unwrap_or(l);
        if !k.trim().is_empty() && !keys.iter().any(|x| x == k) {
            keys.push(k.to_string());
        }
    }
    if keys.is_empty() {
        return Err(Fail {
            code: USAGE,
            msg: format!("{path}: no keys (one key per line)"),
        });
    }
    Ok(keys)
}

/// `embed --batch` (`keys` is None) or `detect --batch`.
pub(crate) fn run(
    embed: bool,
    manifest: &str,
    report: Option<&str>,
    keys: Option<&str>,
    quiet: bool,
) -> Result<(), Fail> {
    let required: &[&str] = match (embed, keys) {
        (true, _) => &["input", "output", "key", "payload"],
        (false, None) => &["input", "key"],
        (false, Some(_)) => &["input"],
    };
    let keys = keys.map(read_keys).transpose()?;
    let rows = read_manifest(manifest, required)?;
    let base = Path::new(manifest)
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let earlier = report.map(earlier_report).unwrap_or_default();
    let journal = match report {
        None => None,
        Some(path) => {
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .map_err(|e| Fail {
                    code: OTHER,
                    msg: format!("cannot write the report {path}: {e}"),
                })?;
            // A line cut by a killed run ends here, so that the next one starts afresh.
            if let Ok(text) = std::fs::read(path) {
                if text.last().is_some_and(|&b| b != b'\n') {
                    let _ = f.write_all(b"\n");
                }
            }
            Some(Mutex::new(f))
        }
    };
    super::catch_sigint();
    let started = std::time::Instant::now();
    let ctx = Ctx {
        refused: if embed {
            refusals(&rows, &base)
        } else {
            HashMap::new()
        },
        base,
        earlier,
        keys,
        journal,
        quiet,
        rows: &rows,
        embed,
    };
    // A file per task; the outcomes come back in manifest order.
    let outcomes: Vec<Outcome> = (0..rows.len())
        .into_par_iter()
        .with_max_len(1)
        .map(|i| run_row(i, &ctx))
        .collect();
    drop(ctx.journal);
    let lines: Vec<String> = outcomes
        .iter()
        .enumerate()
        .filter_map(|(i, o)| report_line(i, &rows[i], embed, o))
        .collect();
    let was_interrupted = outcomes.iter().any(|o| matches!(o, Outcome::Interrupted));
    let count = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
    let (ok, skipped, failed) = (
        count(|o| matches!(o, Outcome::Ok(_) | Outcome::NotFound(_))),
        count(|o| matches!(o, Outcome::Skipped(_))),
        count(|o| matches!(o, Outcome::Error(..))),
    );
    match report {
        // Interrupted: the journal keeps every row done, this run's and the earlier ones'.
        Some(_) if was_interrupted => {}
        Some(path) => {
            let mut text = lines.join("\n");
            if !text.is_empty() {
                text.push('\n');
            }
            formats::atomic_write_bytes(path, text.as_bytes()).map_err(|e| Fail {
                code: OTHER,
                msg: format!("cannot write the report {path}: {e}"),
            })?;
        }
        None => {
            let mut out = std::io::stdout().lock();
            for l in &lines {
                let _ = writeln!(out, "{l}");
            }
        }
    }
    if !quiet {
        // The rate goes to the terminal only: the report is the same for every run.
        let seconds = started.elapsed().as_secs_f64().max(1e-9);
        let threads = rayon::current_num_threads();
        let rate = (ok + failed) as f64 / seconds;
        eprintln!(
            "batch: {} rows: {ok} done, {skipped} skipped (done earlier), {failed} failed; {:.1} s, {rate:.2} files/s on {threads} thread{}, {:.2} files/s per thread",
            rows.len(),
            seconds,
            if threads == 1 { "" } else { "s" },
            rate / threads as f64
        );
    }
    if was_interrupted {
        return Err(Fail {
            code: INTERRUPTED,
            msg: "interrupted: the rows done so far are in the report; run again with the same --report to go on".into(),
        });
    }
    if let Some((i, code, msg)) = outcomes.iter().enumerate().find_map(|(i, o)| match o {
        Outcome::Error(c, m) => Some((i, *c, m)),
        _ => None,
    }) {
        return Err(Fail {
            code,
            msg: format!(
                "{failed} of {} rows failed; the first, row {i}: {msg}",
                rows.len()
            ),
        });
    }
    let not_found = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::NotFound(_)))
        .count()
        + outcomes
            .iter()
            .filter(|o| match o {
                Outcome::Skipped(r) => r
                    .iter()
                    .any(|(k, v)| k == "verdict" && v.as_str() == Some("not found")),
                _ => false,
            })
            .count();
    if !embed && not_found > 0 {
        return Err(Fail {
            code: NOT_FOUND,
            msg: format!(
                "{not_found} of {} files carry no mark of their key(s)",
                rows.len()
            ),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_and_lines() {
        let r = csv_records("a, b ,\"c,\"\"d\"\"\"\r\n\n\"x\ny\",2,3\n").unwrap();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0], (1, vec!["a".into(), "b".into(), "c,\"d\"".into()]));
        assert_eq!(r[1], (3, vec!["x\ny".into(), "2".into(), "3".into()]));
    }

    #[test]
    fn json_round_trip() {
        let text = r#"{"a":"x\"\\\n\u00e9\ud83d\ude00","b":[1,-2.5e3,true,null],"c":{}}"#;
        let v = parse_json(text).unwrap();
        assert_eq!(v.get("a").unwrap().as_str(), Some("x\"\\\né😀"));
        assert_eq!(parse_json(&v.to_line()).unwrap(), v);
        assert!(parse_json("{\"a\":1").is_err());
        assert!(parse_json("[1,]").is_err());
    }
}
