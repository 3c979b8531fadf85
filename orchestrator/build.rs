//! Records the git commit the orchestrator was built from (for the recordings' metadata).

use std::process::Command;

fn main() {
    let commit = std::env::var("PAC_GIT_COMMIT").ok().or_else(|| {
        let out = Command::new("git")
            .args(["rev-parse", "HEAD"])
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    });
    println!(
        "cargo:rustc-env=PAC_GIT_COMMIT={}",
        commit.unwrap_or_else(|| "unknown".into())
    );
    // A new commit or checkout changes HEAD or the branch ref.
    for path in ["../.git/HEAD", "../.git/refs/heads"] {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-env-changed=PAC_GIT_COMMIT");
}
