//! The Python package's tests (python/tests, pytest) against this build of its extension: the
//! `lib_native.so` cargo built beside this test, with the package's Python sources, put first
//! on the path of the project's Python environment (`target/py`, set up by
//! `scripts/install-deps`). The tests call the CLI built in the same target directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use wait_timeout::ChildExt;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Where cargo put this test: the extension was built into the same directory.
fn deps_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    exe.parent().expect("the deps directory").to_path_buf()
}

#[test]
fn the_python_package_tests_pass() {
    let python = repo().join("target/py/bin/python");
    assert!(
        python.exists(),
        "{}: run scripts/install-deps first (it sets up the project's Python environment)",
        python.display()
    );
    let built = deps_dir().join("lib_native.so");
    assert!(built.exists(), "{}: not built", built.display());
    // rustc writes the cdylib and the rlib in one invocation. A cdylib much newer than the rlib
    // was written by another build (maturin writes the same path), not by this one.
    let modified = |p: &Path| {
        std::fs::metadata(p)
            .and_then(|m| m.modified())
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    let rlib = deps_dir().join("lib_native.rlib");
    let written_after = modified(&built)
        .duration_since(modified(&rlib))
        .unwrap_or_default();
    assert!(
        written_after < Duration::from_secs(60),
        "{} was written {written_after:?} after this build's {}: another build (maturin?) replaced it; delete it and run the test again",
        built.display(),
        rlib.display()
    );
    let root = tempfile::tempdir().expect("a temporary directory");
    let package = root.path().join("pac_cosim");
    std::fs::create_dir(&package).expect("the package directory");
    for entry in std::fs::read_dir(repo().join("python/pac_cosim")).expect("python/pac_cosim") {
        let entry = entry.expect("a package file");
        std::fs::copy(entry.path(), package.join(entry.file_name())).expect("copy a source");
    }
    std::fs::copy(&built, package.join("_native.abi3.so")).expect("copy the extension");
    let bin_dir = deps_dir()
        .parent()
        .expect("the profile directory")
        .to_path_buf();
    let mut child = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider", "-x"])
        .arg(repo().join("python/tests"))
        .env("PYTHONPATH", root.path())
        .env("PAC_COSIM_UNDER_TEST", &package)
        .env("PAC_BIN_DIR", &bin_dir)
        .current_dir(root.path())
        .stdout(Stdio::inherit())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start pytest");
    let status = match child
        .wait_timeout(Duration::from_secs(900))
        .expect("wait for pytest")
    {
        Some(status) => status,
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("pytest still running after 900 s");
        }
    };
    assert!(status.success(), "pytest failed: {status}");
}
