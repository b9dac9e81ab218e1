//! The library's modules import each other without a cycle (issue 20): no module imports one
//! that imports it back, however many modules lie between.
//!
//! The graph is read from the sources under src/ (the binary in src/bin/ is another crate):
//! an edge A -> B for every path A names that leads into module B, whether in a `use` (with
//! its braces expanded), in code (`crate::mesh::check_size(..)`), through `super::` or
//! `self::`, or through one of A's own child modules (`cho::ChoParams` in methods/mod.rs).
//! A path ends in the longest module it names, so `crate::Mesh` (a re-export) is an edge to
//! the crate root, and the root's `pub use` edges then close a cycle: modules must import
//! from the defining module. Comments and string literals are skipped; inline modules
//! (`mod tests { .. }`) count as part of their file's module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path: segments below the crate root (empty for the root).
type ModPath = Vec<String>;

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// The source with comments and the contents of string and character literals blanked, so
/// that only code remains (lifetimes are kept).
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c[i] == 'r'
            && (next == Some('"') || (next == Some('#') && !is_ident(c.get(i.wrapping_sub(1)))))
            && !is_ident(c.get(i.wrapping_sub(1)))
        {
            // Raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{..}') or a lifetime ('a).
            if next == Some('\\') {
                let mut j = i + 2;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                i = j + 1;
                out.push_str("' '");
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
                out.push_str("' '");
            } else {
                out.push('\'');
                i += 1;
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn is_ident(c: Option<&char>) -> bool {
    c.is_some_and(|c| c.is_alphanumeric() || *c == '_')
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

fn tokens(code: &str) -> Vec<Tok> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphabetic() || c[i] == '_' {
            let start = i;
            while is_ident(c.get(i)) {
                i += 1;
            }
            out.push(Tok::Ident(c[start..i].iter().collect()));
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            out.push(Tok::Path);
            i += 2;
        } else if c[i].is_whitespace() || c[i].is_ascii_digit() {
            i += 1;
        } else {
            out.push(Tok::Punct(c[i]));
            i += 1;
        }
    }
    out
}

/// Expands one use tree starting at `toks[*i]` into full paths (segments as written).
fn use_tree(toks: &[Tok], i: &mut usize, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = prefix.to_vec();
    loop {
        match toks.get(*i) {
            Some(Tok::Ident(s)) if s == "as" => {
                *i += 2; // `as name`
                out.push(path);
                return;
            }
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                *i += 1;
            }
            Some(Tok::Path) => *i += 1,
            Some(Tok::Punct('{')) => {
                *i += 1;
                loop {
                    match toks.get(*i) {
                        Some(Tok::Punct('}')) => {
                            *i += 1;
                            return;
                        }
                        Some(Tok::Punct(',')) => *i += 1,
                        None => return,
                        _ => use_tree(toks, i, &path, out),
                    }
                }
            }
            Some(Tok::Punct('*')) => {
                *i += 1;
                out.push(path);
                return;
            }
            _ => {
                out.push(path);
                return;
            }
        }
    }
}

/// Every path the file's code names: (the inline module it is written in, relative to the
/// file's module; the path's segments).
fn paths(code: &str) -> Vec<(ModPath, Vec<String>)> {
    let toks = tokens(code);
    let mut out = Vec::new();
    // Inline modules: (name, brace depth inside it).
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    let here =
        |inline: &[(String, usize)]| -> ModPath { inline.iter().map(|m| m.0.clone()).collect() };
    while i < toks.len() {
        match &toks[i] {
            Tok::Punct('{') => depth += 1,
            Tok::Punct('}') => {
                if inline.last().is_some_and(|m| m.1 == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            Tok::Ident(s) if s == "mod" => {
                if let (Some(Tok::Ident(m)), Some(Tok::Punct('{'))) =
                    (toks.get(i + 1), toks.get(i + 2))
                {
                    inline.push((m.clone(), depth + 1));
                }
            }
            Tok::Ident(s) if s == "use" => {
                let mut j = i + 1;
                let mut found = Vec::new();
                use_tree(&toks, &mut j, &[], &mut found);
                let at = here(&inline);
                out.extend(found.into_iter().map(|p| (at.clone(), p)));
                i = j;
                continue;
            }
            Tok::Ident(s) if toks.get(i + 1) == Some(&Tok::Path) => {
                let starts = i == 0 || toks[i - 1] != Tok::Path;
                if starts {
                    let mut p = vec![s.clone()];
                    let mut j = i + 1;
                    while toks.get(j) == Some(&Tok::Path) {
                        match toks.get(j + 1) {
                            Some(Tok::Ident(n)) => p.push(n.clone()),
                            _ => break,
                        }
                        j += 2;
                    }
                    out.push((here(&inline), p));
                    i = j;
                    continue;
                }
            }
            _ => {}
        }
        i += 1;
    }
    out
}

/// The module a path leads into, written in module `from` (the file's) inside its inline
/// modules `inline`, where `children` are the file module's child modules; None when the path
/// leaves the crate.
fn resolve(
    modules: &BTreeSet<ModPath>,
    from: &ModPath,
    inline: &ModPath,
    children: &BTreeSet<String>,
    path: &[String],
) -> Option<ModPath> {
    let (mut at, mut rest): (ModPath, &[String]) = match path.first().map(String::as_str) {
        Some("crate") => (Vec::new(), &path[1..]),
        Some("super") | Some("self") => (from.iter().chain(inline).cloned().collect(), path),
        // A child module of the file's module (in scope in its inline modules too, as their
        // `use super::*` makes it).
        Some(c) if children.contains(c) => (from.clone(), path),
        _ => return None,
    };
    while let Some(s) = rest.first().map(String::as_str) {
        match s {
            "super" => {
                at.pop();
            }
            "self" => {}
            _ => break,
        }
        rest = &rest[1..];
    }
    // The longest prefix that is a module: items, re-exports and inline modules fold into
    // the module whose file defines them.
    let mut probe: ModPath = at.into_iter().chain(rest.iter().cloned()).collect();
    while !modules.contains(&probe) && !probe.is_empty() {
        probe.pop();
    }
    Some(probe)
}

fn module_of(src: &Path, file: &Path) -> Option<ModPath> {
    let rel = file.strip_prefix(src).ok()?;
    let mut parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    if parts.first().is_some_and(|p| p == "bin") {
        return None;
    }
    let last = parts.pop()?;
    match last.as_str() {
        "lib.rs" if parts.is_empty() => {}
        "mod.rs" => {}
        f => parts.push(f.strip_suffix(".rs")?.to_string()),
    }
    Some(parts)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The graph of `sources` (module -> its code).
fn graph(sources: &BTreeMap<ModPath, String>) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let modules: BTreeSet<ModPath> = sources.keys().cloned().collect();
    let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for (m, code) in sources {
        let children: BTreeSet<String> = modules
            .iter()
            .filter(|c| c.len() == m.len() + 1 && c.starts_with(m))
            .map(|c| c.last().unwrap().clone())
            .collect();
        let to = edges.entry(m.clone()).or_default();
        for (inline, p) in paths(code) {
            if let Some(t) = resolve(&modules, m, &inline, &children, &p) {
                if &t != m {
                    to.insert(t);
                }
            }
        }
    }
    edges
}

/// A cycle of the graph, if any, as the modules along it.
fn cycle(edges: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Option<Vec<ModPath>> {
    fn visit(
        m: &ModPath,
        edges: &BTreeMap<ModPath, BTreeSet<ModPath>>,
        state: &mut BTreeMap<ModPath, u8>,
        stack: &mut Vec<ModPath>,
    ) -> Option<Vec<ModPath>> {
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for t in edges.get(m).into_iter().flatten() {
            match state.get(t).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|s| s == t).unwrap();
                    let mut c = stack[from..].to_vec();
                    c.push(t.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(t, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in edges.keys() {
        if state.get(m).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

fn modp(s: &str) -> ModPath {
    if s == "crate" {
        Vec::new()
    } else {
        s.split("::").map(String::from).collect()
    }
}

#[test]
fn the_library_modules_import_each_other_without_a_cycle() {
    // MODULE_GRAPH_SRC: another tree to check (e.g. an old checkout's src/).
    let src = std::env::var_os("MODULE_GRAPH_SRC")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut sources = BTreeMap::new();
    for f in files {
        if let Some(m) = module_of(&src, &f) {
            sources.insert(m, code_only(&std::fs::read_to_string(&f).unwrap()));
        }
    }
    let edges = graph(&sources);
    let count: usize = edges.values().map(BTreeSet::len).sum();
    for (m, to) in &edges {
        let to: Vec<String> = to.iter().map(|t| name(t)).collect();
        println!("{} -> {}", name(m), to.join(", "));
    }
    println!("{} modules, {count} edges", edges.len());
    if let Some(c) = cycle(&edges) {
        let c: Vec<String> = c.iter().map(|m| name(m)).collect();
        panic!("import cycle: {}", c.join(" -> "));
    }
    // The parser sees the imports it must (a silent parser would find no cycle either).
    for (a, b) in [
        ("crate", "methods"),
        ("methods", "methods::cho"),
        ("methods::spectral", "methods::patches"),
        ("methods::patches", "methods::interface"),
        ("methods::cho", "report"),
        ("report", "verdict"),
        ("watermark", "params"),
        ("params", "methods"),
        ("error", "limits"),
        ("ffi::detect", "crate"),
    ] {
        assert!(
            edges[&modp(a)].contains(&modp(b)),
            "expected an edge {a} -> {b}"
        );
    }
    assert!(count > 60, "only {count} edges found");
}

#[test]
fn the_checker_finds_a_cycle_through_uses_super_and_child_modules() {
    // a/mod.rs names its child a::b by a bare path; a::b imports a back through `super`;
    // c imports a through braces; a test module's `super` stays inside its file.
    let mut sources = BTreeMap::new();
    let mut put = |m: &str, code: &str| sources.insert(modp(m), code_only(code));
    put("crate", "pub mod a; mod c; pub use a::X;");
    put("a", "pub mod b; pub struct X(b::Y);");
    put(
        "a::b",
        "use super::X; // crate::c::Z\nfn f() { let s = \"crate::c\"; } #[cfg(test)] mod tests { use super::*; }",
    );
    put("c", "use crate::{a::{self, X as Y}, Other};");
    let edges = graph(&sources);
    assert_eq!(
        edges[&modp("a::b")],
        [modp("a")].into_iter().collect(),
        "the comment, the string and the test module's super add nothing"
    );
    assert_eq!(
        edges[&modp("c")],
        [modp("a"), modp("crate")].into_iter().collect()
    );
    let c = cycle(&edges).expect("a -> a::b -> a");
    assert!(c.contains(&modp("a")) && c.contains(&modp("a::b")), "{c:?}");
    // Without the bare path back, no cycle remains.
    let mut sources2 = sources.clone();
    sources2.insert(modp("a::b"), code_only("pub struct Y;"));
    assert_eq!(cycle(&graph(&sources2)), None);
}
