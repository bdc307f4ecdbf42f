//! The layers, as the compiler cannot check them: a module uses only modules of its own layer or
//! below, no two source files import each other in a circle, and the core crate depends on
//! nothing that does I/O. Reads the sources; test code (`#[cfg(test)]` onwards, `tests.rs`) is
//! not checked, since a test may build its fixtures from the whole app.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The core crate's modules, lowest first; one layer per entry.
const CORE_LAYERS: &[&[&str]] = &[
    &["side", "rng", "validate", "display"],
    &["walking"],
    &["model"],
    &["sensors"],
    &["measurement"],
    &["estimation"],
    &["config"],
    &["leg_reach"],
    &["controller"],
    &["ideal_lipm"],
];

/// The app crate's modules, lowest first. `core` stands for the core crate, under any of the
/// names the app re-exports it by.
const APP_LAYERS: &[&[&str]] = &[
    &["core"],
    &["bus"],
    &["backend"],
    &["scenario"],
    &["input"],
    &["viz"],
    &["config"],
    &["app"],
];

/// The core modules the app re-exports under their own names (src/lib.rs).
const CORE_REEXPORTS: &[&str] = &[
    "Side",
    "controller",
    "display",
    "estimation",
    "ideal_lipm",
    "measurement",
    "model",
    "rng",
    "sensors",
    "side",
    "validate",
    "walking",
];

/// Crates the core must not depend on: they talk to devices, viewers or a physics engine.
const IO_CRATES: &[&str] = &[
    "rerun",
    "rapier3d",
    "rapier3d-urdf",
    "gilrs",
    "serialport",
    "crossterm",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir`, except test files.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "tests") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "rs")
                && p.file_name().is_some_and(|n| n != "tests.rs")
            {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The code of a file up to its tests, without comments.
fn code(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        if line.trim_start().starts_with("#[cfg(test)]") {
            // `mod tests;` or one test-only import: skip that item. An inline block (`mod
            // tests {`): the rest of the file is tests.
            match lines.next() {
                Some(item) if item.contains('{') => break,
                _ => continue,
            }
        }
        let mut kept = line;
        let bytes = line.as_bytes();
        for i in 0..bytes.len().saturating_sub(1) {
            if bytes[i] == b'/'
                && bytes[i + 1] == b'/'
                && (i == 0 || bytes[i - 1].is_ascii_whitespace())
            {
                kept = &line[..i];
                break;
            }
        }
        out.push_str(kept);
        out.push('\n');
    }
    out
}

/// The path `a::b::c` at the start of `s` (empty if none).
fn path_at(s: &str) -> Vec<String> {
    let mut path = Vec::new();
    let mut s = s;
    loop {
        let n = s
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(s.len());
        if n == 0 {
            break;
        }
        path.push(s[..n].to_string());
        if s[n..].starts_with("::") {
            s = &s[n + 2..];
        } else {
            break;
        }
    }
    path
}

/// The module paths `text` names after `prefix` (`crate::`, `super::`), e.g. `["walking", "lipm"]`.
fn paths_after(text: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a::b, c}`: the first name of each top-level entry.
            let mut depth = 0;
            let mut entry_start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => entry_start = true,
                    c if entry_start && (c.is_alphanumeric() || c == '_') => {
                        entry_start = false;
                        out.push(path_at(&group[i..]));
                    }
                    _ => {}
                }
            }
            continue;
        }
        let path = path_at(rest);
        if !path.is_empty() {
            out.push(path);
        }
    }
    out
}

/// The file's module path inside its crate: `src/app/session.rs` → `["app", "session"]`.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap_or(file);
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| {
            c.as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_string()
        })
        .collect();
    if parts
        .last()
        .is_some_and(|p| p == "mod" || p == "lib" || p == "main")
    {
        parts.pop();
    }
    parts
}

/// A module's layer name: `core` for the core crate's re-exported modules.
fn name_of<'a>(module: &'a str, core_names: &[&str]) -> &'a str {
    if core_names.contains(&module) {
        "core"
    } else {
        module
    }
}

fn layer_of(layers: &[&[&str]], module: &str) -> Option<usize> {
    layers.iter().position(|l| l.contains(&module))
}

/// Upward imports and file-level import circles in one crate.
fn check_crate(src: &Path, layers: &[&[&str]], core_names: &[&str]) -> Vec<String> {
    let mut problems = Vec::new();
    // File → the files (module paths) it names.
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let files = sources(src);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(src, f)).collect();
    for file in &files {
        if file.file_name().is_some_and(|n| n == "main.rs") {
            continue; // the binary is the top; it may use anything
        }
        let text = std::fs::read_to_string(file).unwrap_or_default();
        let code = code(&text);
        let me = module_of(src, file);
        let Some(top) = me.first() else {
            continue; // lib.rs
        };
        let Some(my_layer) = layer_of(layers, name_of(top, core_names)) else {
            problems.push(format!("{}: module `{top}` is in no layer", file.display()));
            continue;
        };
        let mut named: Vec<Vec<String>> = paths_after(&code, "crate::");
        // `super::x` in `a/b.rs` and in `a/b/mod.rs` alike is `a::x`.
        for p in paths_after(&code, "super::") {
            let mut full = me[..me.len() - 1].to_vec();
            full.extend(p);
            named.push(full);
        }
        for p in named {
            let Some(first) = p.first() else { continue };
            let Some(layer) = layer_of(layers, name_of(first, core_names)) else {
                continue; // a re-exported item at the crate root, e.g. `crate::Side`
            };
            if layer > my_layer {
                problems.push(format!(
                    "{}: `{}` is a layer above `{top}`",
                    file.display(),
                    p.join("::")
                ));
            }
            // The longest prefix of `p` that is a file of this crate.
            let target = (1..=p.len())
                .rev()
                .map(|n| p[..n].to_vec())
                .find(|m| modules.contains(m));
            if let Some(t) = target
                && t != me
                && !me.starts_with(&t)
            {
                graph.entry(me.clone()).or_default().insert(t);
            }
        }
    }
    // Circles: a depth-first search for a back edge.
    fn visit(
        n: &Vec<String>,
        graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
        found: &mut Vec<String>,
    ) {
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in graph.get(n).into_iter().flatten() {
            match state.get(m).copied().unwrap_or(0) {
                0 => visit(m, graph, state, stack, found),
                1 => {
                    let from = stack.iter().position(|s| s == m).unwrap_or(0);
                    let circle: Vec<String> = stack[from..]
                        .iter()
                        .chain([m])
                        .map(|s| s.join("::"))
                        .collect();
                    found.push(format!("import circle: {}", circle.join(" → ")));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            visit(n, &graph, &mut state, &mut Vec::new(), &mut problems);
        }
    }
    problems
}

#[test]
fn no_module_imports_a_layer_above_it_or_in_a_circle() {
    let mut problems = check_crate(&root().join("core/src"), CORE_LAYERS, &[]);
    problems.extend(check_crate(&root().join("src"), APP_LAYERS, CORE_REEXPORTS));
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_core_crate_depends_on_nothing_that_does_io() {
    let manifest = std::fs::read_to_string(root().join("core/Cargo.toml")).expect("core manifest");
    let deps: toml::Table = toml::from_str(&manifest).expect("core manifest parses");
    for section in ["dependencies", "dev-dependencies", "build-dependencies"] {
        let Some(table) = deps.get(section).and_then(|d| d.as_table()) else {
            continue;
        };
        for name in table.keys() {
            assert!(
                !IO_CRATES.contains(&name.as_str()),
                "core/Cargo.toml [{section}] has `{name}`, which does I/O"
            );
        }
    }
}

#[test]
fn the_checker_sees_an_upward_import_and_a_circle() {
    let dir = std::env::temp_dir().join(format!("capwalk-layers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("walking")).expect("temp dir");
    let write = |p: &str, s: &str| std::fs::write(dir.join(p), s).expect("write");
    write("lib.rs", "pub mod walking;\npub mod controller;\n");
    write("walking/mod.rs", "pub mod a;\npub mod b;\n");
    write(
        "walking/a.rs",
        "use super::b::X; // fine: crate::controller\nuse crate::{Side, rng::Rng};\n",
    );
    write("walking/b.rs", "use crate::controller::Z;\n");
    write(
        "controller.rs",
        "use crate::{walking::a::Y, side};\n#[cfg(test)]\nuse crate::app::W;\nuse crate::config::V;\n#[cfg(test)]\nmod tests {\n    use crate::app::U;\n}\n",
    );
    let problems = check_crate(&dir, CORE_LAYERS, &[]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        problems
            .iter()
            .any(|p| p.contains("`controller::Z`") && p.contains("above")),
        "{problems:?}"
    );
    assert!(
        problems.iter().any(|p| p.starts_with("import circle")),
        "{problems:?}"
    );
    assert_eq!(problems.len(), 2, "{problems:?}");
}
