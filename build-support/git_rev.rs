//! The git revision of the build (`AGGLO_GIT_REV`), for the report and the
//! provenance of every file the tools write; the build script of pipeline,
//! turb-agglom and shear-collide (`build = "../build-support/git_rev.rs"`):
//! the short commit id, "+changes" when the work tree differs from it, or
//! "unknown" outside a git checkout.
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let rev = match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(r) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{r}+changes")
            } else {
                r
            }
        }
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=AGGLO_GIT_REV={rev}");
    // Again after a commit or checkout, and after any edit of the
    // workspace's sources, so that "+changes" is never stale.
    for p in ["../.git/HEAD", "../.git/index", "../.git/refs/heads", "../Cargo.toml", "../Cargo.lock"] {
        println!("cargo:rerun-if-changed={p}");
    }
    for krate in ["data-schema", "dem", "turb-agglom", "shear-collide", "postproc", "pipeline"] {
        println!("cargo:rerun-if-changed=../{krate}/src");
        println!("cargo:rerun-if-changed=../{krate}/Cargo.toml");
    }
}
