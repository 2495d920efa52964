//! Where the tests find things: the release binaries, the workspace, a run prefix of their own,
//! and the iceoryx2 files a prefix leaves, which the tests check are gone after a run.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

/// iceoryx2's default root path (node and service files; the shared memory is in /dev/shm).
pub const ICEORYX_ROOT: &str = "/tmp/iceoryx2";

/// The release binaries the tests start: `ADRC_BIN_DIR`, or the workspace's `target/release`.
#[must_use]
pub fn bin_dir() -> PathBuf {
    match std::env::var_os("ADRC_BIN_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target/release")),
    }
}

/// The path of binary `name`; panics with the remedy when it has not been built.
#[must_use]
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    assert!(
        path.is_file(),
        "binary {} is missing: the system tests start the release binaries; run scripts/test.sh \
         (it runs `cargo build --release --workspace --bins` first), or point ADRC_BIN_DIR at them",
        path.display()
    );
    path
}

/// The workspace root.
#[must_use]
pub fn workspace_dir() -> PathBuf {
    let tests = Path::new(env!("CARGO_MANIFEST_DIR"));
    tests.parent().unwrap_or(tests).to_path_buf()
}

/// A run prefix unique to this test process and call: `t<pid>-<tag>-<n>`, at most 40 characters
/// of `[A-Za-z0-9-]`. No `_`: iceoryx2 appends `_` to the prefix, so no prefix of ours can be
/// the beginning of another's file names.
#[must_use]
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tag: String = tag
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .take(16)
        .collect();
    let prefix = format!("t{}-{tag}-{n}", std::process::id());
    assert!(prefix.len() <= 40, "prefix {prefix} too long");
    prefix
}

/// The iceoryx2 files of `prefix` that exist: `/dev/shm/<prefix>_*` and every file below
/// `/tmp/iceoryx2` whose name starts with `<prefix>_` (iceoryx2 keeps node files in
/// per-node-id directories, `nodes/<id>/<prefix>_…`).
#[must_use]
pub fn leftover_files(prefix: &str) -> Vec<PathBuf> {
    let start = format!("{prefix}_");
    let mut found = Vec::new();
    if let Ok(entries) = fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&start) {
                found.push(e.path());
            }
        }
    }
    fn walk(dir: &Path, start: &str, found: &mut Vec<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            if e.file_name().to_string_lossy().starts_with(start) {
                found.push(path.clone());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&path, start, found);
            }
        }
    }
    walk(Path::new(ICEORYX_ROOT), &start, &mut found);
    found.sort();
    found
}

/// The files (recursively, relative paths) below `dir`, except `logs/`: what a refused process
/// may not leave behind.
#[must_use]
pub fn files_below(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let rel = path.strip_prefix(root).unwrap_or(&path).to_path_buf();
            if rel == Path::new("logs") {
                continue;
            }
            out.push(rel);
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(root, &path, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}
