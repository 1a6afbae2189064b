//! The documentation holds: every relative link in README.md and docs/ leads to a file (and a
//! heading, when it names one), and every `rovis` command (read from `rovis --help`) and every
//! HTTP route (read from the served /v1/openapi.json, which is built from the route table) is
//! documented somewhere under docs/.

use std::path::{Path, PathBuf};

use rovis_e2e::{TestServer, binary, config_with, synthetic_camera};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// README.md, SECURITY.md, CHANGELOG.md and every Markdown file under docs/.
fn documents() -> Vec<PathBuf> {
    fn walk(folder: &Path, found: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(folder).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, found);
            } else if path.extension().is_some_and(|extension| extension == "md") {
                found.push(path);
            }
        }
    }
    let mut found: Vec<PathBuf> = ["README.md", "SECURITY.md", "CHANGELOG.md"]
        .iter()
        .map(|name| root().join(name))
        .collect();
    walk(&root().join("docs"), &mut found);
    found.sort();
    found
}

/// The text outside code blocks.
fn prose(text: &str) -> String {
    let mut inside = false;
    text.lines()
        .filter(|line| {
            if line.trim_start().starts_with("```") {
                inside = !inside;
                return false;
            }
            !inside
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The targets of the Markdown links `[text](target)` and images in `text`.
fn link_targets(text: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("](") {
        rest = &rest[at + 2..];
        if let Some(end) = rest.find(')') {
            let target = rest[..end].split_whitespace().next().unwrap_or("");
            targets.push(target.to_owned());
            rest = &rest[end..];
        }
    }
    targets
}

/// GitHub's anchor of a heading: lowercase, punctuation dropped, spaces as dashes.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

fn anchors(text: &str) -> Vec<String> {
    prose(text)
        .lines()
        .filter_map(|line| line.strip_prefix('#'))
        .map(|heading| anchor(heading.trim_start_matches('#')))
        .collect()
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for document in documents() {
        let text = std::fs::read_to_string(&document).unwrap();
        for target in link_targets(&prose(&text)) {
            if target.contains("://") || target.starts_with("mailto:") || target.is_empty() {
                continue;
            }
            checked += 1;
            let (file, heading) = target.split_once('#').unwrap_or((&target, ""));
            let path = if file.is_empty() {
                document.clone()
            } else {
                document.parent().unwrap().join(file)
            };
            let shown = document.strip_prefix(root()).unwrap_or(&document).display();
            if !path.exists() {
                broken.push(format!("{shown}: {target} (no such file)"));
            } else if !heading.is_empty()
                && path.extension().is_some_and(|extension| extension == "md")
                && !anchors(&std::fs::read_to_string(&path).unwrap()).contains(&heading.into())
            {
                broken.push(format!("{shown}: {target} (no such heading)"));
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} links found: is the parser broken?"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

/// Everything under docs/, as one text.
fn docs_text() -> String {
    documents()
        .iter()
        .filter(|path| path.starts_with(root().join("docs")))
        .map(|path| std::fs::read_to_string(path).unwrap())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The subcommands a `--help` lists under "Commands:" (but `help`).
fn commands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|line| !line.starts_with("Commands:"))
        .skip(1)
        .take_while(|line| line.starts_with("  "))
        .filter_map(|line| line.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_owned)
        .collect()
}

fn help(arguments: &[&str]) -> String {
    let output = std::process::Command::new(binary("rovis"))
        .args(arguments)
        .arg("--help")
        .output()
        .expect("run rovis --help");
    assert!(output.status.success(), "rovis {arguments:?} --help");
    String::from_utf8(output.stdout).unwrap()
}

#[test]
fn every_rovis_command_is_documented_under_docs() {
    let docs = docs_text();
    let top = commands(&help(&[]));
    assert!(top.len() > 10, "rovis --help lists commands: {top:?}");
    let mut missing = Vec::new();
    for command in &top {
        let nested = commands(&help(&[command]));
        let names: Vec<String> = if nested.is_empty() {
            vec![format!("rovis {command}")]
        } else {
            nested
                .iter()
                .map(|sub| format!("rovis {command} {sub}"))
                .collect()
        };
        missing.extend(
            names
                .into_iter()
                .filter(|name| !docs.contains(name.as_str())),
        );
    }
    assert!(
        missing.is_empty(),
        "commands no page under docs/ mentions:\n{}",
        missing.join("\n")
    );
}

/// Whether a path the docs write (`/v1/tasks/{task}/results`, or with values:
/// `localhost:8080/v1/results/9/thumbnail.jpg`) is `route`: the same parts, a parameter of the
/// route taking anything.
fn names_route(written: &str, route: &str) -> bool {
    let (written, route): (Vec<&str>, Vec<&str>) =
        (written.split('/').collect(), route.split('/').collect());
    written.len() == route.len()
        && written
            .iter()
            .zip(&route)
            .all(|(word, part)| word == part || part.starts_with('{'))
}

/// The paths the docs write: words from `/v1/` on (after a host, without a query), or starting
/// with `/`.
fn written_paths(docs: &str) -> Vec<&str> {
    docs.split(|c: char| c.is_whitespace() || "`()|,\"'<>".contains(c))
        .filter_map(|word| match word.find("/v1/") {
            Some(at) => Some(&word[at..]),
            None => word.starts_with('/').then_some(word),
        })
        .map(|path| {
            path.split('?')
                .next()
                .unwrap_or(path)
                .trim_end_matches(['.', ':', ';'])
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_http_route_is_documented_under_docs() {
    let server = TestServer::start(config_with(vec![synthetic_camera("bumblebee")])).await;
    let document = server.get_json("/v1/openapi.json").await;
    server.stop().await;
    let docs = docs_text();
    let written = written_paths(&docs);
    let paths = document["paths"].as_object().unwrap();
    assert!(paths.len() > 30, "{} routes", paths.len());
    let missing: Vec<&String> = paths
        .keys()
        .filter(|route| !written.iter().any(|path| names_route(path, route)))
        .collect();
    assert!(
        missing.is_empty(),
        "routes no page under docs/ mentions:\n{missing:#?}"
    );
}
