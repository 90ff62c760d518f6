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
    let readme = std::fs::read_to_string("README.md").expect("README.md");
    for (name, type_name, size, fields) in layouts() {
        let heading = format!("#### {name} (`{type_name}`)");
        let at = readme
            .find(&heading)
            .unwrap_or_else(|| panic!("README has no section {heading}"));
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
        assert_eq!(rows, expect, "README table of {name}");
    }
}

/// Every feedback status flag, from the Rust constants.
fn status_flags() -> Vec<(&'static str, u32)> {
    use ehas_hil::wire::*;
    vec![
        ("FB_STALE_COMMAND", FB_STALE_COMMAND),
        ("FB_AT_RETRACT_STOP", FB_AT_RETRACT_STOP),
        ("FB_AT_EXTEND_STOP", FB_AT_EXTEND_STOP),
        ("FB_FAULT_ACTIVE", FB_FAULT_ACTIVE),
        ("FB_OVERRUN", FB_OVERRUN),
        ("FB_COMMAND_REJECTED", FB_COMMAND_REJECTED),
        ("FB_NO_COMMAND_YET", FB_NO_COMMAND_YET),
        ("FB_PLAYBACK", FB_PLAYBACK),
        ("FB_CAVITATION", FB_CAVITATION),
    ]
}

#[test]
fn status_flags_match_in_the_header_the_python_mirror_and_the_readme() {
    let header = std::fs::read_to_string("tools/ehas_hil_abi.h").expect("header");
    let py = std::fs::read_to_string("tools/ehas_hil_abi.py").expect("python mirror");
    let readme = std::fs::read_to_string("README.md").expect("README.md");
    let readme = readme.split_whitespace().collect::<Vec<_>>().join(" ");
    for (name, value) in status_flags() {
        assert!(value.is_power_of_two(), "{name}");
        let bit = value.trailing_zeros();
        let c_line = header
            .lines()
            .find(|l| l.split_whitespace().nth(1) == Some(&format!("EHAS_{name}")))
            .unwrap_or_else(|| panic!("header has no EHAS_{name}"));
        assert!(
            c_line.contains(&format!("(1u << {bit})")),
            "header: {c_line} is not bit {bit}"
        );
        assert!(
            py.lines()
                .any(|l| l.trim() == format!("{name} = 1 << {bit}")),
            "python mirror: no `{name} = 1 << {bit}`"
        );
        assert!(
            readme.contains(&format!("`{name}` {value}")),
            "README flag list: no `{name}` {value}"
        );
    }
}
