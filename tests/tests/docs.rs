//! The commands the README and the guide show are commands the binaries take, and each is
//! one a test runs or one whose page says how it was measured.
//!
//! Every command line of a shell block (and of a table cell in backticks) that starts one of
//! the fleet's binaries is parsed by that binary, up to `--help` appended to it, so a
//! subcommand, a flag or a value that the binary does not know fails here. Beyond that, a
//! command of a guide page says who runs it, in a comment of its shell block (on the line
//! before it, or after it on its line), and this file holds it to that:
//!
//! - `# run by tests/tests/docs.rs`: run here, as written, in a folder that has the
//!   workspace's `scenarios/` and `maps/`, and it must succeed;
//! - `# run by <test file>`: that file exists and uses each of the command's flags and the
//!   workspace files it names (the test runs it on its own sockets and folders);
//! - `# measured …`: a benchmark whose page states the machine and the build profile.
//!
//! A command of the README's table is one that a guide page shows, and is held there.

use std::path::{Path, PathBuf};
use std::process::Command;

use tests::{binary, workspace_root};

/// The fleet's binaries, by the name a command line starts with, and their packages.
const BINARIES: [(&str, &str); 6] = [
    ("fleet", "fleet"),
    ("planner", "planner"),
    ("simulator", "simulator"),
    ("obstacle-tracker", "obstacle-tracker"),
    ("robot-agent", "robot-agent"),
    ("fleet-bus", "cli"),
];

/// Who runs a command, as its shell block says.
#[derive(Clone, Debug, PartialEq)]
enum Said {
    /// Nothing said.
    Nothing,
    /// `# run by <file>`.
    RunBy(String),
    /// `# measured …`.
    Measured,
}

/// What a comment of a shell block says about who runs the commands after it.
fn said(comment: &str) -> Option<Said> {
    let comment = comment.trim().trim_start_matches('#').trim();
    if let Some(rest) = comment.strip_prefix("run by ") {
        let file = rest
            .split([' ', ',', ';'])
            .next()?
            .trim_end_matches(['.', ':']);
        return Some(Said::RunBy(file.to_string()));
    }
    comment.starts_with("measured").then_some(Said::Measured)
}

/// The workspace's examples a command line may start, and their packages.
const EXAMPLES: [(&str, &str); 2] = [
    ("circle_obstacle", "obstacle-tracker"),
    ("unicycle_base", "simulator"),
];

/// A command of the docs: where it is shown, the binary, its arguments, whether it is in a
/// table, and who runs it.
#[derive(Debug)]
struct Shown {
    at: String,
    binary: &'static str,
    args: Vec<String>,
    table: bool,
    said: Said,
}

/// The binary and arguments of one shell line, when it starts a fleet binary with concrete
/// arguments (a synopsis with `[`, `|` or `...`, or a line with shell variables, is not one).
fn command(line: &str) -> Option<(&'static str, Vec<String>)> {
    let line = line.split(" #").next()?.trim().trim_end_matches('&').trim();
    if ["[", "|", "...", "…", "$", "<", ">", "`"]
        .iter()
        .any(|c| line.contains(c))
    {
        return None;
    }
    let mut words: Vec<&str> = line.split_whitespace().collect();
    // Leading environment assignments.
    while words
        .first()
        .is_some_and(|w| w.contains('=') && !w.starts_with('-'))
    {
        words.remove(0);
    }
    // `cargo run [--release] -p PKG [--bin NAME] -- ARGS` runs PKG's (or NAME's) binary.
    if words.first() == Some(&"cargo") && words.get(1) == Some(&"run") {
        let dash = words.iter().position(|w| *w == "--")?;
        let named = |flag: &str| {
            words[..dash]
                .windows(2)
                .find(|w| w[0] == flag)
                .map(|w| w[1])
        };
        let bin = match named("--example") {
            Some(name) => EXAMPLES.iter().find(|(e, _)| *e == name)?.0,
            None => {
                let name = named("--bin").or(named("-p"))?;
                BINARIES.iter().find(|(b, _)| *b == name)?.0
            }
        };
        return Some((
            bin,
            words[dash + 1..].iter().map(|w| w.to_string()).collect(),
        ));
    }
    let first = words.first()?;
    let bin = match first.strip_prefix("target/release/examples/") {
        Some(name) => EXAMPLES.iter().find(|(e, _)| *e == name)?.0,
        None => {
            let name = first.trim_start_matches("target/release/");
            BINARIES.iter().find(|(b, _)| *b == name)?.0
        }
    };
    Some((bin, words[1..].iter().map(|w| w.to_string()).collect()))
}

/// A shell variable set on a line of its own: `NAME=value` or `NAME="value"`.
fn assignment(line: &str) -> Option<(String, String)> {
    let line = line.split(" #").next()?.trim();
    let (name, value) = line.split_once('=')?;
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_uppercase() || c == '_') {
        return None;
    }
    let quoted = value.starts_with('"') && value.ends_with('"') && value.len() >= 2;
    let value = if quoted {
        &value[1..value.len() - 1]
    } else {
        value
    };
    let plain = quoted || !value.contains(char::is_whitespace);
    (plain && !value.contains('$')).then(|| (name.to_string(), value.to_string()))
}

/// Every command of the shell blocks of `file` (lines ending in `\` joined), and of its
/// table cells in backticks.
fn shown_in(file: &Path) -> Vec<Shown> {
    let text = std::fs::read_to_string(file).expect("readable doc");
    let name = file
        .strip_prefix(workspace_root())
        .unwrap_or(file)
        .display()
        .to_string();
    let mut shown = Vec::new();
    let mut push = |n: usize, line: &str, table: bool, said: Said| {
        if let Some((binary, args)) = command(line) {
            // A bare binary's name in a table is a name, not a command.
            if table && args.is_empty() {
                return;
            }
            let said = line
                .split_once(" #")
                .and_then(|(_, c)| self::said(c))
                .unwrap_or(said);
            shown.push(Shown {
                at: format!("{name}:{n}"),
                binary,
                args,
                table,
                said,
            });
        }
    };
    let mut in_sh = false;
    let mut joined = String::new();
    let mut block = Said::Nothing;
    // The block's shell variables (`S=scenarios/x.toml`), longest name first when replaced.
    let mut vars: Vec<(String, String)> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let n = n + 1;
        if line.starts_with("```") {
            in_sh = !in_sh && (line == "```sh" || line == "```bash");
            block = Said::Nothing;
            vars.clear();
            continue;
        }
        if in_sh {
            if let Some((name, value)) = assignment(line) {
                vars.push((format!("${name}"), value));
                vars.sort_by_key(|(name, _)| std::cmp::Reverse(name.len()));
                continue;
            }
            if line.trim_start().starts_with('#') {
                if let Some(s) = said(line) {
                    block = s;
                }
                continue;
            }
            if let Some(head) = line.strip_suffix('\\') {
                joined.push_str(head);
                continue;
            }
            joined.push_str(line);
            for (name, value) in &vars {
                joined = joined.replace(name.as_str(), value);
            }
            push(n, &joined, false, block.clone());
            joined.clear();
        } else if line.starts_with('|') {
            for cell in line.split('|') {
                for code in cell.split('`').skip(1).step_by(2) {
                    push(n, code, true, Said::Nothing);
                }
            }
        }
    }
    shown
}

/// The README and the guide's pages, in that order.
fn doc_files() -> Vec<PathBuf> {
    let root = workspace_root();
    let mut files = vec![root.join("README.md")];
    let mut pages: Vec<_> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    pages.sort();
    files.extend(pages);
    files
}

/// Every command the docs show.
fn all_shown() -> Vec<Shown> {
    let shown: Vec<Shown> = doc_files().iter().flat_map(|f| shown_in(f)).collect();
    assert!(
        shown.len() >= 40,
        "only {} commands found: is the extraction broken?",
        shown.len()
    );
    shown
}

/// The path of a command's binary or example.
fn binary_of(s: &Shown) -> PathBuf {
    if let Some((name, package)) = EXAMPLES.iter().find(|(e, _)| *e == s.binary) {
        return tests::example(package, name);
    }
    let package = BINARIES
        .iter()
        .find(|(b, _)| *b == s.binary)
        .map_or(s.binary, |(_, p)| p);
    binary(package, s.binary)
}

/// Runs `s` with `extra` appended, in `dir`: why it failed, if it did.
fn failure(s: &Shown, extra: &[&str], dir: &Path) -> Option<String> {
    let out = Command::new(binary_of(s))
        .args(&s.args)
        .args(extra)
        .current_dir(dir)
        .output()
        .expect("the binary starts");
    (!out.status.success()).then(|| {
        format!(
            "{}: {} {}\n  {}",
            s.at,
            s.binary,
            s.args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )
    })
}

#[test]
fn every_command_the_docs_show_is_one_its_binary_takes() {
    let root = workspace_root();
    let shown = all_shown();
    let mut wrong = Vec::new();
    for s in &shown {
        wrong.extend(failure(s, &["--help"], &root));
    }
    eprintln!("{} commands of the docs checked", shown.len());
    assert!(
        wrong.is_empty(),
        "{} of {} commands are not what the binaries take:\n{}",
        wrong.len(),
        shown.len(),
        wrong.join("\n")
    );
}

/// Why `s`, attributed to a test file, is not what that file runs: the file is missing, or
/// a flag of the command or a workspace file it names does not occur in it.
fn not_run_by(s: &Shown, file: &str) -> Option<String> {
    let root = workspace_root();
    let Ok(mut text) = std::fs::read_to_string(root.join(file)) else {
        return Some(format!("no test file {file}"));
    };
    if file == "tests/tests/docs.rs" {
        // Run here as written.
        return None;
    }
    // The system tests' shared helpers (their hub arguments, the launcher's flags).
    for helper in ["tests/src/lib.rs", "tests/src/launcher.rs"] {
        text.push_str(&std::fs::read_to_string(root.join(helper)).unwrap_or_default());
    }
    let missing: Vec<&str> = s
        .args
        .iter()
        .filter_map(|a| {
            if a.starts_with("--") {
                let flag = a.split('=').next().unwrap_or(a);
                (!text.contains(&format!("\"{flag}"))).then_some(flag)
            } else {
                let named = Path::new(a);
                let in_repo = root.join(named).is_file();
                let name = named.file_name()?.to_str()?;
                (in_repo && !text.contains(name)).then_some(a.as_str())
            }
        })
        .collect();
    (!missing.is_empty()).then(|| format!("{file} does not use {}", missing.join(" ")))
}

#[test]
fn every_command_of_the_guide_is_run_by_a_test_or_measured() {
    let shown = all_shown();
    let on_pages: Vec<&Shown> = shown
        .iter()
        .filter(|s| !s.table && !s.at.starts_with("README.md"))
        .collect();
    let mut wrong = Vec::new();
    for s in &shown {
        let what = format!("{}: {} {}", s.at, s.binary, s.args.join(" "));
        if s.at.starts_with("README.md") {
            // The README's commands are the guide's.
            if !on_pages
                .iter()
                .any(|p| p.binary == s.binary && p.args == s.args)
            {
                wrong.push(format!("{what}\n  not shown by a guide page"));
            }
            continue;
        }
        if s.table {
            continue;
        }
        let page = s.at.split(':').next().unwrap_or_default();
        match &s.said {
            Said::Nothing => wrong.push(format!(
                "{what}\n  says neither `# run by <test>` nor `# measured`"
            )),
            Said::RunBy(file) => {
                if let Some(why) = not_run_by(s, file) {
                    wrong.push(format!("{what}\n  {why}"));
                }
            }
            Said::Measured => {
                let text = std::fs::read_to_string(workspace_root().join(page)).expect("page");
                if !(text.contains("2-core") && text.contains("release")) {
                    wrong.push(format!(
                        "{what}\n  measured, but {page} does not say on what (2-core, release)"
                    ));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} commands of the docs are not held by a test:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

#[test]
fn the_commands_the_guide_gives_to_this_file_run_as_written() {
    let root = workspace_root();
    let here: Vec<Shown> = all_shown()
        .into_iter()
        .filter(|s| s.said == Said::RunBy("tests/tests/docs.rs".into()))
        .collect();
    assert!(!here.is_empty(), "the guide gives this file no command");
    // A folder like a checkout's: the scenarios and maps, nothing written yet.
    let dir = tests::TempDir::new("docs-run");
    for shared in ["scenarios", "maps"] {
        std::os::unix::fs::symlink(root.join(shared), dir.0.join(shared)).expect("symlink");
    }
    let mut wrong = Vec::new();
    for s in &here {
        wrong.extend(failure(s, &[], &dir.0));
    }
    eprintln!("{} commands of the guide run as written", here.len());
    assert!(wrong.is_empty(), "failed as written:\n{}", wrong.join("\n"));
}

#[test]
fn a_block_comment_says_who_runs_the_commands_after_it() {
    assert_eq!(
        said("# run by tests/tests/two_hosts.rs, on its own sockets"),
        Some(Said::RunBy("tests/tests/two_hosts.rs".into()))
    );
    assert_eq!(
        said("# measured on the machine below"),
        Some(Said::Measured)
    );
    assert_eq!(said("# the sensors' router"), None);
}

#[test]
fn the_extraction_finds_commands_and_leaves_out_synopses() {
    assert_eq!(
        command("target/release/fleet run scenarios/x.toml --record   # records"),
        Some((
            "fleet",
            vec!["run".into(), "scenarios/x.toml".into(), "--record".into()]
        ))
    );
    assert_eq!(
        command("RUST_LOG=debug cargo run --release -p planner -- serve --scenario s.toml &"),
        Some((
            "planner",
            vec!["serve".into(), "--scenario".into(), "s.toml".into()]
        ))
    );
    assert_eq!(
        command("cargo run -p cli --bin fleet-bus -- listen-tracks"),
        Some(("fleet-bus", vec!["listen-tracks".into()]))
    );
    assert_eq!(
        command("target/release/examples/unicycle_base --robot r1"),
        Some(("unicycle_base", vec!["--robot".into(), "r1".into()]))
    );
    assert_eq!(
        assignment("E=\"--namespace site\"   # one namespace"),
        Some(("E".into(), "--namespace site".into()))
    );
    assert_eq!(assignment("RUST_LOG=debug fleet run x.toml"), None);
    assert_eq!(command("fleet run SCENARIO [--out DIR]"), None);
    assert_eq!(command("target/release/fleet run $S --no-sim"), None);
    assert_eq!(command("cargo build --release --bins"), None);
    assert_eq!(command("ros2 topic list"), None);
}
