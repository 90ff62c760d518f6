//! The module docs are true to the tree (issue 8, item 7): `src/lib.rs`, the architecture
//! map, lists every module of the library once and nothing else, `src/ipc/mod.rs` names
//! every module of `ipc`, and no module doc of the library or the tools announces as work to
//! come ("later", "TODO", "in a future ...") what the tree already has.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The `pub mod NAME;` declarations of a file, in order.
fn declared_modules(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .filter_map(|rest| rest.strip_suffix(';'))
        .map(|name| name.trim().to_string())
        .collect()
}

/// The file's module doc (its `//!` lines), joined.
fn module_doc(text: &str) -> String {
    text.lines()
        .filter_map(|l| l.trim_start().strip_prefix("//!"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// How often each name is the subject of a `* [`NAME`]:` bullet of the module doc.
fn bullet_entries(doc: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for line in doc.lines() {
        let Some(rest) = line.trim_start().strip_prefix("* [`") else {
            continue;
        };
        if let Some((name, after)) = rest.split_once("`]") {
            if after.starts_with(':') || after.starts_with(" (") {
                *out.entry(name.to_string()).or_insert(0) += 1;
            }
        }
    }
    out
}

#[test]
fn the_declaration_parser_sees_what_it_must() {
    let text =
        "//! * [`a`]: one.\n//! * [`b`] (and c): two.\npub mod a;\nmod hidden;\npub mod b;\n";
    assert_eq!(declared_modules(text), ["a", "b"]);
    let entries = bullet_entries(&module_doc(text));
    assert_eq!(entries.get("a"), Some(&1));
    assert_eq!(entries.get("b"), Some(&1));
    assert_eq!(entries.len(), 2);
}

#[test]
fn lib_rs_lists_every_module_once_and_only_modules() {
    let text = read(&root().join("src/lib.rs"));
    let declared = declared_modules(&text);
    assert!(
        declared.len() >= 10,
        "the parser found only {declared:?} in src/lib.rs"
    );
    let entries = bullet_entries(&module_doc(&text));
    let missing: Vec<_> = declared
        .iter()
        .filter(|m| !entries.contains_key(*m))
        .collect();
    assert!(
        missing.is_empty(),
        "src/lib.rs declares modules its module list does not describe: {missing:?}"
    );
    let twice: Vec<_> = entries.iter().filter(|(_, n)| **n > 1).collect();
    assert!(twice.is_empty(), "listed more than once: {twice:?}");
    let stale: Vec<_> = entries.keys().filter(|e| !declared.contains(*e)).collect();
    assert!(
        stale.is_empty(),
        "src/lib.rs lists modules that do not exist: {stale:?}"
    );
}

#[test]
fn ipc_mod_rs_names_every_ipc_module() {
    let text = read(&root().join("src/ipc/mod.rs"));
    let declared = declared_modules(&text);
    for expected in ["plant", "client", "fault_control", "services"] {
        assert!(
            declared.iter().any(|m| m == expected),
            "ipc has no module {expected}: {declared:?}"
        );
    }
    let doc = module_doc(&text);
    let missing: Vec<_> = declared
        .iter()
        .filter(|m| !doc.contains(&format!("[`{m}`]")))
        .collect();
    assert!(
        missing.is_empty(),
        "src/ipc/mod.rs does not name {missing:?} in its module doc"
    );
}

/// Every `.rs` file under `dir`, recursively, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Phrases that mark a module doc as describing work still to come. "later" alone is
/// ordinary English here ("later wake-ups", "the later event wins"), so only its
/// parenthetical forms count.
const UNFINISHED: &[&str] = &[
    "todo",
    "fixme",
    "(later",
    ", later,",
    "later)",
    "not yet implemented",
    "in the future",
    "in a future",
    "future issue",
    "to be written",
    "will be added",
];

fn unfinished_marks(doc: &str) -> Vec<&'static str> {
    let lower = doc.to_lowercase();
    UNFINISHED
        .iter()
        .copied()
        .filter(|p| lower.contains(p))
        .collect()
}

#[test]
fn the_unfinished_marks_are_recognised() {
    assert_eq!(
        unfinished_marks("offline simulation (and, later, the real-time server)"),
        [", later,"]
    );
    assert_eq!(unfinished_marks("TODO: the reader"), ["todo"]);
    assert!(unfinished_marks("absolute deadlines, so later wake-ups keep their phase").is_empty());
}

#[test]
fn no_module_doc_announces_what_exists_as_work_to_come() {
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    rust_files(&root().join("tools"), &mut files);
    assert!(files.len() > 20, "found only {} files", files.len());
    let bad: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let marks = unfinished_marks(&module_doc(&read(f)));
            (!marks.is_empty()).then(|| {
                format!(
                    "{}: {marks:?}",
                    f.strip_prefix(root()).unwrap_or(f).display()
                )
            })
        })
        .collect();
    assert!(
        bad.is_empty(),
        "module docs that speak of work to come: {bad:?}"
    );
}
