//! Facts the README states about the command line, checked against the built binary: the
//! subcommands `vocesc --help` lists are exactly the README's per-command sections
//! (`### vocesc NAME` under `## Commands`) and exactly the table of contents' entries for them,
//! and every link of the table of contents lands on a heading.

use std::collections::BTreeSet;
use std::path::Path;

use assert_cmd::Command;

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"))
        .expect("README.md is readable")
}

/// The subcommands of `vocesc --help`, in its order, without clap's own `help`.
fn help_commands() -> Vec<String> {
    let o = Command::cargo_bin("vocesc")
        .expect("the vocesc binary is built for its tests")
        .arg("--help")
        .output()
        .expect("vocesc runs");
    assert!(o.status.success(), "vocesc --help exits 0");
    let text = String::from_utf8(o.stdout).expect("help is UTF-8");
    let list = text
        .split_once("Commands:\n")
        .expect("vocesc --help has a Commands: list")
        .1;
    let commands: Vec<String> = list
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect();
    assert!(commands.len() >= 2, "parsed too few commands: {commands:?}");
    commands
}

/// Markdown headings outside code blocks: (level, text).
fn headings(md: &str) -> Vec<(usize, String)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for line in md.lines() {
        if line.starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let level = line.bytes().take_while(|&b| b == b'#').count();
        if (1..=6).contains(&level) && line.as_bytes().get(level) == Some(&b' ') {
            out.push((level, line[level + 1..].trim().to_string()));
        }
    }
    out
}

/// GitHub's anchor for a heading: lower case, punctuation other than `-` and `_` dropped,
/// spaces to `-`.
fn anchor(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, ' ' | '-' | '_'))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The per-command sections: `### vocesc NAME` between `## Commands` and the next `##`.
fn command_sections(md: &str) -> Vec<String> {
    let mut inside = false;
    let mut out = Vec::new();
    for (level, text) in headings(md) {
        if level == 2 {
            inside = text == "Commands";
        } else if inside && level == 3 {
            let name = text
                .strip_prefix("vocesc ")
                .unwrap_or_else(|| panic!("a section under Commands is not `vocesc NAME`: {text}"));
            out.push(name.to_string());
        }
    }
    out
}

/// The table of contents: the `- [text](#anchor)` lines under `## Contents`, as (text, anchor).
fn contents(md: &str) -> Vec<(String, String)> {
    let body = md
        .split_once("\n## Contents\n")
        .expect("README.md has a `## Contents` section")
        .1;
    let body = body.split("\n## ").next().unwrap();
    body.lines()
        .filter_map(|l| {
            let l = l.trim_start().strip_prefix("- [")?;
            let (text, rest) = l.split_once("](#")?;
            let (target, _) = rest.split_once(')')?;
            Some((text.replace('`', ""), target.to_string()))
        })
        .collect()
}

#[test]
fn every_subcommand_has_one_readme_section_and_one_contents_entry() {
    let md = readme();
    let help: BTreeSet<String> = help_commands().into_iter().collect();

    let sections = command_sections(&md);
    let section_set: BTreeSet<String> = sections.iter().cloned().collect();
    assert_eq!(
        sections.len(),
        section_set.len(),
        "a command has two sections: {sections:?}"
    );
    assert_eq!(
        help, section_set,
        "vocesc --help's subcommands (left) and README.md's `### vocesc NAME` sections (right)"
    );

    let listed: Vec<String> = contents(&md)
        .into_iter()
        .filter_map(|(text, _)| text.strip_prefix("vocesc ").map(str::to_string))
        .collect();
    assert_eq!(
        listed, sections,
        "the table of contents lists the command sections, once each and in their order"
    );
}

#[test]
fn every_contents_link_lands_on_a_heading() {
    let md = readme();
    let anchors: BTreeSet<String> = headings(&md).iter().map(|(_, t)| anchor(t)).collect();
    let toc = contents(&md);
    assert!(!toc.is_empty(), "the table of contents has entries");
    for (text, target) in toc {
        assert!(
            anchors.contains(&target),
            "contents entry {text:?} links to #{target}, which no heading of README.md has"
        );
    }
}
