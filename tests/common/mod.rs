//! Helpers shared by the integration tests that drive the `slrkpm` binary.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Run the binary with `args`: exit code, stdout, stderr.
pub fn slrkpm(args: &[&str]) -> (i32, String, String) {
    output(Command::new(env!("CARGO_BIN_EXE_slrkpm")).args(args))
}

/// Run `command` to its end: exit code, stdout, stderr.
pub fn output(command: &mut Command) -> (i32, String, String) {
    let out = command.output().expect("the command runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// An empty scratch directory `name` under cargo's test temporary directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
