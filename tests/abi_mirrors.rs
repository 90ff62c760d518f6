//! The C header, the Python ctypes mirror and the tables of docs/abi.md are the ones
//! `ehas_hil::wire::layout` generates from the Rust definitions, and what a C compiler and
//! ctypes make of them agrees with those definitions.
//!
//! `EHAS_BLESS_ABI=1 cargo test --test abi_mirrors` rewrites the three files; without it, any
//! difference fails.

mod common;

use std::path::Path;
use std::process::Command;

use ehas_hil::wire::layout::{
    c_header, c_struct_name, constants, layouts, mirror_lines, python_mirror, services,
    with_doc_sections, Element,
};

fn bless() -> bool {
    std::env::var_os("EHAS_BLESS_ABI").is_some_and(|v| v == "1")
}

/// Asserts `path` holds `expected` (or writes it, when blessing), naming the first line that
/// differs.
fn check_generated(path: &str, expected: &str) {
    if bless() {
        std::fs::write(path, expected).unwrap_or_else(|e| panic!("writing {path}: {e}"));
        return;
    }
    let actual = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {path}: {e}"));
    if actual == expected {
        return;
    }
    let (n, a, e) = actual
        .lines()
        .zip(expected.lines())
        .enumerate()
        .find(|(_, (a, e))| a != e)
        .map(|(i, (a, e))| (i + 1, a.to_string(), e.to_string()))
        .unwrap_or_else(|| {
            let n = actual.lines().count().min(expected.lines().count()) + 1;
            (n, "(end or longer)".into(), "(end or longer)".into())
        });
    panic!(
        "{path} is not what src/wire/layout.rs generates (line {n}):\n  file:      {a}\n  generated: {e}\n\
         rewrite it with EHAS_BLESS_ABI=1 cargo test --test abi_mirrors"
    );
}

#[test]
fn the_c_header_is_generated_from_the_table() {
    check_generated("tools/ehas_hil_abi.h", &c_header());
}

#[test]
fn the_python_mirror_is_generated_from_the_table() {
    check_generated("tools/ehas_hil_abi.py", &python_mirror());
}

#[test]
fn the_doc_tables_are_generated_from_the_table() {
    let doc = std::fs::read_to_string("docs/abi.md").expect("docs/abi.md");
    let new = with_doc_sections(&doc).unwrap_or_else(|e| panic!("docs/abi.md: {e}"));
    check_generated("docs/abi.md", &new);
}

#[test]
fn every_payload_and_constant_is_in_the_table() {
    let all = layouts();
    let names: Vec<&str> = all.iter().map(|p| p.name).collect();
    assert_eq!(
        names,
        [
            "CommandHeader",
            "CommandEntry",
            "CommandFrame",
            "FeedbackHeader",
            "FeedbackEntry",
            "FeedbackFrame",
            "ShadowEntry",
            "ShadowFrame",
            "ActuatorDescription",
            "PlantDescription",
            "Status",
            "Ack",
            "FaultControl",
            "FaultAck"
        ]
    );
    for p in &all {
        p.check_contiguous().unwrap_or_else(|e| panic!("{e}"));
        // a struct used as a field is declared before its user (C and Python need that)
        for f in &p.fields {
            if let Element::Struct(n, _, _) = f.ty.element {
                let at = names.iter().position(|x| *x == n);
                let me = names.iter().position(|x| *x == p.name);
                assert!(at < me, "{} uses {n} before it is declared", p.name);
            }
        }
    }
    // every integer `pub const` of the ABI's source files is listed, with its group
    let mut listed: Vec<String> = constants().iter().map(|c| c.name.to_string()).collect();
    listed.sort();
    let mut found = Vec::new();
    for entry in std::fs::read_dir("src/wire").expect("src/wire") {
        let path = entry.expect("entry").path();
        let file = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        // v1.rs: ABI 1, kept for old recordings only; layout.rs: this table
        if !file.ends_with(".rs") || file == "v1.rs" || file == "layout.rs" {
            continue;
        }
        let text = std::fs::read_to_string(&path).expect("read");
        for line in text.lines() {
            let Some(rest) = line.strip_prefix("pub const ") else {
                continue;
            };
            let Some((name, ty)) = rest.split_once(':') else {
                continue;
            };
            let ty = ty.split('=').next().unwrap_or("").trim();
            if ["u32", "i32", "u64", "usize"].contains(&ty) {
                found.push(name.trim().to_string());
            }
        }
    }
    found.sort();
    found.dedup();
    assert_eq!(
        found, listed,
        "the integer constants of src/wire/ and those of src/wire/layout.rs constants()"
    );
}

/// Asserts a mirror printed the Rust lines, naming the first line that differs.
fn assert_same_lines(mirror: &str, got: &[String]) {
    let want = mirror_lines();
    if got == want.as_slice() {
        return;
    }
    let at = got
        .iter()
        .zip(&want)
        .position(|(g, w)| g != w)
        .unwrap_or(got.len().min(want.len()));
    panic!(
        "{mirror} disagrees with the Rust definitions at line {} of {}:\n  {mirror}: {}\n  Rust: {}",
        at + 1,
        want.len(),
        got.get(at).map_or("(none)", String::as_str),
        want.get(at).map_or("(none)", String::as_str)
    );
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
    assert_same_lines("the Python mirror", &py);
}

/// A C program that prints, from the header, the lines [`mirror_lines`] gives: each size,
/// alignment and offset as the C compiler lays the structs out, each constant's value; and
/// that does not compile unless every field has the C type the table says.
fn c_program() -> String {
    let mut src = String::from(
        "#include <stdio.h>\n#include <stddef.h>\n#include \"ehas_hil_abi.h\"\nint main(void) {\n",
    );
    for p in layouts() {
        let c = p.c_name();
        let tn = format!(
            "EHAS_{}_TYPE_NAME",
            c.trim_start_matches("ehas_").to_uppercase()
        );
        for f in &p.fields {
            src.push_str(&format!(
                "    printf(\"%s %s %zu %zu %s %zu %s\\n\", \"{}\", {tn}, sizeof({c}), _Alignof({c}), \"{}\", offsetof({c}, {}), \"{}\");\n",
                p.name,
                f.name,
                f.name,
                f.ty.key()
            ));
            let elem = match f.ty.element {
                Element::Scalar(s) => s.c().to_string(),
                Element::Struct(n, _, _) => c_struct_name(n),
            };
            // the field's type is the table's: a pointer to it takes the field's address
            let decl = match f.ty.len {
                None => format!("{elem} *p = &x.{};", f.name),
                Some(n) => format!("{elem} (*p)[{n}] = &x.{};", f.name),
            };
            src.push_str(&format!("    {{ static {c} x; {decl} (void)p; }}\n"));
        }
    }
    for k in constants() {
        src.push_str(&format!(
            "    printf(\"const %s %lld\\n\", \"{0}\", (long long)EHAS_{0});\n",
            k.name
        ));
    }
    src.push_str("    return 0;\n}\n");
    src
}

#[test]
fn c_header_matches() {
    let Some(cc) = common::c_compiler() else {
        eprintln!("no C compiler (cc or $CC): the C header's check is skipped");
        return;
    };
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-abi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let c_path = dir.join("abi.c");
    let exe = dir.join("abi");
    std::fs::write(&c_path, c_program()).expect("write");
    common::compile_c(
        &cc,
        &[
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            "-Itools",
        ],
        &c_path,
        &exe,
    );
    let run = Command::new(&exe).output().expect("run");
    let _ = std::fs::remove_dir_all(&dir);
    let c: Vec<String> = String::from_utf8_lossy(&run.stdout)
        .lines()
        .map(str::to_string)
        .collect();
    assert_same_lines("the C header", &c);
}

/// The header also compiles as C++ (a C++ client includes it as is), if a C++ compiler exists.
#[test]
fn c_header_compiles_as_cpp() {
    let cxx = Path::new("c++");
    if Command::new(cxx).arg("--version").output().is_err() {
        eprintln!("no C++ compiler: skipped");
        return;
    }
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ehas-abi-cxx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let src = dir.join("abi.cpp");
    std::fs::write(
        &src,
        "#include \"ehas_hil_abi.h\"\nint main() { ehas_command_frame f{}; return (int)f.header.count; }\n",
    )
    .expect("write");
    let out = Command::new(cxx)
        .args(["-std=c++17", "-Wall", "-Werror", "-Itools", "-fsyntax-only"])
        .arg(&src)
        .output()
        .expect("c++ runs");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The services the docs and mirrors list are the ones the plant opens, by name, and each
/// payload's iceoryx2 type name carries the ABI version.
#[test]
fn services_and_type_names_are_the_plants() {
    use ehas_hil::ipc::services::ServiceNames;
    let n = ServiceNames::new("p");
    let mut plant = vec![
        n.command,
        n.feedback,
        n.feedback_ready,
        n.description,
        n.shadow,
        n.status,
        n.fault_control,
        format!("{}-ready", n.fault_ack),
        n.fault_ack,
        format!("{}-ready", n.ack),
        n.ack,
    ];
    plant.sort();
    let mut table: Vec<String> = services().iter().map(|s| format!("p/{}", s.name)).collect();
    table.sort();
    assert_eq!(table, plant);
    // `ehas_hil::<Name>_v<N>`, N the ABI version the layout last changed in: ABI 3 changed
    // the entries and the frames that hold them, the rest kept ABI 2's layouts and names
    let abi = ehas_hil::wire::ABI_VERSION;
    let changed_in_3 = [
        "CommandEntry",
        "CommandFrame",
        "FeedbackEntry",
        "FeedbackFrame",
    ];
    let all = layouts();
    let version_of = |name: &str| -> u32 {
        let p = all.iter().find(|p| p.name == name).expect("in the table");
        let (base, v) = p.type_name.rsplit_once("_v").expect("a _v<N> suffix");
        assert_eq!(base, format!("ehas_hil::{}", p.name), "{}", p.type_name);
        v.parse().expect("a number")
    };
    for p in &all {
        let v = version_of(p.name);
        let want = if changed_in_3.contains(&p.name) { 3 } else { 2 };
        assert_eq!(v, want, "{}: {}", p.name, p.type_name);
        assert!(v <= abi, "{}: newer than ABI {abi}", p.type_name);
        // a payload's name changes with every part it contains
        for f in &p.fields {
            if let Element::Struct(part, _, _) = f.ty.element {
                assert!(
                    version_of(part) <= v,
                    "{} contains {part} of a newer layout",
                    p.type_name
                );
            }
        }
    }
    assert_eq!(abi, 3);
}

/// The leading number of a cell of the limits table (`8 (COMMAND_MAX_PUBLISHERS)` -> 8).
fn leading_number(cell: &str) -> Option<usize> {
    let digits: String = cell
        .trim()
        .chars()
        .skip_while(|c| !c.is_ascii_digit())
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

/// One row of docs/abi.md's limits table: (publishers, subscribers, buffer, history, nodes,
/// safe overflow).
type LimitRow = (usize, usize, usize, usize, usize, bool);

/// The "### Limits" section of docs/abi.md.
fn limits_section(doc: &str) -> &str {
    let at = doc.find("### Limits").expect("docs/abi.md has ### Limits");
    let section = &doc[at..];
    &section[..section[4..].find("\n### ").map_or(section.len(), |e| e + 4)]
}

/// The limits table's rows, by service name without the prefix.
fn limits_rows(section: &str) -> std::collections::BTreeMap<String, LimitRow> {
    let mut rows = std::collections::BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `<prefix>/")) {
        let c: Vec<&str> = line.split('|').map(str::trim).collect();
        let name = c[1]
            .trim_matches('`')
            .trim_start_matches("<prefix>/")
            .to_string();
        let n = |i: usize| leading_number(c[i]).unwrap_or_else(|| panic!("{line}: column {i}"));
        let overflow = c[4].contains("safe overflow");
        rows.insert(name, (n(2), n(3), n(4), n(5), n(6), overflow));
    }
    rows
}

/// Calls `f` every 20 ms until it says the service `what` is up (20 s at most).
fn retry_until_up(what: &str, f: &mut dyn FnMut() -> bool) {
    let start = std::time::Instant::now();
    while !f() {
        assert!(
            start.elapsed() < std::time::Duration::from_secs(20),
            "{what}: not up"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The limits section's sentence on each event service is what the running plant's event
/// services say of themselves.
fn check_event_limits(
    node: &iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
    prefix: &str,
    section: &str,
) {
    use iceoryx2::prelude::*;
    for ev in ["feedback-ready", "fault-ack-ready"] {
        let name = ServiceName::new(&format!("{prefix}/{ev}")).expect("service name");
        let mut got = None;
        retry_until_up(ev, &mut || {
            got = node.service_builder(&name).event().open().ok();
            got.is_some()
        });
        let sc = *got.expect("opened").static_config();
        let want = format!(
            "up to {} listeners, {} notifiers and {} nodes",
            sc.max_listeners(),
            sc.max_notifiers(),
            sc.max_nodes()
        );
        assert!(
            section.contains(&want),
            "{ev}: docs/abi.md's limits say {want:?}"
        );
    }
}

/// The limits table of docs/abi.md ("### Limits") is what a running plant's services say of
/// themselves (iceoryx2's static configuration, read by a client that opens them), and so is
/// the sentence on the events and on the samples a subscriber may hold.
#[test]
fn the_limits_table_is_the_running_plants() {
    use ehas_hil::config::HilConfig;
    use ehas_hil::ipc::services::create_node;
    use ehas_hil::wire;
    use iceoryx2::prelude::*;

    let doc = std::fs::read_to_string("docs/abi.md").expect("docs/abi.md");
    let section = limits_section(&doc);
    let rows = limits_rows(section);
    assert!(rows.len() >= 8, "{rows:?}");

    let rig = common::TestRig::new("abi-limits");
    let _plant = rig.spawn_plant(
        "plant",
        &["actuator.rudder.mode=\"shadow\""],
        &[
            "-c",
            "hil-config/rigs/three-actuators.toml",
            "--duration",
            "20s",
        ],
    );
    let cfg = HilConfig::load(
        std::path::Path::new("hil-config/rigs/three-actuators.toml"),
        &rig.sets(),
    )
    .expect("rig");
    let node = create_node(&cfg, "abi-limits-probe").expect("node");
    let name = |s: &str| ServiceName::new(&format!("{}/{s}", rig.prefix)).expect("service name");
    let mut checked = Vec::new();
    let mut wrong: Vec<String> = Vec::new();
    macro_rules! pubsub {
        ($svc:literal, $t:ty) => {{
            let mut got = None;
            retry_until_up($svc, &mut || {
                got = node
                    .service_builder(&name($svc))
                    .publish_subscribe::<$t>()
                    .open()
                    .ok();
                got.is_some()
            });
            let sc = *got.expect("opened").static_config();
            let doc = rows
                .get($svc)
                .unwrap_or_else(|| panic!("docs/abi.md's limits table has no row {}", $svc));
            let live = (
                sc.max_publishers(),
                sc.max_subscribers(),
                sc.subscriber_max_buffer_size(),
                sc.history_size(),
                sc.max_nodes(),
                sc.has_safe_overflow(),
            );
            if *doc != live {
                wrong.push(format!(
                    "{}: docs/abi.md {doc:?}, the running plant {live:?}",
                    $svc
                ));
            }
            checked.push($svc);
            sc.subscriber_max_borrowed_samples()
        }};
    }
    let borrowed = pubsub!("command", wire::CommandFrame);
    pubsub!("feedback", wire::FeedbackFrame);
    pubsub!("description", wire::PlantDescription);
    pubsub!("shadow", wire::ShadowFrame);
    pubsub!("status", wire::Status);
    pubsub!("fault-control", wire::FaultControl);
    pubsub!("fault-ack", wire::FaultAck);
    assert!(
        wrong.is_empty(),
        "(publishers, subscribers, buffer, history, nodes, safe overflow):\n{}",
        wrong.join("\n")
    );
    // the ack service is created by `replay --playback`, not by a live plant
    assert_eq!(
        rows.keys()
            .filter(|k| !checked.contains(&k.as_str()))
            .collect::<Vec<_>>(),
        ["ack"]
    );
    let want = format!("at most {borrowed} samples at once");
    assert!(section.contains(&want), "docs/abi.md's limits: {want:?}");
    check_event_limits(&node, &rig.prefix, section);
}
