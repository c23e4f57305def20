//! The architecture's invariants, as tests (rust-analyzer's "tidy" style):
//! - the top-level modules import one another without a cycle, and the
//!   files inside a module directory do not either;
//! - DEVELOPERS.md shows the module graph as it is (`UIO_FDI_WRITE_GRAPH=1
//!   cargo test --test tidy` writes it there);
//! - only `qp` uses clarabel, only `report` plotters, only the URDF loader
//!   (`model/urdf.rs`) urdf_rs, only the bag storage (`bag/storage.rs`)
//!   rusqlite, and it and the alarm writer (`bag/alarms.rs`) mcap;
//! - the detector's runtime (`observer`, `detection`) never imports the
//!   design layer or the solvers (`design`, `qp`, `ga`), and `observer`
//!   reaches none of them through other modules either;
//! - no library message names a command-line flag: `--flag` text lives in
//!   `cli` (and in the report's prose, which names the commands that
//!   reproduce it).
//!
//! A module's dependencies are the `crate::` paths in its code, grouped
//! imports (`use crate::{a::X, b}`) read item by item, items re-exported at
//! the root (`crate::Error`) resolved to the module they come from; comments
//! and a file's `#[cfg(test)]` tail are left out (a doc link or a unit test's
//! fixture is not a dependency).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Graph = BTreeMap<String, BTreeSet<String>>;

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`, recursively, sorted.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// `code` without comments and without its `#[cfg(test)]` test module.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod ") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            // `//` inside a string ("http://") is rare in this crate; a URL
            // in a string would only hide the rest of its line.
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident(s: &str) -> String {
    s.chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect()
}

/// The paths after each `prefix` (`crate::`, `super::`) in `code`, as
/// segment lists: `crate::a::B` gives [a, B]; a group `crate::{a::X, b}`
/// gives [a, X] and [b].
fn paths_after(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let after = &rest[i + prefix.len()..];
        out.extend(path_items(after));
        rest = after;
    }
    out
}

/// The path (or group of paths) at the start of `s`.
fn path_items(s: &str) -> Vec<Vec<String>> {
    let s = s.trim_start();
    if let Some(body) = s.strip_prefix('{') {
        let mut depth = 0;
        let mut end = body.len();
        for (i, c) in body.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    end = i;
                    break;
                }
                '}' => depth -= 1,
                _ => {}
            }
        }
        return split_top(&body[..end])
            .into_iter()
            .flat_map(path_items)
            .collect();
    }
    let first = ident(s);
    if first.is_empty() {
        return vec![];
    }
    let rest = &s[first.len()..];
    match rest.strip_prefix("::") {
        Some(r) => {
            let subs = path_items(r);
            if subs.is_empty() {
                vec![vec![first]]
            } else {
                subs.into_iter()
                    .map(|mut p| {
                        p.insert(0, first.clone());
                        p
                    })
                    .collect()
            }
        }
        None => vec![vec![first]],
    }
}

/// `a, b::{c, d}, e` split at its top-level commas.
fn split_top(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0, 0);
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// Items a module file re-exports: `pub use m::{A, B}` maps A and B to m.
fn re_exports(code: &str) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut rest = code;
    while let Some(i) = rest.find("pub use ") {
        let after = &rest[i + "pub use ".len()..];
        for p in path_items(after) {
            if p.len() >= 2 && p[0] != "crate" && p[0] != "super" {
                out.insert(p.last().unwrap().clone(), p[0].clone());
            }
        }
        rest = after;
    }
    out
}

fn read(p: &Path) -> String {
    code_of(&std::fs::read_to_string(p).unwrap())
}

/// Top-level module of a file under src/.
fn module_of(p: &Path) -> String {
    let rel = p.strip_prefix(src()).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

fn graph() -> Graph {
    let root = re_exports(&read(&src().join("lib.rs")));
    let mut g = Graph::new();
    for f in rust_files(&src()) {
        let m = module_of(&f);
        if matches!(m.as_str(), "lib" | "main" | "cli") {
            continue;
        }
        let deps = g.entry(m.clone()).or_default();
        for p in paths_after(&read(&f), "crate::") {
            let d = root.get(&p[0]).cloned().unwrap_or_else(|| p[0].clone());
            if d != m {
                deps.insert(d);
            }
        }
    }
    let modules: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| modules.contains(d));
    }
    g
}

/// The files of module directory `dir` (without mod.rs) and which sibling
/// each imports: `super::file`, `crate::module::file`, or an item mod.rs
/// re-exports from one.
fn file_graph(dir: &Path) -> Graph {
    let module = dir.file_name().unwrap().to_string_lossy().into_owned();
    let exports = re_exports(&read(&dir.join("mod.rs")));
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs") && !p.ends_with("mod.rs"))
        .collect();
    let stems: BTreeSet<String> = files
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    let mut g = Graph::new();
    for f in &files {
        let me = f.file_stem().unwrap().to_string_lossy().into_owned();
        let code = read(f);
        let mut refs: Vec<Vec<String>> = paths_after(&code, "super::");
        refs.extend(
            paths_after(&code, "crate::")
                .into_iter()
                .filter(|p| p[0] == module)
                .map(|p| p[1..].to_vec()),
        );
        let deps = g.entry(me.clone()).or_default();
        for p in refs.iter().filter(|p| !p.is_empty()) {
            let target = if stems.contains(&p[0]) {
                Some(p[0].clone())
            } else {
                exports.get(&p[0]).cloned()
            };
            if let Some(t) = target.filter(|t| *t != me && stems.contains(t)) {
                deps.insert(t);
            }
        }
    }
    g
}

/// A cycle of `g`, if it has one (depth-first search for a back edge).
fn find_cycle(g: &Graph) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        g: &Graph,
        n: &str,
        mark: &mut BTreeMap<String, Mark>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        mark.insert(n.to_string(), Mark::Open);
        stack.push(n.to_string());
        for d in &g[n] {
            match mark[d.as_str()] {
                Mark::Open => {
                    let i = stack.iter().position(|s| s == d).unwrap();
                    let mut c = stack[i..].to_vec();
                    c.push(d.clone());
                    return Some(c);
                }
                Mark::New => {
                    if let Some(c) = visit(g, d, mark, stack) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        stack.pop();
        mark.insert(n.to_string(), Mark::Done);
        None
    }
    let mut mark: BTreeMap<String, Mark> = g.keys().map(|k| (k.clone(), Mark::New)).collect();
    for n in g.keys() {
        if mark[n.as_str()] == Mark::New
            && let Some(c) = visit(g, n, &mut mark, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

/// Layer of each module: 0 without dependencies, else one above its
/// highest dependency. Only defined on an acyclic graph.
fn layers(g: &Graph) -> BTreeMap<String, usize> {
    // A cycle has no layers (and would recurse forever below).
    if let Some(c) = find_cycle(g) {
        panic!("the module graph has a cycle: {}", c.join(" → "));
    }
    fn layer(g: &Graph, n: &str, memo: &mut BTreeMap<String, usize>) -> usize {
        if let Some(l) = memo.get(n) {
            return *l;
        }
        let l = g[n]
            .iter()
            .map(|d| layer(g, d, memo) + 1)
            .max()
            .unwrap_or(0);
        memo.insert(n.to_string(), l);
        l
    }
    let mut memo = BTreeMap::new();
    for n in g.keys() {
        layer(g, n, &mut memo);
    }
    memo
}

/// The graph as DEVELOPERS.md prints it: one line per module, lowest layer
/// first, each with what it imports.
fn render(g: &Graph) -> String {
    let l = layers(g);
    let mut order: Vec<&String> = g.keys().collect();
    order.sort_by_key(|n| (l[n.as_str()], n.as_str()));
    let width = order.iter().map(|n| n.len()).max().unwrap_or(0);
    let mut s = String::new();
    for n in order {
        let deps: Vec<&str> = g[n].iter().map(String::as_str).collect();
        let line = if deps.is_empty() {
            format!("{n:width$}   (nothing)")
        } else {
            format!("{n:width$} → {}", deps.join(", "))
        };
        s.push_str(line.trim_end());
        s.push('\n');
    }
    s
}

const GRAPH_OPEN: &str = "<!-- module-graph -->\n```text\n";
const GRAPH_CLOSE: &str = "```\n<!-- /module-graph -->";

#[test]
fn the_top_level_modules_form_no_cycle() {
    let g = graph();
    assert!(g.len() >= 10, "found only {} modules: {g:?}", g.len());
    if let Some(c) = find_cycle(&g) {
        panic!(
            "the modules import one another in a cycle: {}",
            c.join(" → ")
        );
    }
}

#[test]
fn the_files_of_a_module_form_no_cycle() {
    let mut dirs = 0;
    for e in std::fs::read_dir(src()).unwrap() {
        let dir = e.unwrap().path();
        if !dir.join("mod.rs").exists() {
            continue;
        }
        dirs += 1;
        if let Some(c) = find_cycle(&file_graph(&dir)) {
            panic!(
                "the files of src/{} import one another in a cycle: {}",
                dir.file_name().unwrap().to_string_lossy(),
                c.join(" → ")
            );
        }
    }
    assert!(dirs >= 8, "found only {dirs} module directories");
}

#[test]
fn developers_md_shows_the_module_graph_as_it_is() {
    let g = graph();
    assert!(find_cycle(&g).is_none(), "see the cycle test");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("DEVELOPERS.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text
        .find(GRAPH_OPEN)
        .expect("DEVELOPERS.md has a <!-- module-graph --> block")
        + GRAPH_OPEN.len();
    let end = start
        + text[start..]
            .find(GRAPH_CLOSE)
            .expect("the block is closed");
    let want = render(&g);
    if std::env::var_os("UIO_FDI_WRITE_GRAPH").is_some() {
        let new = format!("{}{want}{}", &text[..start], &text[end..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert_eq!(
        &text[start..end],
        want,
        "the module graph in DEVELOPERS.md is out of date (UIO_FDI_WRITE_GRAPH=1 cargo test --test tidy writes it); it should read:\n{want}"
    );
}

/// Files outside `allowed` (paths under src/) that use crate `name`.
fn users_of(name: &str, allowed: &[&str]) -> Vec<String> {
    let needles = [format!("{name}::"), format!("use {name}")];
    rust_files(&src())
        .into_iter()
        .filter(|f| {
            let rel = f
                .strip_prefix(src())
                .unwrap()
                .to_string_lossy()
                .into_owned();
            !allowed.iter().any(|a| rel.starts_with(a))
        })
        .filter(|f| {
            let code = read(f);
            needles.iter().any(|n| {
                code.match_indices(n.as_str()).any(|(i, _)| {
                    // `foo_clarabel::` or `crate::qp::clarabel` are not the crate.
                    let before = code[..i].chars().last();
                    !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
                })
            })
        })
        .map(|f| f.strip_prefix(src()).unwrap().display().to_string())
        .collect()
}

#[test]
fn only_their_own_module_uses_the_solver_the_plotter_and_the_urdf_parser() {
    for (name, allowed) in [
        ("clarabel", &["qp/"][..]),
        ("plotters", &["report/"][..]),
        ("urdf_rs", &["model/urdf.rs"][..]),
        ("mcap", &["bag/storage.rs", "bag/alarms.rs"][..]),
        ("rusqlite", &["bag/storage.rs"][..]),
    ] {
        let bad = users_of(name, allowed);
        assert!(
            bad.is_empty(),
            "{name} is used outside {allowed:?}: {bad:?}"
        );
    }
}

/// What `module` reaches through the graph, itself left out.
fn reach(g: &Graph, module: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![module.to_string()];
    while let Some(n) = todo.pop() {
        for d in g.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn the_detector_runtime_never_imports_the_design_layer_or_the_solvers() {
    let g = graph();
    let forbidden = ["design", "qp", "ga"];
    // `export` writes the runtime as C: it reads detector files only.
    for runtime in ["observer", "detection", "export"] {
        let direct: Vec<&String> = g[runtime]
            .iter()
            .filter(|d| forbidden.contains(&d.as_str()))
            .collect();
        assert!(direct.is_empty(), "{runtime} imports {direct:?}");
    }
    let reached: Vec<String> = reach(&g, "observer")
        .into_iter()
        .filter(|d| forbidden.contains(&d.as_str()))
        .collect();
    assert!(
        reached.is_empty(),
        "observer reaches {reached:?} through other modules"
    );
}

/// `--flag` text in the string literals of `code`.
fn flags_in_strings(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_string = false;
    let mut chars = code.char_indices().peekable();
    let mut prev = ' ';
    while let Some((i, c)) = chars.next() {
        if c == '"' && prev != '\\' {
            in_string = !in_string;
        } else if in_string && c == '-' && code[i..].starts_with("--") {
            let word = ident(&code[i + 2..].replace('-', "_"));
            if word.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
                out.push(format!("--{}", &code[i + 2..i + 2 + word.len()]));
            }
            chars.next();
        }
        prev = c;
    }
    out
}

#[test]
fn no_library_message_names_a_command_line_flag() {
    let mut bad = Vec::new();
    for f in rust_files(&src()) {
        let m = module_of(&f);
        // The binary, and the report's prose naming the commands that
        // reproduce its numbers.
        if matches!(m.as_str(), "main" | "cli" | "study") {
            continue;
        }
        for flag in flags_in_strings(&read(&f)) {
            bad.push(format!(
                "{}: {flag}",
                f.strip_prefix(src()).unwrap().display()
            ));
        }
    }
    assert!(bad.is_empty(), "library messages name CLI flags: {bad:?}");
}

#[test]
fn the_readers_see_what_they_must() {
    // Grouped imports, root re-exports, comments and test tails.
    let code = code_of(
        "use crate::{model::Plant, files::{self, FileError}};\nuse crate::Error; // crate::study\n/// [`crate::report`]\n#[cfg(test)]\nmod tests { use crate::qp; }",
    );
    let paths: Vec<String> = paths_after(&code, "crate::")
        .iter()
        .map(|p| p.join("::"))
        .collect();
    assert_eq!(
        paths,
        ["model::Plant", "files::self", "files::FileError", "Error"]
    );
    assert_eq!(
        re_exports("pub use error::{Error, Result};")["Result"],
        "error"
    );
    assert_eq!(
        flags_in_strings(&code_of(
            r#"let a = "use --allow-spec-mismatch"; // "--no""#
        )),
        ["--allow-spec-mismatch"]
    );
    assert!(flags_in_strings("x -- y; \"a - b\"").is_empty());
}

#[test]
fn the_cycle_finder_finds_a_planted_cycle() {
    let mut g = graph();
    // The lowest module importing the highest closes a cycle through it.
    let l = layers(&g);
    let (low, _) = l.iter().min_by_key(|(_, v)| **v).unwrap();
    let (high, _) = l.iter().max_by_key(|(_, v)| **v).unwrap();
    let (low, high) = (low.clone(), high.clone());
    g.get_mut(&low).unwrap().insert(high.clone());
    let c = find_cycle(&g).expect("a planted cycle is found");
    assert_eq!(c.first(), c.last());
    assert!(c.contains(&low) && c.contains(&high), "{c:?}");
}
