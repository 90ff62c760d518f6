//! The command line does not change by accident: `ehas-hil --help` and every subcommand's
//! `--help` equal the texts checked in under `tests/golden/cli-help/` (captured from the
//! binary before the subcommands moved to `src/cli/`). A deliberate change of a flag or its
//! help updates the file: run with `EHAS_BLESS_HELP=1` to rewrite them, and review the diff.

use std::path::Path;
use std::process::Command;

const PLANT: &str = env!("CARGO_BIN_EXE_ehas-hil");

const SUBCOMMANDS: &[&str] = &[
    "simulate",
    "validate",
    "run",
    "inspect",
    "export",
    "bridge",
    "faults",
    "replay",
    "soak",
    "demo",
    "controller",
    "config",
    "latency",
    "scope",
];

/// Nested subcommands whose help is checked too (file `<a>-<b>.txt`).
const NESTED: &[[&str; 2]] = &[["latency", "plot"]];

fn help(args: &[&str]) -> String {
    let out = Command::new(PLANT)
        .args(args)
        .arg("--help")
        .env("COLUMNS", "100")
        .output()
        .expect("run ehas-hil");
    assert!(out.status.success(), "{args:?} --help: {:?}", out.status);
    String::from_utf8(out.stdout).expect("utf-8 help")
}

#[test]
fn every_help_text_equals_the_golden_one() {
    let dir = Path::new("tests/golden/cli-help");
    let bless = std::env::var_os("EHAS_BLESS_HELP").is_some();
    let mut cases: Vec<(String, Vec<&str>)> = vec![("top".to_string(), vec![])];
    cases.extend(SUBCOMMANDS.iter().map(|s| (s.to_string(), vec![*s])));
    cases.extend(
        NESTED
            .iter()
            .map(|[a, b]| (format!("{a}-{b}"), vec![*a, *b])),
    );
    let mut differ = Vec::new();
    for (name, args) in &cases {
        let got = help(args);
        let path = dir.join(format!("{name}.txt"));
        if bless {
            std::fs::write(&path, &got).expect("write golden help");
            continue;
        }
        let want =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if got != want {
            differ.push(format!("{name}:\n--- golden\n{want}\n--- now\n{got}"));
        }
    }
    assert!(differ.is_empty(), "help changed:\n{}", differ.join("\n"));
}

#[test]
fn the_top_level_help_lists_every_subcommand() {
    let top = help(&[]);
    for s in SUBCOMMANDS {
        assert!(
            top.lines()
                .any(|l| l.trim_start().starts_with(&format!("{s} "))),
            "{s} missing from:\n{top}"
        );
    }
}
