//! `docs/usage.md` holds every command's `--help` as the binaries print it,
//! each between `<!-- help: COMMAND -->` and `<!-- end help -->`, so the
//! reference cannot drift from the program: this test fails when a block
//! differs from what `COMMAND --help` prints, or when a subcommand has no
//! block. `SPPM_BLESS_USAGE=1 cargo test --release --test usage` writes
//! the blocks again (and still fails if a subcommand has none, which is
//! for a person to place).

use sppm_tests::procs;
use std::process::Command;

const OPEN: &str = "<!-- help: ";
const CLOSE: &str = "<!-- end help -->";

/// The help of `command` ("sppm render", "sppm-worker", ...).
fn help(command: &str) -> String {
    let mut words = command.split_whitespace();
    let mut c: Command = match words.next() {
        Some("sppm") => procs::sppm(),
        Some("sppm-worker") => procs::sppm_worker(),
        other => panic!("docs/usage.md names an unknown program {other:?}"),
    };
    let o = c.args(words).arg("--help").output().unwrap();
    assert!(o.status.success(), "{command} --help failed");
    String::from_utf8(o.stdout).unwrap()
}

/// The block of each marker, as (command, the text between the fences,
/// the byte range of that text).
fn blocks(doc: &str) -> Vec<(String, String, std::ops::Range<usize>)> {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(i) = doc[at..].find(OPEN) {
        let start = at + i + OPEN.len();
        let end_name = start + doc[start..].find(" -->").expect("a marker's -->");
        let name = doc[start..end_name].to_string();
        let fence = end_name + doc[end_name..].find("```text\n").expect("a ```text fence") + 8;
        let close = fence + doc[fence..].find(CLOSE).expect("its end marker");
        let body_end = fence + doc[fence..close].rfind("```").expect("the closing fence");
        out.push((name, doc[fence..body_end].to_string(), fence..body_end));
        at = close;
    }
    out
}

/// The subcommands a command's help lists (its `Commands:` section), but
/// `help`.
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect()
}

#[test]
fn the_usage_page_is_the_programs_help() {
    let path = procs::repo().join("docs/usage.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let found = blocks(&doc);
    let bless = std::env::var_os("SPPM_BLESS_USAGE").is_some();
    let mut new = doc.clone();
    let mut stale = Vec::new();
    // From the last, so that the earlier ranges stay where they are.
    for (name, text, range) in found.iter().rev() {
        let now = help(name);
        if *text != now {
            stale.push(name.clone());
            new.replace_range(range.clone(), &now);
        }
    }
    if bless && !stale.is_empty() {
        std::fs::write(&path, &new).unwrap();
    }
    // Every command and subcommand has its block.
    let named: Vec<&str> = found.iter().map(|b| b.0.as_str()).collect();
    let mut want = vec!["sppm".to_string(), "sppm-worker".to_string()];
    for sub in subcommands(&help("sppm")) {
        let cmd = format!("sppm {sub}");
        want.extend(
            subcommands(&help(&cmd))
                .iter()
                .map(|s| format!("{cmd} {s}")),
        );
        want.push(cmd);
    }
    let missing: Vec<&String> = want
        .iter()
        .filter(|w| !named.contains(&w.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/usage.md has no help block for {missing:?}"
    );
    assert!(
        bless || stale.is_empty(),
        "docs/usage.md differs from --help for {stale:?}: run SPPM_BLESS_USAGE=1 cargo test --release --test usage"
    );
}
