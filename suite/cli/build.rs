//! Records the commit the binary is built from (`TUNNELBENCH_COMMIT`, with `-dirty` when
//! tracked code (`suite/`, the manifests) differs from it), so results name the code that produced them, not whatever
//! the checkout holds when the binary runs.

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
}
