//! The workspace's structure stays one-way: no module of any crate depends on a
//! sibling that depends back on it (directly or around a longer loop), and the
//! crates depend on each other only in the documented direction (rig -> runtime,
//! drivers, safety, model; runtime -> drivers, safety, model; drivers -> model).
//!
//! How: every `crate::...` and `super::...` path in a crate's sources is resolved
//! to the module it names; an edge between two modules counts between their
//! ancestors that are siblings (children of the same module), and each parent's
//! graph of children must have no cycle (Tarjan's strongly connected components).
//! A module and its own descendants may refer to each other freely.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

type Module = Vec<String>;

/// Every module file of the crate at `src` (lib.rs or main.rs is the root).
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    fn walk(dir: &Path, prefix: &Module, out: &mut BTreeMap<Module, PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            let name = p.file_stem().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                let mut m = prefix.clone();
                m.push(p.file_name().unwrap().to_string_lossy().to_string());
                walk(&p, &m, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let mut m = prefix.clone();
                if !(name == "mod" || (prefix.is_empty() && (name == "lib" || name == "main"))) {
                    m.push(name);
                }
                out.entry(m).or_insert(p);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, &Vec::new(), &mut out);
    out
}

/// The modules `file` (module `me`) refers to through `crate::` and `super::`.
fn references(me: &Module, text: &str, known: &BTreeMap<Module, PathBuf>) -> BTreeSet<Module> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        for (start, _) in code
            .match_indices("crate::")
            .chain(code.match_indices("super::"))
        {
            // Only whole words: not `hisrig_crate::` or `my_super::`.
            if start > 0 {
                let prev = code.as_bytes()[start - 1];
                if prev.is_ascii_alphanumeric() || prev == b'_' {
                    continue;
                }
            }
            let rest = &code[start..];
            let pieces: Vec<&str> = rest.split("::").collect();
            let mut segs: Vec<&str> = Vec::new();
            let mut group: Option<&str> = None;
            for (k, piece) in pieces.iter().enumerate() {
                let n = piece
                    .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                    .unwrap_or(piece.len());
                if n == 0 {
                    // `crate::a::{b, c::D}`: the braced group names more modules.
                    if piece.starts_with('{') {
                        group = Some(rest.splitn(k + 1, "::").last().unwrap_or(""));
                    }
                    break;
                }
                segs.push(&piece[..n]);
                if n != piece.len() {
                    break;
                }
            }
            let mut base: Module = Vec::new();
            let mut i = 0;
            if segs.first() == Some(&"crate") {
                i = 1;
            } else {
                base = me.clone();
                while segs.get(i) == Some(&"super") {
                    base.pop();
                    i += 1;
                }
            }
            let mut target = base;
            for s in &segs[i..] {
                let mut next = target.clone();
                next.push(s.to_string());
                if known.contains_key(&next) {
                    target = next;
                } else {
                    break;
                }
            }
            if let Some(g) = group {
                let inner = g.trim_start_matches('{');
                let inner = inner.split('}').next().unwrap_or("");
                for item in inner.split(',') {
                    let word: String = item
                        .trim()
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    let mut next = target.clone();
                    next.push(word);
                    if known.contains_key(&next) {
                        out.insert(next);
                    }
                }
            }
            out.insert(target);
        }
    }
    out
}

/// The cycles among siblings: for each parent, the strongly connected groups of
/// more than one child.
fn sibling_cycles(src: &Path) -> Vec<String> {
    let known = modules(src);
    let mut graphs: BTreeMap<Module, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (me, file) in &known {
        let text = std::fs::read_to_string(file).unwrap();
        for target in references(me, &text, &known) {
            let common = me.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common == me.len() || common == target.len() {
                continue; // itself, an ancestor or a descendant
            }
            graphs
                .entry(me[..common].to_vec())
                .or_default()
                .entry(me[common].clone())
                .or_default()
                .insert(target[common].clone());
        }
    }
    let mut out = Vec::new();
    for (parent, g) in &graphs {
        for scc in tarjan(g) {
            if scc.len() > 1 {
                out.push(format!(
                    "{} in {}: {}",
                    src.display(),
                    if parent.is_empty() {
                        "crate".to_string()
                    } else {
                        parent.join("::")
                    },
                    scc.join(" <-> ")
                ));
            }
        }
    }
    out
}

/// Strongly connected components of a small graph.
fn tarjan(g: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct S<'a> {
        g: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        next: usize,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut S<'a>, v: &'a str) {
        s.index.insert(v, s.next);
        s.low.insert(v, s.next);
        s.next += 1;
        s.stack.push(v);
        s.on.insert(v);
        if let Some(edges) = s.g.get(v) {
            for w in edges {
                let w = w.as_str();
                if !s.index.contains_key(w) {
                    visit(s, w);
                    let lw = s.low[w];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(lw));
                } else if s.on.contains(w) {
                    let iw = s.index[w];
                    let lv = s.low[v];
                    s.low.insert(v, lv.min(iw));
                }
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            comp.sort();
            s.out.push(comp);
        }
    }
    let mut s = S {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    let nodes: Vec<&str> = g
        .iter()
        .flat_map(|(k, v)| std::iter::once(k.as_str()).chain(v.iter().map(String::as_str)))
        .collect();
    for v in nodes {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.out
}

const CRATES: [&str; 6] = ["model", "drivers", "safety", "runtime", "rig", "tests"];

#[test]
fn no_crate_has_a_module_cycle() {
    let mut cycles = Vec::new();
    for c in CRATES {
        cycles.extend(sibling_cycles(&workspace().join(c).join("src")));
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}

#[test]
fn the_checker_finds_a_cycle_when_there_is_one() {
    let dir = std::env::temp_dir().join(format!("hisrig-cycles-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(dir.join("a/mod.rs"), "mod x;\nuse crate::b::Thing;\n").unwrap();
    std::fs::write(dir.join("a/x.rs"), "use super::super::b;\n").unwrap();
    std::fs::write(dir.join("b.rs"), "use crate::a::x::Other;\n").unwrap();
    let found = sibling_cycles(&dir);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].ends_with("a <-> b"), "{found:?}");
}

/// The workspace crates a crate's `[dependencies]` name.
fn workspace_deps(krate: &str) -> BTreeSet<String> {
    let text = std::fs::read_to_string(workspace().join(krate).join("Cargo.toml")).unwrap();
    let mut in_deps = false;
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            in_deps = t == "[dependencies]";
            continue;
        }
        if in_deps {
            if let Some(name) = t.split(['.', ' ', '=']).next() {
                if name.starts_with("hisrig") {
                    out.insert(name.to_string());
                }
            }
        }
    }
    out
}

#[test]
fn crates_depend_only_in_the_documented_direction() {
    let allowed: [(&str, &[&str]); 5] = [
        ("model", &[]),
        ("safety", &[]),
        ("drivers", &["hisrig-model"]),
        (
            "runtime",
            &["hisrig-model", "hisrig-drivers", "hisrig-safety"],
        ),
        (
            "rig",
            &[
                "hisrig-model",
                "hisrig-drivers",
                "hisrig-safety",
                "hisrig-runtime",
            ],
        ),
    ];
    for (krate, may) in allowed {
        for dep in workspace_deps(krate) {
            assert!(may.contains(&dep.as_str()), "{krate} depends on {dep}");
        }
    }
}
