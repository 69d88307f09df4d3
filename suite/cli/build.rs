//! Records the commit the binary is built from (`TUNNELBENCH_COMMIT`, with `-dirty` when
//! tracked code (`suite/`, the manifests) differs from it), so results name the code that produced them, not whatever
//! the checkout holds when the binary runs; and how it was built (`TUNNELBENCH_BUILD`), since
//! timings from a debug, a release and a clippy-driver build are different quantities.

use std::path::Path;
use std::process::Command;

fn git(repo: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(repo)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    // Re-run when the commit, the index or any tracked source may have changed.
    for p in [
        ".git/HEAD",
        ".git/index",
        ".git/refs",
        "suite",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={}", repo.join(p).display());
    }
    let commit = match git(&repo, &["rev-parse", "HEAD"]) {
        Some(mut c) => {
            if git(
                &repo,
                &[
                    "status",
                    "--porcelain",
                    "--untracked-files=no",
                    "--",
                    "suite",
                    "Cargo.toml",
                    "Cargo.lock",
                ],
            )
            .is_some_and(|s| !s.is_empty())
            {
                c.push_str("-dirty");
            }
            c
        }
        None => "unknown".to_string(),
    };
    println!("cargo:rustc-env=TUNNELBENCH_COMMIT={commit}");
    println!("cargo:rustc-env=TUNNELBENCH_BUILD={}", build());
}

/// The profile, the optimisation level and the workspace's rustc wrapper, e.g. `debug
/// opt-level 1, clippy-driver (MIR unoptimised)`. Every workspace crate shares them (the
/// manifest sets no per-member profile), so the cli's build stands for the planners' too.
fn build() -> String {
    println!("cargo:rerun-if-env-changed=RUSTC_WORKSPACE_WRAPPER");
    let var = |k: &str| std::env::var(k).unwrap_or_else(|_| "unknown".into());
    let mut s = format!("{} opt-level {}", var("PROFILE"), var("OPT_LEVEL"));
    let wrapper = std::env::var("RUSTC_WORKSPACE_WRAPPER").unwrap_or_default();
    let name = Path::new(&wrapper)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if name.starts_with("clippy-driver") {
        // clippy-driver compiles with `-Zmir-opt-level=0` (its lints read unoptimised MIR):
        // the same opt-level then gives slower code, the planners' Rust more than `ort`'s C++.
        s.push_str(", clippy-driver (MIR unoptimised)");
    } else if !name.is_empty() {
        s.push_str(&format!(", wrapper {name}"));
    }
    s
}
