//! The Python tools' own checks, run where the tools are: `tools/tick_mca.py --self-test`
//! cuts a fixture of gdb's stepping into iterations and rewrites one for llvm-mca (its
//! carried state, its branches, its stack slots). It needs neither gdb nor llvm-mca.

use std::path::PathBuf;
use std::process::Command;

#[test]
fn tick_mca_cuts_and_rewrites_a_traced_iteration() {
    let tool = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tools/tick_mca.py");
    let out = Command::new("python3")
        .arg(&tool)
        .arg("--self-test")
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}: {stdout}{}",
        tool.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("self-test passed"), "{stdout}");
}
