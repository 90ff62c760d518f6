//! The documentation stays walkable: every relative link in README.md and docs/*.md points to
//! a file that exists (and, with a `#fragment`, to a heading of that file, by GitHub's anchor
//! rule), and the front page links every file under docs/.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The Markdown files checked: README.md and every docs/*.md.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir("docs")
        .expect("docs/")
        .map(|e| e.expect("docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The text outside fenced code blocks (a `](` in a code sample is not a link).
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Link targets of inline links and images: the `x` of every `](x)`.
fn link_targets(text: &str) -> Vec<String> {
    let text = prose(text);
    let mut out = Vec::new();
    let mut rest = text.as_str();
    while let Some(at) = rest.find("](") {
        rest = &rest[at + 2..];
        if let Some(end) = rest.find(')') {
            let target = rest[..end].split_whitespace().next().unwrap_or("");
            out.push(target.to_string());
            rest = &rest[end..];
        }
    }
    out
}

/// GitHub's anchors of a file's headings: lower case, punctuation other than `-` and `_`
/// dropped, spaces to `-`, a repeated anchor suffixed `-1`, `-2`, ...
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    for line in prose(text).lines() {
        let Some(title) = line.strip_prefix('#') else {
            continue;
        };
        let title = title.trim_start_matches('#');
        if !title.starts_with(' ') {
            continue;
        }
        let slug: String = title
            .trim()
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let mut candidate = slug.clone();
        let mut n = 0;
        while seen.contains(&candidate) {
            n += 1;
            candidate = format!("{slug}-{n}");
        }
        seen.insert(candidate);
    }
    seen
}

/// Every broken relative link, as "file: target (why)".
fn broken_links(files: &[PathBuf]) -> Vec<String> {
    let mut broken = Vec::new();
    for file in files {
        let text = std::fs::read_to_string(file).expect("readable doc");
        let dir = file.parent().unwrap_or(Path::new(""));
        for target in link_targets(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (path, fragment) = match target.split_once('#') {
                Some((p, f)) => (p, Some(f)),
                None => (target.as_str(), None),
            };
            let resolved = if path.is_empty() {
                file.clone()
            } else {
                dir.join(path)
            };
            if !resolved.exists() {
                broken.push(format!(
                    "{}: {target} (no file {})",
                    file.display(),
                    resolved.display()
                ));
                continue;
            }
            if let Some(fragment) = fragment {
                let anchors = match std::fs::read_to_string(&resolved) {
                    Ok(t) => anchors(&t),
                    Err(_) => BTreeSet::new(),
                };
                if !anchors.contains(fragment) {
                    broken.push(format!(
                        "{}: {target} (no heading #{fragment} in {})",
                        file.display(),
                        resolved.display()
                    ));
                }
            }
        }
    }
    broken
}

#[test]
fn every_relative_link_resolves() {
    let files = doc_files();
    assert!(files.len() > 1, "docs/*.md found");
    let broken = broken_links(&files);
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn the_front_page_links_every_docs_file() {
    let readme = std::fs::read_to_string("README.md").expect("README.md");
    let linked: BTreeSet<String> = link_targets(&readme)
        .into_iter()
        .map(|t| t.split('#').next().unwrap_or("").to_string())
        .collect();
    let missing: Vec<String> = doc_files()
        .into_iter()
        .skip(1)
        .map(|p| p.display().to_string())
        .filter(|p| !linked.contains(p))
        .collect();
    assert!(missing.is_empty(), "README.md does not link {missing:?}");
}

#[test]
fn the_checker_sees_a_broken_link_and_a_wrong_anchor() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-docs-links-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let a = dir.join("a.md");
    let b = dir.join("b.md");
    std::fs::write(&b, "# B\n\n## Two words (`code`)\n").expect("write b");
    std::fs::write(
        &a,
        "[ok](b.md) [ok](b.md#two-words-code) [web](https://example.com/x)\n\
         ```\n[in code](nowhere.md)\n```\n\
         [gone](missing.md) [bad anchor](b.md#three)\n",
    )
    .expect("write a");
    let broken = broken_links(&[a]);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(broken.len(), 2, "{broken:?}");
    assert!(broken[0].contains("missing.md"), "{broken:?}");
    assert!(broken[1].contains("#three"), "{broken:?}");
}
