//! The host's layering, checked on its sources (ARCHITECTURE.md): the crates' dependencies
//! are enforced by cargo, these two rules inside a crate are not.
//!
//! - The command line (`host-sim/src/cli/`) is the top: no other module of the crate
//!   names it, and the lab (`host-sim/lab`), a crate below it, names no `cli` module of its
//!   own, so the lab takes typed options and never a `Cli` (cargo keeps clap out of it).
//! - No import circle spans more than one folder: the modules that name each other (by
//!   `crate::` or `super::` paths) all lie in one folder, in each of the five crates.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const CRATES: [&str; 5] = ["src", "lab/src", "plant/src", "learning/src", "report/src"];

/// Every `.rs` file below `dir`, by path relative to it, with its text.
fn sources(dir: &Path) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let rel = path.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/");
                out.insert(rel, std::fs::read_to_string(&path).unwrap());
            }
        }
    }
    out
}

/// The text without `//` comments (doc comments included) and without its unit tests (from
/// the first `#[cfg(test)] mod tests` on: `super::` in a test module names the file itself).
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]\nmod tests").next().unwrap_or("");
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// A file's module path: `a/b.rs` and `a/b/mod.rs` are `[a, b]`; `lib.rs` is `[]`.
fn module_of(rel: &str) -> Vec<String> {
    let mut parts: Vec<String> = rel.trim_end_matches(".rs").split('/').map(String::from).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        parts.pop();
    }
    parts
}

fn ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The module paths `text` names after `crate::` or `super::` (a `{...}` group, nested
/// once, gives one path per item), resolved against the file's module `me`.
fn named_paths(text: &str, me: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for (root, base) in [("crate::", Vec::new()), ("super::", me[..me.len().saturating_sub(1)].to_vec())] {
        let mut rest = text;
        while let Some(i) = rest.find(root) {
            let before = rest[..i].chars().next_back();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| ident_char(c) || c == ':' || c == '$') {
                continue;
            }
            if !rest.starts_with('*') {
                collect(rest, base.clone(), &mut out);
            }
        }
    }
    out
}

/// Reads `a::b::{c, d::e}` at the start of `s` into paths below `prefix`.
fn collect(s: &str, mut prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut s = s;
    loop {
        let ident: String = s.chars().take_while(|&c| ident_char(c)).collect();
        if !ident.is_empty() {
            s = &s[ident.len()..];
            if ident != "self" {
                prefix.push(ident);
            }
            if let Some(r) = s.strip_prefix("::") {
                s = r;
                continue;
            }
            out.push(prefix);
            return;
        }
        if let Some(r) = s.strip_prefix('{') {
            let group = &r[..r.find('}').unwrap_or(r.len())];
            for item in group.split(',') {
                let item = item.trim().trim_start_matches('{');
                collect(item, prefix.clone(), out);
            }
            return;
        }
        out.push(prefix);
        return;
    }
}

/// Each file's imports of other files of the crate in `dir`.
fn import_graph(dir: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let files = sources(dir);
    let by_module: BTreeMap<Vec<String>, String> = files.keys().map(|f| (module_of(f), f.clone())).collect();
    let mut graph = BTreeMap::new();
    for (file, text) in &files {
        let me = module_of(file);
        let mut to = BTreeSet::new();
        for path in named_paths(&code(text), &me) {
            // The longest prefix of the path that is a file of the crate.
            let target = (1..=path.len()).rev().find_map(|n| by_module.get(&path[..n]));
            if let Some(t) = target.filter(|t| *t != file && !["lib.rs", "main.rs"].contains(&t.as_str())) {
                to.insert(t.clone());
            }
        }
        graph.insert(file.clone(), to);
    }
    graph
}

/// The strongly connected components of more than one file (Tarjan).
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct Walk<'g> {
        graph: &'g BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'g str, (usize, usize)>,
        stack: Vec<&'g str>,
        out: Vec<Vec<String>>,
    }
    impl<'g> Walk<'g> {
        fn visit(&mut self, v: &'g str) -> usize {
            let n = self.index.len();
            self.index.insert(v, (n, n));
            self.stack.push(v);
            let mut low = n;
            for w in &self.graph[v] {
                let w = w.as_str();
                low = match self.index.get(w) {
                    None => low.min(self.visit(w)),
                    Some(&(i, _)) if self.stack.contains(&w) => low.min(i),
                    Some(_) => low,
                };
            }
            self.index.insert(v, (n, low));
            if low == n {
                let at = self.stack.iter().rposition(|x| *x == v).unwrap();
                let circle: Vec<String> = self.stack.drain(at..).map(String::from).collect();
                if circle.len() > 1 {
                    self.out.push(circle);
                }
            }
            low
        }
    }
    let mut walk = Walk { graph, index: BTreeMap::new(), stack: Vec::new(), out: Vec::new() };
    for v in graph.keys() {
        if !walk.index.contains_key(v.as_str()) {
            walk.visit(v);
        }
    }
    walk.out
}

fn host_sim() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn no_import_circle_spans_more_than_one_folder() {
    for krate in CRATES {
        for circle in circles(&import_graph(&host_sim().join(krate))) {
            let folders: BTreeSet<&str> =
                circle.iter().map(|f| f.rsplit_once('/').map_or("", |(d, _)| d)).collect();
            assert!(folders.len() == 1, "host-sim/{krate}: an import circle over {folders:?}: {circle:?}");
        }
    }
}

#[test]
fn only_the_command_line_names_the_command_line() {
    for krate in ["src", "lab/src"] {
        for (file, text) in sources(&host_sim().join(krate)) {
            if krate == "src" && (file.starts_with("cli/") || file == "main.rs") {
                continue;
            }
            let names_cli = named_paths(&code(&text), &module_of(&file))
                .iter()
                .any(|p| p.first().is_some_and(|m| m == "cli" || m == "cli_args"));
            assert!(!names_cli, "host-sim/{krate}/{file} imports the command line (crate::cli)");
        }
    }
}

/// The lab is a crate below the command line: it depends on no clap and not on host-sim.
#[test]
fn the_lab_knows_no_command_line() {
    let manifest = std::fs::read_to_string(host_sim().join("lab/Cargo.toml")).unwrap();
    for line in manifest.lines().map(str::trim).filter(|l| !l.starts_with('#')) {
        let dep = line.split(['=', '.', ' ']).next().unwrap_or("");
        assert!(!["clap", "host-sim", "host_sim"].contains(&dep), "host-sim/lab/Cargo.toml: {line}");
    }
}

/// The checker itself finds a circle across folders and one inside a folder, and resolves
/// `super::` and groups.
#[test]
fn the_checker_sees_circles() {
    let dir = std::env::temp_dir().join(format!("layers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "pub mod a; pub mod b;").unwrap();
    std::fs::write(dir.join("a/mod.rs"), "pub mod x; pub mod y; use super::b::f;").unwrap();
    std::fs::write(dir.join("a/x.rs"), "use super::y::g;").unwrap();
    std::fs::write(dir.join("a/y.rs"), "use crate::a::{x::h, self};").unwrap();
    std::fs::write(dir.join("b.rs"), "fn f() { crate::a::thing(); }").unwrap();
    let mut found = circles(&import_graph(&dir));
    found.iter_mut().for_each(|c| c.sort());
    found.sort();
    assert_eq!(
        found,
        vec![vec!["a/mod.rs".to_string(), "b.rs".into()], vec!["a/x.rs".into(), "a/y.rs".into()]]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
