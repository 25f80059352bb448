//! The house rules a reader can hold the code to, counted from the sources: no function of
//! the crates over [`MAX_FN_LINES`] lines from its `fn` line to its closing brace (comments
//! and blank lines included; the functions of `#[cfg(test)]` modules and of the system tests
//! in `tests/tests` aside), and no binary's source (`src/main.rs`, `src/bin/*.rs`) over
//! [`MAX_MAIN_LINES`] lines: a binary is a thin main over its library.
//!
//! Clippy's `too_many_lines` counts code lines only; this counts as a reader scrolls.

use std::path::{Path, PathBuf};

/// The longest a function may be, in lines.
const MAX_FN_LINES: usize = 100;

/// The longest a binary's source may be, in lines.
const MAX_MAIN_LINES: usize = 150;

/// The workspace this file is in (from its own build, not the library's).
fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The workspace's crates: every folder beside `Cargo.toml` that has one of its own.
fn crates(root: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(root)
        .expect("workspace root")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("Cargo.toml").is_file() && p.join("src").is_dir())
        .collect();
    out.sort();
    out
}

/// The `.rs` files under `dir`, but for a crate's `tests` folder (its integration tests, the
/// system tests of `tests/tests`) and build output.
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.filter_map(Result::ok) {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if path.is_dir() {
            let integration = name == "tests" && dir.join("Cargo.toml").is_file();
            if name != "target" && !integration {
                sources(&path, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

fn indent(line: &str) -> usize {
    line.len() - line.trim_start().len()
}

/// Whether `line` starts a function item: `fn`, after the qualifiers it may have.
fn starts_fn(line: &str) -> bool {
    let mut rest = line.trim_start();
    for qualifier in [
        "pub(crate) ",
        "pub(super) ",
        "pub ",
        "const ",
        "async ",
        "unsafe ",
    ] {
        rest = rest.strip_prefix(qualifier).unwrap_or(rest);
    }
    rest.starts_with("fn ")
}

/// The line (index) that closes the item opened at `start`: the next `}` at its indentation.
fn closing(lines: &[&str], start: usize) -> Option<usize> {
    let at = indent(lines[start]);
    (start + 1..lines.len()).find(|&i| {
        let l = lines[i];
        indent(l) == at && l.trim_start().starts_with('}')
    })
}

/// The functions of `text` longer than [`MAX_FN_LINES`], outside `#[cfg(test)]` modules:
/// (first line, lines, name).
fn long_functions(text: &str) -> Vec<(usize, usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut long = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.trim() == "#[cfg(test)]" {
            // The item it marks (a module, a function): skipped whole.
            let item = (i + 1..lines.len()).find(|&k| !lines[k].trim_start().starts_with("#["));
            match item.filter(|&k| lines[k].trim_end().ends_with('{')) {
                Some(k) => i = closing(&lines, k).unwrap_or(lines.len()) + 1,
                None => i += 1,
            }
            continue;
        }
        if !starts_fn(line) {
            i += 1;
            continue;
        }
        // The signature ends with the body's `{`, or with `;` (a declaration).
        let Some(open) = (i..lines.len()).find(|&k| {
            let l = lines[k].trim_end();
            l.ends_with('{') || l.ends_with(';') || l.ends_with('}')
        }) else {
            break;
        };
        let l = lines[open].trim_end();
        if l.ends_with(';') || (l.ends_with('}') && open == i) {
            i = open + 1;
            continue;
        }
        let end = closing(&lines, i).unwrap_or(lines.len() - 1);
        let n = end - i + 1;
        if n > MAX_FN_LINES {
            let name = line
                .split("fn ")
                .nth(1)
                .and_then(|r| r.split(['(', '<']).next())
                .unwrap_or("?")
                .to_owned();
            long.push((i + 1, n, name));
        }
        i = open + 1;
    }
    long
}

#[test]
fn no_function_is_longer_than_a_hundred_lines() {
    let root = workspace_root();
    let mut files = Vec::new();
    for krate in crates(&root) {
        sources(&krate, &mut files);
    }
    assert!(files.len() > 50, "the crates' sources: {}", files.len());
    let mut long = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).expect("source");
        for (line, n, name) in long_functions(&text) {
            let file = file.strip_prefix(&root).unwrap_or(file).display();
            long.push(format!("{file}:{line} `{name}`: {n} lines"));
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FN_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn every_binary_is_a_thin_main() {
    let root = workspace_root();
    let mut mains = Vec::new();
    for krate in crates(&root) {
        let src = krate.join("src");
        mains.push(src.join("main.rs"));
        if let Ok(bins) = std::fs::read_dir(src.join("bin")) {
            mains.extend(bins.filter_map(Result::ok).map(|e| e.path()));
        }
    }
    let mains: Vec<PathBuf> = mains.into_iter().filter(|p| p.is_file()).collect();
    assert!(mains.len() >= 6, "the binaries: {mains:?}");
    let fat: Vec<String> = mains
        .iter()
        .filter_map(|m| {
            let n = std::fs::read_to_string(m).expect("source").lines().count();
            (n > MAX_MAIN_LINES).then(|| format!("{}: {n} lines", m.display()))
        })
        .collect();
    assert!(
        fat.is_empty(),
        "binaries over {MAX_MAIN_LINES} lines: {fat:?}"
    );
}

#[test]
fn the_count_finds_a_long_function_and_skips_tests() {
    let body = "    let x = 1;\n".repeat(MAX_FN_LINES);
    let long = format!("pub fn long(a: u32) -> u32 {{\n{body}}}\n");
    let short = "fn short() {\n    1;\n}\nfn one() { 1 }\ntrait T {\n    fn declared(&self);\n}\n";
    let tested = format!("#[cfg(test)]\nmod tests {{\n    fn also_long() {{\n{body}    }}\n}}\n");
    let found = long_functions(&format!("{short}{long}{tested}"));
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].1, MAX_FN_LINES + 2);
    assert_eq!(found[0].2, "long");
    assert!(long_functions(&format!("{short}{tested}")).is_empty());
}
