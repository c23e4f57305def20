//! The library's top-level modules import one another without cycles, and
//! DEVELOPERS.md shows their graph as it is.
//!
//! A module's dependencies are the `crate::<module>` paths in its code
//! (comments are left out: a doc link is not a dependency). The binary's
//! `cli` sits above the whole library and is not part of the graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Graph = BTreeMap<String, BTreeSet<String>>;

/// Every `.rs` file under `dir`, recursively.
fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The `crate::<name>` paths of `code`, comments left out.
fn crate_paths(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            // `uio_fdi::crate::` cannot occur; `$crate::` in macros would be
            // the crate itself, so it counts the same.
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
            rest = after;
        }
    }
    out
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut g = Graph::new();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if matches!(name.as_str(), "lib" | "main" | "cli") {
            continue;
        }
        let mut files = Vec::new();
        if p.is_dir() {
            rust_files(&p, &mut files);
        } else if p.extension().is_some_and(|x| x == "rs") {
            files.push(p.clone());
        } else {
            continue;
        }
        let mut deps = BTreeSet::new();
        for f in files {
            deps.extend(crate_paths(&std::fs::read_to_string(&f).unwrap()));
        }
        deps.remove(&name);
        g.insert(name, deps);
    }
    // Paths that name no module (a re-exported item at the root) are not edges.
    let modules: BTreeSet<String> = g.keys().cloned().collect();
    for deps in g.values_mut() {
        deps.retain(|d| modules.contains(d));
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

#[test]
fn comments_are_not_dependencies() {
    let deps = crate_paths(
        "use crate::model::Plant; // see crate::study\n/// [`crate::report`]\nlet x = crate::files::read();",
    );
    assert_eq!(
        deps.into_iter().collect::<Vec<_>>(),
        vec!["files".to_string(), "model".to_string()]
    );
}

#[test]
fn the_readme_shows_the_module_graph_as_it_is() {
    let g = graph();
    assert!(find_cycle(&g).is_none(), "see the cycle test");
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("DEVELOPERS.md"))
            .unwrap();
    let (open, close) = (
        "<!-- module-graph -->\n```text\n",
        "```\n<!-- /module-graph -->",
    );
    let start = readme
        .find(open)
        .expect("DEVELOPERS.md has a <!-- module-graph --> block")
        + open.len();
    let end = start + readme[start..].find(close).expect("the block is closed");
    let want = render(&g);
    assert_eq!(
        &readme[start..end],
        want,
        "the module graph in DEVELOPERS.md is out of date; it should read:\n{want}"
    );
}
