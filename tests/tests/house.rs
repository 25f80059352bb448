//! The house rules a reader can hold the code to, counted from the sources: no function of
//! the crates over [`MAX_FN_LINES`] lines from its `fn` line to its closing brace (comments
//! and blank lines included; the functions of `#[cfg(test)]` modules and of the system tests
//! in `tests/tests` aside), no binary's source (`src/main.rs`, `src/bin/*.rs`) over
//! [`MAX_MAIN_LINES`] lines (a binary is a thin main over its library), no source file over
//! [`MAX_FILE_CODE_LINES`] lines of code, and no import circle between the files of a crate.
//!
//! Clippy's `too_many_lines` counts code lines only; this counts as a reader scrolls.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The longest a function may be, in lines.
const MAX_FN_LINES: usize = 100;

/// The longest a binary's source may be, in lines.
const MAX_MAIN_LINES: usize = 150;

/// The most lines of code a source file may have: neither blank nor comment, outside
/// `#[cfg(test)]` items.
const MAX_FILE_CODE_LINES: usize = 800;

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

/// For each line of a file, whether it is outside the `#[cfg(test)]` items (a module, a
/// function, a `mod x;` declaration: each skipped whole, its attribute included).
fn outside_tests(lines: &[&str]) -> Vec<bool> {
    let mut kept = vec![true; lines.len()];
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim() != "#[cfg(test)]" {
            i += 1;
            continue;
        }
        let item = (i + 1..lines.len()).find(|&k| !lines[k].trim_start().starts_with("#["));
        let end = match item {
            Some(k) if lines[k].trim_end().ends_with('{') => {
                closing(lines, k).unwrap_or(lines.len() - 1)
            }
            Some(k) => k,
            None => lines.len() - 1,
        };
        kept[i..=end].iter_mut().for_each(|k| *k = false);
        i = end + 1;
    }
    kept
}

/// The functions of `text` longer than [`MAX_FN_LINES`], outside `#[cfg(test)]` modules:
/// (first line, lines, name).
fn long_functions(text: &str) -> Vec<(usize, usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let kept = outside_tests(&lines);
    let mut long = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if !kept[i] || !starts_fn(line) {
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

/// The lines of code of `text`: neither blank nor a comment, outside `#[cfg(test)]` items.
fn code_lines(text: &str) -> Vec<&str> {
    let lines: Vec<&str> = text.lines().collect();
    let kept = outside_tests(&lines);
    lines
        .into_iter()
        .zip(kept)
        .filter(|(l, k)| *k && !l.trim().is_empty() && !l.trim_start().starts_with("//"))
        .map(|(l, _)| l)
        .collect()
}

#[test]
fn no_file_is_longer_than_eight_hundred_lines_of_code() {
    let root = workspace_root();
    let mut files = Vec::new();
    for krate in crates(&root) {
        sources(&krate, &mut files);
    }
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let text = std::fs::read_to_string(f).expect("source");
            let n = code_lines(&text).len();
            let f = f.strip_prefix(&root).unwrap_or(f).display();
            (n > MAX_FILE_CODE_LINES).then(|| format!("{f}: {n} lines of code"))
        })
        .collect();
    assert!(
        long.is_empty(),
        "files over {MAX_FILE_CODE_LINES} lines of code:\n{}",
        long.join("\n")
    );
}

/// One crate's module files: the module path of each (`[]` for `lib.rs`, `["driver"]` for
/// `driver/mod.rs` or `driver.rs`), the binary's (`main.rs` and the modules it declares,
/// under `"main"` first) apart from the library's, and test-only modules left out.
fn module_files(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut files = Vec::new();
    sources(src, &mut files);
    let binary_mods: BTreeSet<String> = std::fs::read_to_string(src.join("main.rs"))
        .map(|t| declared_mods(&t).0)
        .unwrap_or_default();
    let mut modules = BTreeMap::new();
    for file in files {
        let Ok(rel) = file.strip_prefix(src) else {
            continue;
        };
        if rel.starts_with("bin") {
            continue;
        }
        let mut path: Vec<String> = rel
            .with_extension("")
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        if matches!(path.last().map(String::as_str), Some("mod" | "lib")) {
            path.pop();
        }
        if path.first().is_some_and(|m| binary_mods.contains(m)) || path == ["main"] {
            if path == ["main"] {
                path.clear();
            }
            path.insert(0, "main".to_owned());
        }
        modules.insert(path, file);
    }
    // Modules declared under `#[cfg(test)]`, and what is below them, are tests.
    let tests: Vec<Vec<String>> = modules
        .iter()
        .flat_map(|(path, file)| {
            let text = std::fs::read_to_string(file).unwrap_or_default();
            declared_mods(&text).1.into_iter().map(move |m| {
                let mut p = path.clone();
                p.push(m);
                p
            })
        })
        .collect();
    modules.retain(|p, _| !tests.iter().any(|t| p.starts_with(t)));
    modules
}

/// The modules `text` declares (`mod x;`), and those of them declared under `#[cfg(test)]`.
fn declared_mods(text: &str) -> (BTreeSet<String>, BTreeSet<String>) {
    let lines: Vec<&str> = text.lines().collect();
    let kept = outside_tests(&lines);
    let (mut all, mut tests) = (BTreeSet::new(), BTreeSet::new());
    for (line, kept) in lines.iter().zip(kept) {
        let l = line.trim();
        let l = l
            .split_once("mod ")
            .filter(|(v, _)| v.is_empty() || v.starts_with("pub"));
        if let Some(name) = l.and_then(|(_, n)| n.strip_suffix(';')) {
            all.insert(name.to_owned());
            if !kept {
                tests.insert(name.to_owned());
            }
        }
    }
    (all, tests)
}

/// The paths `code` names from its own crate: each `use` (braces expanded) and each path in
/// the rest of the code that starts with `crate::`, `super::` or `self::`, made absolute from
/// `module` (the file's module path; `children`: the modules it declares). Re-exports (`pub
/// use`, `pub(crate) use`) are the module's face, not what it depends on, and are left out.
fn named_paths(code: &[&str], module: &[String], children: &BTreeSet<String>) -> Vec<Vec<String>> {
    let mut paths = Vec::new();
    let mut rest = String::new();
    let mut statement: Option<(bool, String)> = None;
    for line in code {
        let l = line.trim();
        if statement.is_none() {
            if let Some(tree) = l.strip_prefix("use ") {
                statement = Some((true, tree.to_owned()));
            } else if l.starts_with("pub use ") || (l.starts_with("pub(") && l.contains(") use ")) {
                statement = Some((false, String::new()));
            } else {
                rest.push_str(line);
                rest.push('\n');
                continue;
            }
        } else if let Some((_, text)) = statement.as_mut() {
            text.push_str(l);
        }
        // A statement's last line ends it, whether it was read (a `use`) or not (a re-export).
        if l.ends_with(';')
            && let Some((true, tree)) = statement.take()
        {
            expand(tree.trim_end_matches(';'), &[], &mut paths);
        }
    }
    for word in ["crate::", "super::", "self::"] {
        for (i, _) in rest.match_indices(word) {
            let before = rest[..i].chars().next_back();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let path: String = rest[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            paths.push(path.split("::").map(str::to_owned).collect());
        }
    }
    paths
        .into_iter()
        .filter_map(|p| absolute(p, module, children))
        .collect()
}

/// The paths of a `use` tree (`a::{b, c::{d, self}}`), each after `prefix`.
fn expand(tree: &str, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        let mut path = prefix.to_vec();
        let name = tree.split(" as ").next().unwrap_or(tree);
        path.extend(
            name.split("::")
                .map(|s| s.trim().to_owned())
                .filter(|s| !s.is_empty()),
        );
        path.retain(|s| s != "self");
        out.push(path);
        return;
    };
    let mut base = prefix.to_vec();
    base.extend(
        tree[..open]
            .split("::")
            .map(|s| s.trim().to_owned())
            .filter(|s| !s.is_empty()),
    );
    let inner = tree[open + 1..].trim_end().trim_end_matches('}');
    let (mut depth, mut from) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                expand(&inner[from..i], &base, out);
                from = i + 1;
            }
            _ => {}
        }
    }
    if !inner[from..].trim().is_empty() {
        expand(&inner[from..], &base, out);
    }
}

/// `path` as named from `module`, made absolute (from the crate root, the binary's under
/// `"main"`); `None` for a path into another crate.
fn absolute(
    path: Vec<String>,
    module: &[String],
    children: &BTreeSet<String>,
) -> Option<Vec<String>> {
    let binary = module.first().is_some_and(|m| m == "main");
    let (mut base, skip) = match path.first()?.as_str() {
        "crate" if binary => (vec!["main".to_owned()], 1),
        "crate" => (Vec::new(), 1),
        "self" => (module.to_vec(), 1),
        "super" => {
            let ups = path.iter().take_while(|s| *s == "super").count();
            (module[..module.len().checked_sub(ups)?].to_vec(), ups)
        }
        name if children.contains(name) => (module.to_vec(), 0),
        _ => return None,
    };
    base.extend(path.into_iter().skip(skip));
    Some(base)
}

/// The file of the module `path` names: the longest prefix of it that is a module file.
fn file_of<'a>(
    path: &[String],
    modules: &'a BTreeMap<Vec<String>, PathBuf>,
) -> Option<&'a PathBuf> {
    (0..=path.len()).rev().find_map(|n| modules.get(&path[..n]))
}

/// The import arrows between the files of the crate at `src`: file → the files it names.
fn imports(src: &Path) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let modules = module_files(src);
    let mut arrows = BTreeMap::new();
    for (module, file) in &modules {
        let text = std::fs::read_to_string(file).expect("source");
        let children = declared_mods(&text).0;
        let to: BTreeSet<PathBuf> = named_paths(&code_lines(&text), module, &children)
            .iter()
            .filter_map(|p| file_of(p, &modules))
            .filter(|f| *f != file)
            .cloned()
            .collect();
        arrows.insert(file.clone(), to);
    }
    arrows
}

/// A circle of `arrows`, if there is one: the files on it, in order.
fn circle(arrows: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Option<Vec<PathBuf>> {
    // Depth first; a file met again while on the stack closes a circle.
    fn visit<'a>(
        at: &'a PathBuf,
        arrows: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        stack: &mut Vec<&'a PathBuf>,
        done: &mut BTreeSet<&'a PathBuf>,
    ) -> Option<Vec<PathBuf>> {
        if let Some(i) = stack.iter().position(|f| *f == at) {
            return Some(stack[i..].iter().map(|f| (*f).clone()).collect());
        }
        if !done.insert(at) {
            return None;
        }
        stack.push(at);
        for next in arrows.get(at).into_iter().flatten() {
            if let Some(found) = visit(next, arrows, stack, done) {
                return Some(found);
            }
        }
        stack.pop();
        None
    }
    let mut done = BTreeSet::new();
    arrows
        .keys()
        .find_map(|f| visit(f, arrows, &mut Vec::new(), &mut done))
}

#[test]
fn no_file_imports_a_file_that_imports_it_back() {
    let root = workspace_root();
    let mut found = Vec::new();
    let mut arrows_seen = 0;
    for krate in crates(&root) {
        let arrows = imports(&krate.join("src"));
        arrows_seen += arrows.values().map(BTreeSet::len).sum::<usize>();
        if let Some(files) = circle(&arrows) {
            let names: Vec<String> = files
                .iter()
                .map(|f| f.strip_prefix(&root).unwrap_or(f).display().to_string())
                .collect();
            found.push(names.join(" -> "));
        }
    }
    assert!(arrows_seen > 100, "the import arrows found: {arrows_seen}");
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_import_check_finds_a_circle_through_use_super_and_a_path() {
    let src = std::env::temp_dir().join(format!("house-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&src);
    std::fs::create_dir_all(src.join("a")).expect("temp dir");
    let write = |p: &str, t: &str| std::fs::write(src.join(p), t).expect("write");
    write(
        "lib.rs",
        "mod a;\nmod b;\npub use a::X;\npub struct Root;\n",
    );
    write("a/mod.rs", "mod inner;\npub struct X;\n");
    write(
        "a/inner.rs",
        "use super::X;\nfn f() -> crate::b::Y { todo!() }\n",
    );
    write(
        "b.rs",
        "use crate::a::{X, self};\npub struct Y;\n#[cfg(test)]\nmod tests {\n    use crate::Root;\n}\n",
    );
    let arrows = imports(&src);
    let names = |f: &PathBuf| f.strip_prefix(&src).expect("inside").display().to_string();
    let of = |f: &str| arrows[&src.join(f)].iter().map(names).collect::<Vec<_>>();
    assert_eq!(
        of("lib.rs"),
        Vec::<String>::new(),
        "a re-export is no import"
    );
    assert_eq!(of("a/inner.rs"), ["a/mod.rs", "b.rs"]);
    assert_eq!(
        of("b.rs"),
        ["a/mod.rs"],
        "a test module's imports are left out"
    );
    assert!(circle(&arrows).is_none());
    write(
        "a/mod.rs",
        "mod inner;\npub struct X;\nfn g(_: self::inner::Z) {}\n",
    );
    let arrows = imports(&src);
    let found = circle(&arrows).expect("a/mod.rs -> a/inner.rs -> a/mod.rs");
    assert_eq!(found.len(), 2, "{found:?}");
    let _ = std::fs::remove_dir_all(&src);
}
