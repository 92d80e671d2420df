//! The plan cache never changes a result: whatever validation depended on, changing it makes
//! `status` validate again.

use crate::harness::Project;

const MANIFEST: &str = "splits:\n  ids:\n    file: ids.txt\npreregistrations:\n  p:\n    title: T\n    text: prereg.md\nruns:\n  a:\n    cmd: wc -l < {{ split(\"ids\") }} > {{ outs.n }}\n    outs: {n: out/n.txt}\n    status: confirmatory\n    prereg: p\n  e:\n    cmd: echo e > {{ outs.e }}\n    outs: {e: out/e.txt}\n    status: exploratory\n";

fn project() -> Project {
    let p = Project::with_manifest(MANIFEST)
        .file("ids.txt", "1\n2\n")
        .file("prereg.md", "plan\n");
    let out = p.run(&["freeze", "p", "--yes"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = p.run(&["run"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(p.join(".dossier/plan.msgpack").is_file());
    p
}

fn status(p: &Project) -> crate::harness::Output {
    p.run(&["status", "--explain"])
}

#[test]
fn an_edited_manifest_is_validated_again() {
    let p = project();
    assert_eq!(status(&p).stdout, "");
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST.replace("echo e", "echo  e"),
    )
    .unwrap();
    assert_eq!(status(&p).stdout, "stale e\n  - command changed\n");
    // The frozen confirmatory run's command is part of its preregistration's freeze.
    std::fs::write(
        p.join("manifests/main.yaml"),
        MANIFEST.replace("wc -l", "wc  -l"),
    )
    .unwrap();
    let out = status(&p);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr.contains("confirmatory run `a` changed since"),
        "{}",
        out.stderr
    );
    std::fs::write(p.join("manifests/main.yaml"), MANIFEST).unwrap();
    // A new manifest file matching the include glob counts too.
    std::fs::write(
        p.join("manifests/more.yaml"),
        "runs:\n  b:\n    cmd: \"true\"\n    status: exploratory\n",
    )
    .unwrap();
    assert!(status(&p).stdout.contains("stale b\n  - never run\n"));
}

#[test]
fn a_changed_split_source_is_read_again() {
    let p = project();
    std::fs::write(p.join("ids.txt"), "1\n2\n3\n").unwrap();
    // The split is frozen with the confirmatory run that uses it: read again, it is R2.
    let out = status(&p);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("split `ids`, which what `p` governs uses, changed"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_removed_preregistration_text_is_noticed() {
    let p = project();
    std::fs::remove_file(p.join("prereg.md")).unwrap();
    let out = status(&p);
    assert_eq!(out.code, 1);
    assert!(
        out.stderr
            .contains("`text` of preregistration `p` `prereg.md` does not exist"),
        "{}",
        out.stderr
    );
}

#[test]
fn a_corrupt_cache_is_ignored() {
    let p = project();
    std::fs::write(p.join(".dossier/plan.msgpack"), b"\x00garbage").unwrap();
    let out = status(&p);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(out.stdout, "");
}
