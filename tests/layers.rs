//! The crate's structure holds: dependencies point one way, down the layer order of the
//! architecture (docs/architecture.md, "Layers and modules"), and no two files depend on each
//! other in a cycle.
//!
//! Reads every `use crate::...`, `use super::...` and inline `crate::a::b` path under src/ (code
//! lines, not comments), resolves each to the file it names, and checks:
//! - a file of top-level module A imports from module B only if B's layer is above A's
//!   (modules of the same layer do not import each other);
//! - the file graph (including within a module, e.g. sph/forces.rs -> sph/continuity.rs) has
//!   no cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The layers, top (depends on nothing) to bottom. A module may import only from layers
/// above its own.
const LAYERS: &[&[&str]] = &[
    &["real", "error", "testutil", "par"],
    &["aabb", "motion", "open"],
    &["kernel"],
    &["neighbors"],
    &["particles"],
    &["sampling"],
    &["params"],
    &["eos"],
    &["sph"],
    &["boundary"],
    &["solver"],
    &["timestep"],
    &["preflight", "diagnostics", "probes"],
    &["world"],
    &["python"],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// Every .rs file under `dir`.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).expect("src/ is readable") {
        let p = entry.expect("entry").path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file: src/sph/forces.rs -> ["sph", "forces"], src/sph/mod.rs ->
/// ["sph"], src/lib.rs -> [].
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src/");
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|l| l == "mod" || l == "lib") {
        parts.pop();
    }
    parts
}

/// The file a module path names, taking the longest prefix that is a file (an item path
/// like crate::sph::forces::ForceMode names src/sph/forces.rs).
fn file_of(files: &BTreeMap<Vec<String>, PathBuf>, path: &[String]) -> Option<Vec<String>> {
    (1..=path.len())
        .rev()
        .map(|k| path[..k].to_vec())
        .find(|p| files.contains_key(p))
}

/// The import paths in `text`, each as module segments, relative paths resolved against
/// `module` (the importing file's module path); `children` are the names of its submodules
/// (which `use child::...` names relative to it).
fn imports(text: &str, module: &[String], children: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    // join `use` statements that span lines; drop comments
    let code: String = text
        .lines()
        .map(|l| l.trim())
        .filter(|l| !l.starts_with("//"))
        .collect::<Vec<_>>()
        .join(" ");
    // `use` statements, each resolved in the inline module (`mod tests { ... }`) it sits in
    for (at, stmt) in statements(&code) {
        let mut scope = module.to_vec();
        scope.extend(inline_modules(&code[..at]));
        expand(stmt, &scope, children, &mut out);
    }
    // inline paths to submodules: child::Item (in code, macro bodies included)
    for c in children {
        let pat = format!("{c}::");
        let mut from = 0;
        while let Some(k) = code[from..].find(&pat) {
            let at = from + k;
            let before = code[..at].chars().next_back();
            if !before.is_some_and(|b| b.is_alphanumeric() || b == '_' || b == ':') {
                let mut p = module.to_vec();
                p.push(c.clone());
                out.push(p);
            }
            from = at + pat.len();
        }
    }
    // inline paths: crate::a::b (in code, macro bodies included)
    let mut rest = code.as_str();
    while let Some(k) = rest.find("crate::") {
        let tail = &rest[k + 7..];
        let seg: String = tail
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
            .collect();
        let path: Vec<String> = seg
            .split("::")
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
        if !path.is_empty() {
            out.push(path);
        }
        rest = tail;
    }
    out
}

/// The `use` statements of `code` with their byte offsets.
fn statements(code: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("use ") {
        let at = from + k;
        let word_start = at == 0 || !code.as_bytes()[at - 1].is_ascii_alphanumeric();
        let stmt = &code[at + 4..];
        let end = stmt.find(';').unwrap_or(stmt.len());
        if word_start {
            out.push((at, stmt[..end].trim()));
        }
        from = at + 4 + end;
    }
    out
}

/// The inline modules (`mod name {`) still open at the end of `prefix`, outermost first.
fn inline_modules(prefix: &str) -> Vec<String> {
    let mut open: Vec<(String, i32)> = Vec::new();
    let mut depth = 0;
    let b = prefix.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if open.last().is_some_and(|(_, d)| *d == depth) {
                    open.pop();
                }
            }
            b'm' if prefix[i..].starts_with("mod ")
                && (i == 0 || !b[i - 1].is_ascii_alphanumeric()) =>
            {
                let rest = &prefix[i + 4..];
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if rest[name.len()..].trim_start().starts_with('{') {
                    open.push((name, depth));
                }
            }
            _ => {}
        }
        i += 1;
    }
    open.into_iter().map(|(n, _)| n).collect()
}

/// Expands one `use` tree (`crate::a::{b, c::d}`, `super::x`) into module paths.
fn expand(tree: &str, module: &[String], children: &[String], out: &mut Vec<Vec<String>>) {
    let tree = tree
        .trim_start_matches("pub(crate) ")
        .trim_start_matches("pub ");
    let (base, rest) = if let Some(r) = tree.strip_prefix("crate::") {
        (Vec::new(), r)
    } else if let Some(mut r) = tree.strip_prefix("super::") {
        let mut base = module.to_vec();
        base.pop();
        while let Some(rr) = r.strip_prefix("super::") {
            base.pop();
            r = rr;
        }
        (base, r)
    } else if let Some(r) = tree.strip_prefix("self::") {
        (module.to_vec(), r)
    } else if children
        .iter()
        .any(|c| tree.starts_with(&format!("{c}::")) || tree == c)
    {
        (module.to_vec(), tree)
    } else {
        return; // std, external crates, or names in scope
    };
    walk(base, rest, out);
}

fn walk(mut base: Vec<String>, rest: &str, out: &mut Vec<Vec<String>>) {
    let rest = rest.trim();
    if let Some(open) = rest.find('{') {
        for seg in rest[..open].split("::").filter(|s| !s.is_empty()) {
            base.push(seg.trim().to_string());
        }
        let inner = &rest[open + 1..rest.rfind('}').unwrap_or(rest.len())];
        // split at top-level commas
        let (mut depth, mut start) = (0, 0);
        for (i, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    walk(base.clone(), &inner[start..i], out);
                    start = i + 1;
                }
                _ => {}
            }
        }
        walk(base, &inner[start..], out);
    } else {
        let name = rest.split(" as ").next().unwrap_or(rest);
        for seg in name.split("::").filter(|s| !s.is_empty()) {
            if seg != "self" && seg != "*" {
                base.push(seg.trim().to_string());
            }
        }
        if !base.is_empty() {
            out.push(base);
        }
    }
}

#[test]
fn dependencies_follow_the_layers_and_have_no_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&src, &mut all);
    let by_module: BTreeMap<Vec<String>, PathBuf> = all
        .iter()
        .map(|f| (module_of(&src, f), f.clone()))
        .collect();
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let mut wrong = Vec::new();
    for (module, file) in &by_module {
        if module.is_empty() {
            continue; // lib.rs declares and re-exports everything
        }
        let text = fs::read_to_string(file).expect("readable");
        let children: Vec<String> = by_module
            .keys()
            .filter(|m| m.len() == module.len() + 1 && m.starts_with(module))
            .map(|m| m[module.len()].clone())
            .collect();
        let own = &module[0];
        let own_layer = layer(own).unwrap_or_else(|| panic!("module {own} has no layer"));
        for path in imports(&text, module, &children) {
            let Some(target) = file_of(&by_module, &path) else {
                continue; // a crate-root item (lib.rs re-export) or a macro
            };
            if target == *module || target.is_empty() {
                continue;
            }
            let other = &target[0];
            if other != own {
                let l = layer(other).unwrap_or_else(|| panic!("module {other} has no layer"));
                if l >= own_layer {
                    wrong.push(format!(
                        "{} imports {} (layer {l} is not above {own_layer})",
                        file.display(),
                        path.join("::")
                    ));
                }
            }
            graph.entry(module.clone()).or_default().insert(target);
        }
    }
    assert!(
        wrong.is_empty(),
        "imports against the layers:\n{}",
        wrong.join("\n")
    );

    // cycles: depth-first search with colours
    fn visit(
        n: &Vec<String>,
        graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        match state.get(n) {
            Some(1) => {
                let at = stack.iter().position(|m| m == n).unwrap_or(0);
                let mut cycle = stack[at..].to_vec();
                cycle.push(n.clone());
                return Some(cycle);
            }
            Some(2) => return None,
            _ => {}
        }
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, graph, state, stack) {
                return Some(c);
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        let cycle = visit(n, &graph, &mut state, &mut Vec::new());
        assert!(
            cycle.is_none(),
            "a cycle of imports: {}",
            cycle
                .unwrap_or_default()
                .iter()
                .map(|m| m.join("/"))
                .collect::<Vec<_>>()
                .join(" -> ")
        );
    }
    // the test sees the real structure: the files it knows import something
    assert!(graph.len() > 20, "only {} files import", graph.len());
}

#[test]
fn the_parser_resolves_grouped_and_relative_imports() {
    let m = vec!["sph".to_string(), "forces".to_string()];
    let got = imports(
        "use super::continuity::Diffusion;\nuse crate::{kernel::{Kernel, SmoothingKernel}, params::ViscosityForm};\n// use crate::world::World;\nlet x = crate::aabb::wrap(x);\npub use inner::Thing;",
        &m,
        &["inner".to_string()],
    );
    let s: Vec<String> = got.iter().map(|p| p.join("::")).collect();
    assert!(
        s.contains(&"sph::continuity::Diffusion".to_string()),
        "{s:?}"
    );
    assert!(s.contains(&"kernel::Kernel".to_string()), "{s:?}");
    assert!(s.contains(&"params::ViscosityForm".to_string()), "{s:?}");
    assert!(s.contains(&"aabb::wrap".to_string()), "{s:?}");
    assert!(
        s.contains(&"sph::forces::inner::Thing".to_string()),
        "{s:?}"
    );
    assert!(
        !s.iter().any(|p| p.starts_with("world")),
        "comments are skipped: {s:?}"
    );
}
