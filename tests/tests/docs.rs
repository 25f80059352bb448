//! The commands the README and the guide show are commands the binaries take: every command
//! line of a shell block (and of the README's table) that starts one of the fleet's binaries
//! is parsed by that binary, up to `--help` appended to it, so a subcommand, a flag or a value
//! that the binary does not know fails here. What each command does is the other tests' job,
//! or its page says how it was measured.

use std::path::Path;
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

/// A command of the docs: where it is shown, the binary, its arguments.
#[derive(Debug)]
struct Shown {
    at: String,
    binary: &'static str,
    args: Vec<String>,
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
        if words[..dash].contains(&"--example") {
            return None;
        }
        let name = named("--bin").or(named("-p"))?;
        let bin = BINARIES.iter().find(|(b, _)| *b == name)?.0;
        return Some((
            bin,
            words[dash + 1..].iter().map(|w| w.to_string()).collect(),
        ));
    }
    let first = words.first()?.trim_start_matches("target/release/");
    let bin = BINARIES.iter().find(|(b, _)| *b == first)?.0;
    Some((bin, words[1..].iter().map(|w| w.to_string()).collect()))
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
    let mut push = |n: usize, line: &str| {
        if let Some((binary, args)) = command(line) {
            shown.push(Shown {
                at: format!("{name}:{n}"),
                binary,
                args,
            });
        }
    };
    let mut in_sh = false;
    let mut joined = String::new();
    for (n, line) in text.lines().enumerate() {
        let n = n + 1;
        if line.starts_with("```") {
            in_sh = !in_sh && (line == "```sh" || line == "```bash");
            continue;
        }
        if in_sh {
            if let Some(head) = line.strip_suffix('\\') {
                joined.push_str(head);
                continue;
            }
            joined.push_str(line);
            push(n, &joined);
            joined.clear();
        } else if line.starts_with('|') {
            for cell in line.split('|') {
                for code in cell.split('`').skip(1).step_by(2) {
                    push(n, code);
                }
            }
        }
    }
    shown
}

#[test]
fn every_command_the_docs_show_is_one_its_binary_takes() {
    let root = workspace_root();
    let mut files = vec![root.join("README.md")];
    let mut pages: Vec<_> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    pages.sort();
    files.extend(pages);
    let shown: Vec<Shown> = files.iter().flat_map(|f| shown_in(f)).collect();
    assert!(
        shown.len() >= 40,
        "only {} commands found: is the extraction broken?",
        shown.len()
    );
    let mut wrong = Vec::new();
    for s in &shown {
        let package = BINARIES
            .iter()
            .find(|(b, _)| *b == s.binary)
            .map_or(s.binary, |(_, p)| p);
        let out = Command::new(binary(package, s.binary))
            .args(&s.args)
            .arg("--help")
            .current_dir(&root)
            .output()
            .expect("the binary starts");
        if !out.status.success() {
            wrong.push(format!(
                "{}: {} {}\n  {}",
                s.at,
                s.binary,
                s.args.join(" "),
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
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
    assert_eq!(command("fleet run SCENARIO [--out DIR]"), None);
    assert_eq!(command("target/release/fleet run $S --no-sim"), None);
    assert_eq!(command("cargo build --release --bins"), None);
    assert_eq!(command("ros2 topic list"), None);
}
