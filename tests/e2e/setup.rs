//! The repository sets itself up: every system file the build and the tests read belongs to a
//! Debian package that dev.sh installs, and no path in the project leaves the repository.
//!
//! Development machines keep what earlier sessions installed by hand, so a green run there can
//! hide a missing install step (libprotobuf-dev once went unnoticed exactly that way). These
//! tests make such a gap fail here instead of on a newcomer's fresh machine.

use std::collections::{BTreeSet, VecDeque};
use std::path::{Component, Path, PathBuf};
use std::process::Command;

/// The repository's root folder.
fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the repository")
        .to_path_buf()
}

/// Standard output of a command, or None when it fails or is missing.
fn output(program: &str, args: &[&str]) -> Option<String> {
    let output = Command::new(program).args(args).output().ok()?;
    output
        .status
        .success()
        .then(|| String::from_utf8_lossy(&output.stdout).trim().to_string())
}

/// Every package named in dev.sh's `…PACKAGES=(…)` arrays.
fn packages_dev_sh_installs() -> BTreeSet<String> {
    let script = std::fs::read_to_string(repository().join("dev.sh")).expect("read dev.sh");
    let mut packages = BTreeSet::new();
    for line in script.lines() {
        let Some((name, rest)) = line.split_once("=(") else {
            continue;
        };
        if !name.ends_with("PACKAGES") || !name.chars().all(|c| c.is_ascii_uppercase() || c == '_')
        {
            continue;
        }
        let list = rest.split(')').next().unwrap_or_default();
        packages.extend(list.split_whitespace().map(str::to_string));
    }
    assert!(
        packages.contains("libopencv-dev"),
        "dev.sh's package arrays were not found (parsed {packages:?})"
    );
    packages
}

/// The packages of an installed package's Depends and Pre-Depends (each alternative; version
/// constraints and architecture qualifiers dropped).
fn dependencies(package: &str) -> Vec<String> {
    let fields = output(
        "dpkg-query",
        &["-W", "-f=${Depends}, ${Pre-Depends}", package],
    )
    .unwrap_or_default();
    fields
        .split([',', '|'])
        .filter_map(|entry| entry.split_whitespace().next())
        .map(|name| name.split(':').next().unwrap_or(name).to_string())
        .filter(|name| !name.is_empty())
        .collect()
}

/// dev.sh's packages and everything they depend on, as installed on this machine.
fn installed_closure(roots: &BTreeSet<String>) -> BTreeSet<String> {
    let mut seen: BTreeSet<String> = roots.clone();
    let mut queue: VecDeque<String> = roots.iter().cloned().collect();
    while let Some(package) = queue.pop_front() {
        for dependency in dependencies(&package) {
            if seen.insert(dependency.clone()) {
                queue.push_back(dependency);
            }
        }
    }
    seen
}

/// The Debian package that owns `path` (after following links), or None.
fn owner(path: &Path) -> Option<String> {
    let resolved = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    for candidate in [path.to_path_buf(), resolved] {
        if let Some(line) = output("dpkg", &["-S", &candidate.to_string_lossy()]) {
            let package = line.split(':').next().unwrap_or_default().trim();
            if let Some(first) = package.split(',').next() {
                return Some(first.trim().to_string());
            }
        }
    }
    None
}

/// A program on the PATH, as a path.
fn program(name: &str) -> PathBuf {
    let found = output("sh", &["-c", &format!("command -v {name}")])
        .unwrap_or_else(|| panic!("{name} is not installed: run ./dev.sh test, which installs it"));
    PathBuf::from(found)
}

/// The system files the build and the tests read, each with what needs it.
fn system_files() -> Vec<(PathBuf, &'static str)> {
    let mut files = vec![
        (
            std::env::var_os("PROTOC")
                .map(PathBuf::from)
                .unwrap_or_else(|| program("protoc")),
            "protoc compiles the contract (proto/build.rs)",
        ),
        (
            PathBuf::from("/usr/include/google/protobuf/timestamp.proto"),
            "the contract imports protobuf's well-known types",
        ),
        (
            program("pkg-config"),
            "the opencv crate finds OpenCV with it",
        ),
        (
            PathBuf::from(
                output("pkg-config", &["--variable=pcfiledir", "opencv4"])
                    .expect("pkg-config knows opencv4 (libopencv-dev)"),
            )
            .join("opencv4.pc"),
            "the opencv crate's build script",
        ),
        (
            PathBuf::from(
                output("pkg-config", &["--variable=includedir", "opencv4"])
                    .expect("pkg-config knows opencv4 (libopencv-dev)"),
            )
            .join("opencv2/core.hpp"),
            "the opencv crate's binding generator parses OpenCV's headers",
        ),
        (
            std::env::var_os("CHROMIUM")
                .map(PathBuf::from)
                .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium")),
            "the browser tests drive headless Chromium",
        ),
        (program("node"), "the browser tests run on Node.js"),
        (
            program("npm"),
            "the browser tests install playwright-core with npm ci",
        ),
        (
            PathBuf::from("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"),
            "the browser screenshots' text font",
        ),
        (
            PathBuf::from(rovis_e2e::MOSQUITTO),
            "the MQTT tests run a real broker",
        ),
        (
            program("mosquitto_sub"),
            "the MQTT tests subscribe with a foreign client",
        ),
        (
            PathBuf::from("/usr/bin/python3"),
            "dev.sh builds the Python client into a venv of Debian's python3",
        ),
        (
            PathBuf::from(
                output(
                    "/usr/bin/python3",
                    &["-c", "import venv, ensurepip; print(ensurepip.__file__)"],
                )
                .expect("python3-venv's ensurepip"),
            ),
            "the venv gets pip from ensurepip (python3-venv)",
        ),
    ];
    // The opencv crate's binding generator loads libclang through clang-sys, which picks one
    // of these; each candidate must come from dev.sh so that whichever it picks does.
    let mut libclang = Vec::new();
    for folder in glob_dirs("/usr/lib", "llvm-")
        .into_iter()
        .map(|dir| dir.join("lib"))
    {
        libclang.extend(files_starting_with(&folder, "libclang"));
    }
    libclang.extend(files_starting_with(
        Path::new("/usr/lib/x86_64-linux-gnu"),
        "libclang",
    ));
    libclang.retain(|path| {
        let name = path.file_name().unwrap_or_default().to_string_lossy();
        name.contains(".so")
            && !name.starts_with("libclang_rt")
            && !name.starts_with("libclang-cpp")
    });
    assert!(
        !libclang.is_empty(),
        "no libclang shared library found: run ./dev.sh test, which installs libclang-dev"
    );
    files.extend(
        libclang
            .into_iter()
            .map(|path| (path, "the opencv crate's binding generator loads libclang")),
    );
    files
}

fn glob_dirs(parent: &str, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| {
            path.is_dir()
                && path
                    .file_name()
                    .is_some_and(|name| name.to_string_lossy().starts_with(prefix))
        })
        .collect()
}

fn files_starting_with(folder: &Path, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| {
            path.file_name()
                .is_some_and(|name| name.to_string_lossy().starts_with(prefix))
        })
        .collect()
}

#[test]
fn every_system_file_the_build_and_tests_read_comes_from_a_package_dev_sh_installs() {
    let listed = packages_dev_sh_installs();
    let closure = installed_closure(&listed);
    let mut problems = Vec::new();
    for (path, why) in system_files() {
        if !path.exists() {
            problems.push(format!(
                "{} is missing ({why}); ./dev.sh test installs it",
                path.display()
            ));
            continue;
        }
        match owner(&path) {
            None => problems.push(format!(
                "{} ({why}) belongs to no Debian package: it was installed by hand, so a fresh \
                 machine lacks it",
                path.display()
            )),
            Some(package) if !closure.contains(&package) => problems.push(format!(
                "{} ({why}) comes from Debian package '{package}', which dev.sh's package \
                 lists neither name nor pull in: add it to dev.sh",
                path.display()
            )),
            Some(_) => {}
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The paths written with `../` in a line, each as the text from its first `..` on.
fn relative_paths(line: &str) -> Vec<&str> {
    let mut paths = Vec::new();
    let mut rest = line;
    while let Some(start) = rest.find("../") {
        let tail = &rest[start..];
        let end = tail
            .find(|c: char| !(c.is_ascii_alphanumeric() || "._-/".contains(c)))
            .unwrap_or(tail.len());
        paths.push(&tail[..end]);
        rest = &tail[end.max(3)..];
    }
    paths
}

/// `base` joined with `relative`, `..` and `.` folded without touching the disk.
fn lexically_joined(base: &Path, relative: &str) -> PathBuf {
    let mut joined = PathBuf::new();
    for component in base.join(relative).components() {
        match component {
            Component::ParentDir => {
                joined.pop();
            }
            Component::CurDir => {}
            other => joined.push(other),
        }
    }
    joined
}

/// The nearest folder at or above `file`'s that holds a Cargo.toml or a package.json: where
/// `env!("CARGO_MANIFEST_DIR")` and npm scripts resolve paths from.
fn package_root(file: &Path) -> PathBuf {
    let mut folder = file.parent().map(Path::to_path_buf).unwrap_or_default();
    loop {
        if folder.join("Cargo.toml").exists() || folder.join("package.json").exists() {
            return folder;
        }
        if !folder.pop() {
            return repository();
        }
    }
}

#[test]
fn no_path_in_the_project_leaves_the_repository() {
    let root = repository();
    let tracked = output("git", &["-C", &root.to_string_lossy(), "ls-files"])
        .expect("git ls-files in the repository");
    let code = [
        ".rs", ".mjs", ".js", ".sh", ".toml", ".md", ".html", ".service", ".yaml",
    ];
    let mut escapes = Vec::new();
    for relative in tracked.lines() {
        let is_code = code.iter().any(|ending| relative.ends_with(ending))
            || relative == ".ci/run"
            || relative.ends_with("Containerfile");
        if !is_code || relative.ends_with("Cargo.lock") {
            continue;
        }
        let file = root.join(relative);
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        let bases = [
            file.parent().map(Path::to_path_buf).unwrap_or_default(),
            package_root(&file),
        ];
        for (number, line) in text.lines().enumerate() {
            for path in relative_paths(line) {
                let inside = bases
                    .iter()
                    .any(|base| lexically_joined(base, path).starts_with(&root));
                if !inside {
                    escapes.push(format!("{relative}:{}: {path}", number + 1));
                }
            }
        }
    }
    assert!(
        escapes.is_empty(),
        "these paths leave the repository, which a user's clone does not have (copy what is \
         needed into the repository instead):\n{}",
        escapes.join("\n")
    );
}

#[test]
fn the_path_check_catches_a_path_out_of_the_repository() {
    let root = repository();
    let vision = root.join("vision");
    assert_eq!(
        relative_paths(r#"join("../../outside/data/x.png") and "/../tests/data""#),
        vec!["../../outside/data/x.png", "../tests/data"]
    );
    assert!(!lexically_joined(&vision, "../../outside/data").starts_with(&root));
    assert!(lexically_joined(&vision, "../tests/data/opencv-samples").starts_with(&root));
}
