//! Helpers shared by the CLI's integration tests.
#![allow(dead_code)] // each test file uses some of them

thread_local! {
    /// The test's own workspace: the harness runs every test on a thread of its own, so this
    /// is one temporary folder per test, removed when the test ends.
    static WORKSPACE: tempfile::TempDir = tempfile::Builder::new()
        .prefix("drivelab-test-ws-")
        .tempdir()
        .expect("a temporary workspace");
}

/// The workspace (run catalog, default output folders) of the calling test: its own, so tests
/// running in parallel never share a catalog or a folder, and `cargo test` leaves nothing in
/// the source tree.
pub fn workspace() -> std::path::PathBuf {
    WORKSPACE.with(|w| w.path().to_path_buf())
}

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// One HTTP/1.1 request; (status, body).
pub fn http(port: u16, method: &str, path: &str, body: &str) -> (u16, String) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let status = out[9..12].parse().unwrap();
    let body = out
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}
