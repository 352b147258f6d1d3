//! Every `hisrig` command the README and the book show in a shell block is one
//! the binary takes: a concrete command line parses with the real parser, and a
//! synopsis (with `[...]` or `a|b` placeholders) names only subcommands and
//! options that exist. So a renamed flag fails here, not in a user's terminal.

use std::path::{Path, PathBuf};

use clap::CommandFactory;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            markdown_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "md") {
            out.push(p);
        }
    }
}

/// The `hisrig ...` command lines of the shell blocks of `text` (continuations
/// joined, comments cut), as (the line, its words after `hisrig`).
fn commands(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut pending = String::new();
    for line in text.lines() {
        let t = line.trim();
        if let Some(lang) = t.strip_prefix("```") {
            in_sh = !in_sh && (lang == "sh" || lang == "bash" || lang == "console");
            continue;
        }
        if !in_sh {
            continue;
        }
        let l = match t.split_once(" #") {
            Some((code, _)) => code.trim(),
            None => t,
        };
        if let Some(cont) = l.strip_suffix('\\') {
            pending.push_str(cont);
            pending.push(' ');
            continue;
        }
        let full = format!("{pending}{l}");
        pending.clear();
        // Each command of a `a && b` line, without redirections or `&`.
        for part in full.split("&&") {
            let part = part.trim().trim_end_matches('&').trim();
            let part = part.split(" > ").next().unwrap_or(part);
            let words: Vec<&str> = part.split_whitespace().collect();
            let rest = match words.as_slice() {
                ["hisrig", rest @ ..] => rest,
                ["cargo", "run", "--release", "--", rest @ ..] => rest,
                _ => continue,
            };
            out.push((
                part.to_string(),
                rest.iter().map(|w| w.to_string()).collect(),
            ));
        }
    }
    out
}

/// The (sub)command a synopsis names and the options it mentions.
fn check_synopsis(words: &[String]) -> Result<(), String> {
    let mut cmd = hisrig::cli::Cli::command();
    let mut i = 0;
    while i < words.len() {
        let w = &words[i];
        if w.starts_with('-') || w.starts_with('[') {
            break;
        }
        // A choice of subcommands (`ride|crosswind`) or a positional value.
        let name = w.split('|').next().unwrap_or(w);
        match cmd.find_subcommand(name) {
            Some(sub) => cmd = sub.clone(),
            None => break,
        }
        i += 1;
    }
    for w in &words[i..] {
        let w = w.trim_start_matches('[');
        let Some(flag) = w.strip_prefix("--") else {
            continue;
        };
        let flag = flag
            .split(['=', ']', ' '])
            .next()
            .unwrap_or(flag)
            .to_string();
        if flag == "help" {
            continue;
        }
        if !cmd
            .get_arguments()
            .any(|a| a.get_long() == Some(flag.as_str()))
        {
            return Err(format!("`{}` has no --{flag}", cmd.get_name()));
        }
    }
    Ok(())
}

#[test]
fn documented_commands_are_commands_the_binary_takes() {
    let root = root();
    let mut files = vec![root.join("README.md")];
    markdown_files(&root.join("docs/src"), &mut files);
    let mut checked = 0;
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (line, words) in commands(&text) {
            checked += 1;
            let synopsis = words
                .iter()
                .any(|w| w.contains('[') || w.contains('|') || w == "...");
            let r = if synopsis {
                check_synopsis(&words)
            } else {
                let argv = std::iter::once("hisrig".to_string()).chain(words.iter().cloned());
                hisrig::cli::Cli::try_parse_from_args(argv).map_err(|e| e.to_string())
            };
            if let Err(e) = r {
                bad.push(format!("{}: `{line}`: {e}", f.display()));
            }
        }
    }
    assert!(checked >= 20, "only {checked} documented commands found");
    assert!(
        bad.is_empty(),
        "documented commands the binary refuses:\n{}",
        bad.join("\n")
    );
}

/// The documented commands that need no file, device or port and take a second
/// as written, run as written: they must exit 0. (The others run in their own
/// tests: the sweep in `sweep_cli`, the report in `report_cli`, the HIL in
/// `hil_cli`, the HPU in `hpu_cli`, ...)
#[test]
fn the_quick_documented_commands_run_as_written() {
    let root = root();
    let mut files = vec![root.join("README.md")];
    markdown_files(&root.join("docs/src"), &mut files);
    let quick: [[&str; 2]; 2] = [["can", "busload"], ["vehicle", "modes"]];
    let mut ran = 0;
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (line, words) in commands(&text) {
            let synopsis = words
                .iter()
                .any(|w| w.contains('[') || w.contains('|') || w == "...");
            let is_quick = quick
                .iter()
                .any(|q| words.len() >= 2 && words[0] == q[0] && words[1] == q[1]);
            // A command naming a file of the reader's own is not runnable here.
            let names_a_file = words
                .iter()
                .any(|w| w.ends_with(".toml") || w.ends_with(".csv"));
            if synopsis || !is_quick || names_a_file {
                continue;
            }
            let o = std::process::Command::new(env!("CARGO_BIN_EXE_hisrig"))
                .args(&words)
                .output()
                .unwrap();
            assert!(
                o.status.success(),
                "{}: `{line}` exited {:?}: {}",
                f.display(),
                o.status.code(),
                String::from_utf8_lossy(&o.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 3, "only {ran} quick documented commands ran");
}
