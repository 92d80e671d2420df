//! The loader never panics: random bytes and random mutations of the example manifests give an
//! error or a success, never a panic. (`fuzz/` holds the coverage-guided version.)

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use dossier::base::rng::PortableRng;
use dossier::project::manifest::{ManifestFile, RootConfig};

fn seeds() -> Vec<String> {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut out = vec![std::fs::read_to_string(repo.join("dossier.yaml")).unwrap()];
    for dir in ["manifests", "src/cli/scaffold"] {
        for e in std::fs::read_dir(repo.join(dir)).unwrap().flatten() {
            if e.path().extension().is_some_and(|x| x == "yaml") {
                out.push(std::fs::read_to_string(e.path()).unwrap());
            }
        }
    }
    out
}

const TOKENS: [&str; 16] = [
    "{", "}", "[", "]", ":", "- ", "&a ", "*a", "\n", "  ", "'", "\"", "{{", "}}", "!!str ", "<<: ",
];

fn mutate(rng: &mut PortableRng, text: &str) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for _ in 0..1 + rng.below(8) {
        let at = rng.below(bytes.len() as u64 + 1) as usize;
        match rng.below(4) {
            0 if !bytes.is_empty() => {
                let end = (at + 1 + rng.below(16) as usize).min(bytes.len());
                bytes.drain(at.min(bytes.len())..end.max(at.min(bytes.len())));
            }
            1 => {
                let t = TOKENS[rng.below(TOKENS.len() as u64) as usize];
                bytes.splice(at..at, t.bytes());
            }
            2 if !bytes.is_empty() => {
                let i = at.min(bytes.len() - 1);
                bytes[i] = rng.below(256) as u8;
            }
            _ => {
                // Duplicate a random slice elsewhere (repeats keys and blocks).
                let a = rng.below(bytes.len() as u64 + 1) as usize;
                let b = (a + rng.below(64) as usize).min(bytes.len());
                let chunk = bytes[a..b].to_vec();
                let at = at.min(bytes.len());
                bytes.splice(at..at, chunk);
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

fn parse_all(text: &str) {
    let _ = dossier::project::yaml::parse::<ManifestFile>(text);
    let _ = dossier::project::yaml::parse::<RootConfig>(text);
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = PortableRng::new(1);
    for i in 0..3000 {
        let len = rng.below(200) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| rng.below(256) as u8).collect();
        let text = String::from_utf8_lossy(&bytes).into_owned();
        let r = catch_unwind(AssertUnwindSafe(|| parse_all(&text)));
        assert!(r.is_ok(), "case {i} panicked on {text:?}");
    }
}

#[test]
fn mutated_manifests_never_panic() {
    let seeds = seeds();
    let mut rng = PortableRng::new(2);
    for i in 0..4000 {
        let seed = &seeds[rng.below(seeds.len() as u64) as usize];
        let text = mutate(&mut rng, seed);
        let r = catch_unwind(AssertUnwindSafe(|| parse_all(&text)));
        assert!(r.is_ok(), "case {i} panicked on {text:?}");
    }
}

/// The whole pipeline (load, validate, plan) on mutated projects: still no panic.
#[test]
fn mutated_projects_never_panic_in_validation() {
    let seeds = seeds();
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut rng = PortableRng::new(3);
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("manifests")).unwrap();
    std::fs::create_dir_all(dir.path().join("prereg")).unwrap();
    for f in ["act-c50.md", "amendment-feasibility-gate.md"] {
        std::fs::copy(
            repo.join("prereg").join(f),
            dir.path().join("prereg").join(f),
        )
        .unwrap();
    }
    // The other files the example campaign names: table templates, and the program's source
    // (frozen with the preregistration, declared by the build stage).
    let mut named = vec![
        "templates/evidence-ladder.tex.j2".to_owned(),
        "paper/templates/exhibit.tex.j2".to_owned(),
        "examples/toybc/Cargo.toml".to_owned(),
        "examples/toybc/Cargo.lock".to_owned(),
    ];
    for e in std::fs::read_dir(repo.join("examples/toybc/src")).unwrap() {
        named.push(format!(
            "examples/toybc/src/{}",
            e.unwrap().file_name().to_string_lossy()
        ));
    }
    for rel in &named {
        let to = dir.path().join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(repo.join(rel), to).unwrap();
    }
    std::fs::copy(repo.join("dossier.yaml"), dir.path().join("dossier.yaml")).unwrap();
    let originals: Vec<(String, String)> = std::fs::read_dir(repo.join("manifests"))
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read_to_string(e.path()).unwrap(),
            )
        })
        .collect();
    let mut ok = 0;
    for i in 0..300 {
        for (name, text) in &originals {
            std::fs::write(dir.path().join("manifests").join(name), text).unwrap();
        }
        let (name, text) = &originals[rng.below(originals.len() as u64) as usize];
        let mutated = mutate(&mut rng, text);
        std::fs::write(dir.path().join("manifests").join(name), &mutated).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut loaded = dossier::project::loader::load(dir.path());
            if let Some(project) = &loaded.project
                && loaded.diagnostics.is_empty()
            {
                let (campaign, diags) =
                    dossier::project::validator::validate(project, &mut loaded.sources);
                for d in &diags {
                    let _ = d.render(&loaded.sources);
                }
                campaign.is_some()
            } else {
                for d in &loaded.diagnostics {
                    let _ = d.render(&loaded.sources);
                }
                false
            }
        }));
        match r {
            Ok(true) => ok += 1,
            Ok(false) => {}
            Err(_) => panic!("case {i} panicked validating mutated `{name}`:\n{mutated}"),
        }
    }
    let _ = seeds;
    // Some mutations (inside comments, say) leave a valid project: the test exercised both paths.
    assert!(ok > 0, "no mutated project validated");
}
