//! The layering of lib.rs's rule, checked: each top-level module uses only the modules before
//! it in [`LAYERS`] (and `state`, the composition root), which also rules out any cycle. A
//! new top-level module must be placed in the list, so where it belongs is decided once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The top-level modules from the bottom up.
const LAYERS: &[&str] = &[
    "store",
    "error",
    "config",
    "runtime",
    "model",
    "mqtt",
    "convert",
    "cameras",
    "containers",
    "segmentation",
    "scene",
    "stereo",
    "inspection",
    "simulation",
    "audit",
    "grpc",
    "http",
    "opcua",
    "server",
];

/// Every module may name AppState: it holds every registry and every domain call takes it.
const COMPOSITION_ROOT: &str = "state";

/// Files that are only test code.
fn is_test_file(path: &Path) -> bool {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    name == "tests.rs"
        || name.ends_with("_tests.rs")
        || path.components().any(|c| c.as_os_str() == "tests")
}

fn rust_files(folder: &Path, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in entries.filter_map(Result::ok) {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, files);
        } else if path.extension().is_some_and(|ext| ext == "rs") {
            files.push(path);
        }
    }
}

/// The code of a file without comments and without `#[cfg(test)]` items.
fn production_code(text: &str) -> String {
    let mut code = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("//") {
            continue;
        }
        if trimmed.starts_with("#[cfg(test)]") {
            // Skip the item that follows: up to the end of its braces, or its `;`.
            let mut depth = 0usize;
            let mut opened = false;
            for next in lines.by_ref() {
                for c in next.chars() {
                    match c {
                        '{' => {
                            depth += 1;
                            opened = true;
                        }
                        '}' => depth = depth.saturating_sub(1),
                        _ => {}
                    }
                }
                if (opened && depth == 0) || (!opened && next.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        code.push_str(line);
        code.push('\n');
    }
    code
}

/// The top-level modules a piece of code names through `crate::`.
fn named_modules(code: &str) -> Vec<String> {
    let mut names = Vec::new();
    let identifier = |text: &str| -> String {
        text.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        let preceded_by_identifier = rest[..at]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_');
        rest = &rest[at + "crate::".len()..];
        if preceded_by_identifier {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // use crate::{a, b::c, d::{e, f}}: the names at the group's own depth.
            let mut depth = 0usize;
            let mut expecting_name = true;
            for (index, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => expecting_name = true,
                    c if expecting_name && depth == 0 && (c.is_ascii_alphabetic() || c == '_') => {
                        names.push(identifier(&group[index..]));
                        expecting_name = false;
                    }
                    _ => {}
                }
            }
        } else {
            let name = identifier(rest);
            if !name.is_empty() {
                names.push(name);
            }
        }
    }
    names
}

/// The top-level module a file below `src/` belongs to (`cameras` for `cameras/mod.rs`).
fn top_module(relative: &Path) -> String {
    relative
        .components()
        .next()
        .map(|first| {
            first
                .as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_string()
        })
        .unwrap_or_default()
}

/// For each top-level module, the modules it names and one file that names each.
fn dependencies() -> BTreeMap<String, BTreeMap<String, PathBuf>> {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&source, &mut files);
    let mut graph: BTreeMap<String, BTreeMap<String, PathBuf>> = BTreeMap::new();
    for file in files {
        let relative = file.strip_prefix(&source).expect("below src").to_path_buf();
        let top = top_module(&relative);
        if matches!(top.as_str(), "lib" | "main" | "architecture") || is_test_file(&relative) {
            continue;
        }
        let text = std::fs::read_to_string(&file).expect("read a source file");
        let entry = graph.entry(top.clone()).or_default();
        for name in named_modules(&production_code(&text)) {
            if name != top && name != "self" && name != "super" {
                entry.entry(name).or_insert_with(|| relative.clone());
            }
        }
    }
    graph
}

#[test]
fn every_module_uses_only_the_layers_below_it() {
    let graph = dependencies();
    let rank = |name: &str| LAYERS.iter().position(|layer| *layer == name);
    let mut problems = Vec::new();
    for module in graph.keys() {
        if module != COMPOSITION_ROOT && rank(module).is_none() {
            problems.push(format!(
                "top-level module `{module}` is not placed in architecture.rs's LAYERS (nor in \
                 lib.rs's rule): decide which layer it belongs to"
            ));
        }
    }
    for (module, used) in &graph {
        if module == COMPOSITION_ROOT {
            continue;
        }
        let Some(own) = rank(module) else { continue };
        for (dependency, file) in used {
            if dependency == COMPOSITION_ROOT || !graph.contains_key(dependency) {
                continue;
            }
            match rank(dependency) {
                Some(theirs) if theirs < own => {}
                _ => problems.push(format!(
                    "`{module}` uses `{dependency}` ({}), which is not below it",
                    file.display()
                )),
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The folders (and files) that may build protobuf messages: the conversions and the adapters.
const MESSAGE_BUILDERS: &[&str] = &["convert", "grpc", "http", "opcua", "mqtt"];

/// The protobuf messages a piece of code builds: `pb::Name {` struct literals and
/// `pb::Name::default()`, but not a function's return type (`-> pb::Name {`) nor an impl.
fn message_literals(code: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = code;
    let mut before = String::new();
    while let Some(at) = rest.find("pb::") {
        before.push_str(&rest[..at]);
        rest = &rest[at + "pb::".len()..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        let after = rest[name.len()..].trim_start();
        let starts_upper = name.chars().next().is_some_and(|c| c.is_ascii_uppercase());
        let context = before.trim_end();
        let in_signature = context.ends_with("->") || context.ends_with("for");
        if starts_upper
            && !in_signature
            && (after.starts_with('{') || after.starts_with("::default()"))
        {
            found.push(name.clone());
        }
        before.push_str("pb::");
        before.push_str(&name);
        rest = &rest[name.len()..];
    }
    found
}

#[test]
fn protobuf_messages_are_built_only_in_convert_and_the_adapters() {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&source, &mut files);
    let mut problems = Vec::new();
    for file in files {
        let relative = file.strip_prefix(&source).expect("below src");
        let top = top_module(relative);
        if MESSAGE_BUILDERS.contains(&top.as_str())
            || top == "architecture"
            || is_test_file(relative)
        {
            continue;
        }
        let text = std::fs::read_to_string(&file).expect("read a source file");
        for name in message_literals(&production_code(&text)) {
            problems.push(format!(
                "{} builds pb::{name}: build messages in convert/ (a function named for what it \
                 answers) and call it",
                relative.display()
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_literal_checker_tells_building_from_naming() {
    let code = "fn a() -> pb::Frame {\n    pb::Frame { sequence: 1 }\n}\n\
                impl From<X> for pb::Rect {}\nlet b = pb::Image::default();\n\
                let c: pb::Eye = pb::Eye::Left;\nfn d(x: &pb::Point2) {}\n";
    assert_eq!(message_literals(code), vec!["Frame", "Image"]);
}

#[test]
fn the_checker_reads_paths_groups_and_skips_tests_and_comments() {
    let code = production_code(
        "use crate::cameras::Eye;\nuse crate::{convert, error::ServiceError, model::{a, b}};\n\
         // crate::server in a comment\nfn f() { crate::store::x(); my_crate::http::y(); }\n\
         #[cfg(test)]\nmod tests {\n    use crate::grpc;\n}\n",
    );
    assert_eq!(
        named_modules(&code),
        vec!["cameras", "convert", "error", "model", "store"]
    );
}
