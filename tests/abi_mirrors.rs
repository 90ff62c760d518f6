//! The C header and the Python ctypes mirror agree with the Rust payload layouts.

use std::process::Command;

use ehas_hil::wire::layouts;

/// `Struct type_name size field offset ctype` lines from the Rust definitions.
fn rust_lines() -> Vec<String> {
    let mut v = Vec::new();
    for (name, type_name, size, fields) in layouts() {
        for f in fields {
            v.push(format!(
                "{name} {type_name} {size} {} {} {}",
                f.name, f.offset, f.c_type
            ));
        }
    }
    v
}

#[test]
fn python_ctypes_mirror_matches() {
    let out = Command::new("python3")
        .arg("tools/ehas_hil_abi.py")
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let py: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect();
    assert_eq!(py, rust_lines());
}

#[test]
fn c_header_matches() {
    // generate a C program that prints the same lines from the header
    let mut src = String::from(
        "#include <stdio.h>\n#include <stddef.h>\n#include \"ehas_hil_abi.h\"\nint main(void){\n",
    );
    for (name, type_name, _size, fields) in layouts() {
        let c = format!("ehas_{}", name.to_lowercase());
        let tn_macro = format!("EHAS_{}_TYPE_NAME", name.to_uppercase());
        for f in fields {
            src.push_str(&format!(
                "printf(\"{name} %s %zu {} %zu {}\\n\", {tn_macro}, sizeof({c}), offsetof({c}, {}));\n",
                f.name, f.c_type, f.name
            ));
            // the field's C type must be the documented one
            src.push_str(&format!(
                "{{ {c} x; {} *p = &x.{}; (void)p; }}\n",
                f.c_type, f.name
            ));
        }
        let _ = type_name;
    }
    src.push_str("return 0;}\n");
    let dir = std::env::temp_dir().join(format!("ehas-abi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let c_path = dir.join("abi.c");
    let exe = dir.join("abi");
    std::fs::write(&c_path, src).expect("write");
    let cc = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Werror", "-Itools", "-o"])
        .arg(&exe)
        .arg(&c_path)
        .output()
        .expect("a C compiler (cc) runs");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let out = Command::new(&exe).output().expect("run");
    let c: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            // reorder "Name tn size field offset ctype" from printf's "Name tn size field offset ctype"
            l.to_string()
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(c, rust_lines());
}

#[test]
fn readme_tables_match() {
    let readme = std::fs::read_to_string("docs/abi.md").expect("docs/abi.md");
    for (name, type_name, size, fields) in layouts() {
        let heading = format!("#### {name} (`{type_name}`)");
        let at = readme
            .find(&heading)
            .unwrap_or_else(|| panic!("docs/abi.md has no section {heading}"));
        let section = &readme[at + heading.len()..];
        let section = &section[..section
            .find("\n#### ")
            .or_else(|| section.find("\n### "))
            .unwrap_or(section.len())];
        assert!(
            section.contains(&format!("{size} bytes")),
            "{name}: size {size} not stated"
        );
        let rows: Vec<(usize, String, String)> = section
            .lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| offset"))
            .filter_map(|l| {
                let c: Vec<&str> = l.split('|').map(str::trim).collect();
                Some((
                    c.get(1)?.parse().ok()?,
                    c.get(2)?.to_string(),
                    c.get(3)?.to_string(),
                ))
            })
            .collect();
        let expect: Vec<(usize, String, String)> = fields
            .iter()
            .map(|f| {
                let t = match f.c_type {
                    "uint32_t" => "u32",
                    "uint64_t" => "u64",
                    _ => "f64",
                };
                (f.offset, t.to_string(), f.name.to_string())
            })
            .collect();
        assert_eq!(rows, expect, "docs/abi.md table of {name}");
    }
}

/// `(name, value)` of every feedback flag a mirror text defines, found by `parse`.
fn flags_in(text: &str, parse: impl Fn(&str) -> Option<(String, u32)>) -> Vec<(String, u32)> {
    let mut v: Vec<(String, u32)> = text.lines().filter_map(parse).collect();
    v.sort();
    v
}

#[test]
fn feedback_flags_match_in_every_mirror() {
    let mut rust: Vec<(String, u32)> = ehas_hil::wire::FEEDBACK_FLAGS
        .iter()
        .map(|(n, v)| (n.to_string(), *v))
        .collect();
    rust.sort();
    let shift = |s: &str| -> Option<u32> { s.trim().parse::<u32>().ok().map(|b| 1u32 << b) };
    let py = std::fs::read_to_string("tools/ehas_hil_abi.py").expect("python mirror");
    let py = flags_in(&py, |l| {
        let (name, rest) = l.split_once(" = 1 << ")?;
        if !name.starts_with("FB_") {
            return None;
        }
        Some((name.to_string(), shift(rest.split('#').next()?)?))
    });
    assert_eq!(py, rust, "tools/ehas_hil_abi.py");
    let h = std::fs::read_to_string("tools/ehas_hil_abi.h").expect("C header");
    let h = flags_in(&h, |l| {
        let rest = l.strip_prefix("#define EHAS_FB_")?;
        let (name, value) = rest.split_once(char::is_whitespace)?;
        let bit = value.trim().strip_prefix("(1u << ")?.split(')').next()?;
        Some((format!("FB_{name}"), shift(bit)?))
    });
    assert_eq!(h, rust, "tools/ehas_hil_abi.h");
    // docs/abi.md: "Feedback status flags: `FB_STALE_COMMAND` 1, ..." up to "Command flags"
    let readme = std::fs::read_to_string("docs/abi.md").expect("docs/abi.md");
    let at = readme
        .find("Feedback status flags:")
        .expect("docs/abi.md lists the feedback flags");
    let para = &readme[at..];
    let para = &para[..para.find("Command flags").unwrap_or(para.len())];
    let mut md: Vec<(String, u32)> = para
        .split('`')
        .collect::<Vec<_>>()
        .windows(2)
        .filter(|w| w[0].starts_with("FB_"))
        .filter_map(|w| {
            let value = w[1]
                .trim_start()
                .split(|c: char| !c.is_ascii_digit())
                .next()?;
            Some((w[0].to_string(), value.parse().ok()?))
        })
        .collect();
    md.sort();
    assert_eq!(md, rust, "docs/abi.md's feedback flag list");
}
