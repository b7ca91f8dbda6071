//! The binary's modules import one another in one direction only: no module reaches, through
//! its imports, a module that imports it. A cycle is what makes a module impossible to change
//! (or to move into the library) without touching the others, so this test fails on any.
//!
//! An edge A → B is any path from A's file that names module B: a `use` declaration
//! (`use crate::b::X`, `use super::b`, `use b::X` for a child), or a path written in code
//! (`crate::b::f()`, `super::b::f()`, `b::f()` for a child module b). Declaring a child
//! (`mod b;`) is not an edge. Inline modules (`mod tests { use super::*; }`) belong to their file,
//! so their imports count for it and `super` inside them is the file's own module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module by its path from the crate root (`[]` is main.rs, `["report", "html"]` is
/// `report/html.rs`).
type Module = Vec<String>;

/// The module tree of a crate's `src/` folder: module path → source text.
fn read_crate(src: &Path) -> BTreeMap<Module, String> {
    fn walk(dir: &Path, prefix: &[String], out: &mut BTreeMap<Module, String>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .expect("read src folder")
            .map(|e| e.expect("entry").path())
            .collect();
        entries.sort();
        for path in entries {
            let name = path
                .file_stem()
                .expect("file name")
                .to_string_lossy()
                .into_owned();
            if path.is_dir() {
                let mut p = prefix.to_vec();
                p.push(
                    path.file_name()
                        .expect("name")
                        .to_string_lossy()
                        .into_owned(),
                );
                walk(&path, &p, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let mut module = prefix.to_vec();
                if name != "mod" && !(prefix.is_empty() && name == "main") {
                    module.push(name);
                }
                let text = std::fs::read_to_string(&path).expect("read source");
                out.insert(module, text);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, &[], &mut out);
    out
}

/// A token of Rust source with comments, strings and character literals removed.
#[derive(Debug, Clone, PartialEq)]
enum Token {
    Ident(String),
    PathSep,
    Open,
    Close,
    Semicolon,
    Comma,
    Other,
}

fn tokenize(source: &str) -> Vec<Token> {
    let chars: Vec<char> = source.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('#') || next == Some('"')) && is_raw_string(&chars, i) {
            let hashes = chars[i + 1..].iter().take_while(|&&h| h == '#').count();
            i += 2 + hashes;
            while i < chars.len() {
                if chars[i] == '"' && chars[i + 1..].iter().take(hashes).all(|&h| h == '#') {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
            tokens.push(Token::Other);
        } else if c == '"' {
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            tokens.push(Token::Other);
        } else if c == '\'' {
            // A character literal ('a', '\n', '\u{1F600}') or a lifetime ('a).
            if next == Some('\\') {
                i += 2;
                while i < chars.len() && chars[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if chars.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                i += 1;
            }
            tokens.push(Token::Other);
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push(Token::Ident(chars[start..i].iter().collect()));
        } else if c == ':' && next == Some(':') {
            tokens.push(Token::PathSep);
            i += 2;
        } else {
            tokens.push(match c {
                '{' => Token::Open,
                '}' => Token::Close,
                ';' => Token::Semicolon,
                ',' => Token::Comma,
                c if c.is_whitespace() => {
                    i += 1;
                    continue;
                }
                _ => Token::Other,
            });
            i += 1;
        }
    }
    tokens
}

/// Whether `r` at `i` starts a raw string (`r"…"`, `r#"…"#`) rather than ending an identifier.
fn is_raw_string(chars: &[char], i: usize) -> bool {
    let prev_is_ident = i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_');
    let after_hashes = chars[i + 1..].iter().find(|&&h| h != '#');
    !prev_is_ident && after_hashes == Some(&'"')
}

/// The paths of one file: each a logical module (the file's module plus any inline modules)
/// and the path's segments as written.
fn paths(tokens: &[Token]) -> Vec<(Vec<String>, Vec<String>)> {
    let mut out = Vec::new();
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut i = 0;
    let ident = |k: usize| match tokens.get(k) {
        Some(Token::Ident(s)) => Some(s.as_str()),
        _ => None,
    };
    while i < tokens.len() {
        let here: Vec<String> = inline.iter().map(|(n, _)| n.clone()).collect();
        match &tokens[i] {
            Token::Open => depth += 1,
            Token::Close => {
                depth = depth.saturating_sub(1);
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
            }
            Token::Ident(word) if word == "mod" => {
                if let (Some(name), Some(Token::Open)) = (ident(i + 1), tokens.get(i + 2)) {
                    inline.push((name.to_string(), depth));
                    depth += 1;
                    i += 3;
                    continue;
                }
            }
            Token::Ident(word) if word == "use" => {
                let end = tokens[i..]
                    .iter()
                    .position(|t| *t == Token::Semicolon)
                    .map_or(tokens.len(), |p| i + p);
                let mut trees = Vec::new();
                use_tree(&tokens[i + 1..end], &[], &mut trees);
                out.extend(trees.into_iter().map(|p| (here.clone(), p)));
                i = end + 1;
                continue;
            }
            Token::Ident(first) if tokens.get(i + 1) == Some(&Token::PathSep) => {
                let preceded_by_sep = i > 0 && tokens[i - 1] == Token::PathSep;
                if !preceded_by_sep {
                    let mut segments = vec![first.clone()];
                    let mut k = i + 1;
                    while tokens.get(k) == Some(&Token::PathSep) {
                        match ident(k + 1) {
                            Some(s) => segments.push(s.to_string()),
                            None => break,
                        }
                        k += 2;
                    }
                    out.push((here.clone(), segments));
                    i = k;
                    continue;
                }
            }
            _ => {}
        }
        i += 1;
    }
    out
}

/// Expands a `use` tree (`a::{b, c::{d, e}}`) into its paths.
fn use_tree(tokens: &[Token], prefix: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = prefix.to_vec();
    let mut i = 0;
    while i < tokens.len() {
        match &tokens[i] {
            Token::Ident(s) if s == "as" => break,
            Token::Ident(s) => path.push(s.clone()),
            Token::PathSep | Token::Other => {}
            Token::Open => {
                // The group runs to its matching brace; its members are separated by top-level
                // commas.
                let mut depth = 0;
                let mut start = i + 1;
                for k in i..tokens.len() {
                    match tokens[k] {
                        Token::Open => depth += 1,
                        Token::Close => {
                            depth -= 1;
                            if depth == 0 {
                                use_tree(&tokens[start..k], &path, out);
                                return;
                            }
                        }
                        Token::Comma if depth == 1 => {
                            use_tree(&tokens[start..k], &path, out);
                            start = k + 1;
                        }
                        _ => {}
                    }
                }
                return;
            }
            Token::Close | Token::Semicolon | Token::Comma => break,
        }
        i += 1;
    }
    if !path.is_empty() {
        out.push(path);
    }
}

/// The module a path written in `file` (inside its inline modules `inline`) names, if it is one
/// of the crate's files: the longest module prefix of the resolved path.
fn resolve(
    modules: &BTreeSet<Module>,
    file: &Module,
    inline: &[String],
    path: &[String],
) -> Option<Module> {
    let mut logical: Vec<String> = file.iter().chain(inline).cloned().collect();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => {
            logical.clear();
            rest = &rest[1..];
        }
        Some("self") => rest = &rest[1..],
        Some("super") => {
            while rest.first().map(String::as_str) == Some("super") {
                logical.pop();
                rest = &rest[1..];
            }
        }
        Some(first) => {
            // A relative path names a child module, or else something outside (std, a crate,
            // a local type or variant).
            let mut child = file.clone();
            child.push(first.to_string());
            if inline.is_empty() && modules.contains(&child) {
                logical = file.clone();
            } else {
                return None;
            }
        }
        None => return None,
    }
    // Inline modules are not files: climb to the file that holds them.
    while !modules.contains(&logical) {
        logical.pop();
    }
    let mut target = logical;
    for segment in rest {
        let mut next = target.clone();
        next.push(segment.clone());
        if modules.contains(&next) {
            target = next;
        } else {
            break;
        }
    }
    Some(target)
}

/// The import graph: module → the modules it names.
fn graph(sources: &BTreeMap<Module, String>) -> BTreeMap<Module, BTreeSet<Module>> {
    let modules: BTreeSet<Module> = sources.keys().cloned().collect();
    let mut edges: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (file, text) in sources {
        let targets = edges.entry(file.clone()).or_default();
        for (inline, path) in paths(&tokenize(text)) {
            if let Some(target) = resolve(&modules, file, &inline, &path)
                && target != *file
            {
                targets.insert(target);
            }
        }
    }
    edges
}

/// One import cycle, as the modules along it, or `None`.
fn find_cycle(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Unseen,
        OnStack,
        Done,
    }
    fn visit(
        m: &Module,
        edges: &BTreeMap<Module, BTreeSet<Module>>,
        marks: &mut BTreeMap<Module, Mark>,
        stack: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        marks.insert(m.clone(), Mark::OnStack);
        stack.push(m.clone());
        for next in edges.get(m).into_iter().flatten() {
            match marks.get(next).copied().unwrap_or(Mark::Unseen) {
                Mark::OnStack => {
                    let start = stack.iter().position(|s| s == next).unwrap_or(0);
                    let mut cycle = stack[start..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                Mark::Unseen => {
                    if let Some(c) = visit(next, edges, marks, stack) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        stack.pop();
        marks.insert(m.clone(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for m in edges.keys() {
        if marks.get(m).copied().unwrap_or(Mark::Unseen) == Mark::Unseen
            && let Some(c) = visit(m, edges, &mut marks, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

fn show(m: &Module) -> String {
    if m.is_empty() {
        "main".into()
    } else {
        m.join("::")
    }
}

fn module(path: &str) -> Module {
    path.split("::")
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

fn crate_of(files: &[(&str, &str)]) -> BTreeMap<Module, String> {
    files
        .iter()
        .map(|(m, text)| (module(m), text.to_string()))
        .collect()
}

#[test]
fn the_binary_has_no_import_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let edges = graph(&read_crate(&src));
    // The reader sees the arrows it must: the run command reads the report it writes.
    assert!(
        edges[&module("commands::run")].contains(&module("report")),
        "the import reader missed commands::run → report: {:?}",
        edges[&module("commands::run")]
    );
    if let Some(cycle) = find_cycle(&edges) {
        let shown: Vec<String> = cycle.iter().map(show).collect();
        panic!("import cycle: {}", shown.join(" → "));
    }
}

#[test]
fn cycles_through_use_paths_children_and_parents_are_found() {
    // a ↔ b through a `use` and a path in code.
    let two = crate_of(&[
        ("", "mod a;\nmod b;\n"),
        ("a", "use crate::b::X;\npub fn g() {}\n"),
        ("b", "pub struct X;\npub fn f() { crate::a::g() }\n"),
    ]);
    assert_eq!(
        find_cycle(&graph(&two)).map(|c| c.len()),
        Some(3),
        "{:?}",
        graph(&two)
    );
    // A parent that calls its child, which imports from the parent.
    let family = crate_of(&[
        ("", "mod p;\n"),
        (
            "p",
            "mod c;\npub struct Shared;\npub fn run() { c::go() }\n",
        ),
        ("p::c", "use super::Shared;\npub fn go() {}\n"),
    ]);
    assert!(find_cycle(&graph(&family)).is_some());
    // Tests inside a file, comments and strings create no edges; grouped uses are expanded.
    let clean = crate_of(&[
        ("", "mod a;\nmod b;\nfn main() { a::f(); }\n"),
        (
            "a",
            "use crate::b::{self, Y};\n// crate::main::x\nconst S: &str = \"crate::main\";\n\
             pub fn f() { let c = 'x'; b::g(); }\n\
             #[cfg(test)]\nmod tests {\n    use super::*;\n    fn t() { f(); }\n}\n",
        ),
        (
            "b",
            "pub struct Y;\npub fn g<'a>(x: &'a str) -> &'a str { x }\n",
        ),
    ]);
    let edges = graph(&clean);
    assert_eq!(find_cycle(&edges), None, "{edges:?}");
    assert!(edges[&module("a")].contains(&module("b")), "{edges:?}");
    assert!(edges[&module("")].contains(&module("a")), "{edges:?}");
}
