//! Templating of commands, dependencies and outputs: what stages render to.

use dossier::project::campaign::{Campaign, Stage};

use crate::harness::Project;

fn campaign(p: &Project) -> Campaign {
    let mut loaded = dossier::project::loader::load(p.path());
    assert!(loaded.diagnostics.is_empty(), "{:?}", loaded.diagnostics);
    let project = loaded.project.take().expect("project");
    let (c, diags) = dossier::project::validator::validate(&project, &mut loaded.sources);
    let rendered: Vec<String> = diags.iter().map(|d| d.render(&loaded.sources)).collect();
    c.unwrap_or_else(|| panic!("invalid:\n{}", rendered.join("\n")))
}

fn stage<'a>(c: &'a Campaign, id: &str) -> &'a Stage {
    c.stages
        .iter()
        .find(|s| s.id == id)
        .unwrap_or_else(|| panic!("no stage {id}"))
}

const FLEET: &str = r#"splits:
  retain:
    range: [0, 10]
runs:
  retrain:
    matrix: {seed: [2, 1], arm: [act, dp]}
    cmd: train --episodes {{ split("retain") }} --seed {{ seed }} --arm {{ arm }} --lr {{ params.lr }} --out {{ outs.model }}
    outs: {model: "runs/{{ arm }}/s{{ seed }}.json"}
    params: {lr: 0.01}
    status: exploratory
  pool:
    cmd: pool {{ out("retrain@arm=act,seed=*", "model") | length }} {{ out("retrain@arm=act,seed=*", "model") }} > {{ outs.all }}
    outs: {all: "runs/all act.json"}
    status: exploratory
  report:
    cmd: report {{ out("pool*", "all") }} {{ deps | length }}
    deps: ["{{ out('retrain@arm=dp,seed={1,2}', 'model') }}", notes.txt]
    status: exploratory
"#;

#[test]
fn matrix_ids_are_canonical_and_in_declaration_order() {
    let c = campaign(&Project::with_manifest(FLEET).file("notes.txt", ""));
    let ids: Vec<&str> = c
        .stages
        .iter()
        .filter(|s| s.decl == "retrain")
        .map(|s| s.id.as_str())
        .collect();
    // The first-declared variable varies slowest; ids sort their keys.
    assert_eq!(
        ids,
        [
            "retrain@arm=act,seed=2",
            "retrain@arm=dp,seed=2",
            "retrain@arm=act,seed=1",
            "retrain@arm=dp,seed=1"
        ]
    );
}

#[test]
fn commands_render_with_variables_params_splits_and_outputs() {
    let c = campaign(&Project::with_manifest(FLEET).file("notes.txt", ""));
    let s = stage(&c, "retrain@arm=dp,seed=1");
    assert_eq!(
        s.cmd(),
        Some(
            "train --episodes .dossier/splits/retain.txt --seed 1 --arm dp --lr 0.01 --out runs/dp/s1.json"
        )
    );
    assert!(s.splits.contains("retain"));
}

#[test]
fn out_lists_are_shell_quoted_and_follow_declaration_order() {
    let c = campaign(&Project::with_manifest(FLEET).file("notes.txt", ""));
    let pool = stage(&c, "pool");
    // A glob selector gives a list, in declaration order; inserted, it renders as shell words.
    assert_eq!(
        pool.cmd(),
        Some("pool 2 runs/act/s2.json runs/act/s1.json > runs/all act.json")
    );
    let report = stage(&c, "report");
    assert_eq!(report.cmd(), Some("report 'runs/all act.json' 3"));
    // Declared dependencies first, then what the command reads through `out()`.
    assert_eq!(
        report.deps,
        [
            "runs/dp/s2.json",
            "runs/dp/s1.json",
            "notes.txt",
            "runs/all act.json"
        ]
    );
    let ids =
        |s: &Stage| -> Vec<String> { s.after.iter().map(|&i| c.stages[i].id.clone()).collect() };
    assert_eq!(
        ids(report),
        ["retrain@arm=dp,seed=2", "retrain@arm=dp,seed=1", "pool"]
    );
}

#[test]
fn out_without_glob_must_name_one_stage() {
    let p = Project::with_manifest(&FLEET.replace(
        "report {{ out(\"pool*\", \"all\") }}",
        "report {{ out(\"retrain@arm=act\", \"model\") }}",
    ))
    .file("notes.txt", "");
    insta::assert_snapshot!(p.validate_err());
}

#[test]
fn a_command_template_that_loops_for_ever_is_a_validation_error() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: \"{% for i in range(100000) %}{% for j in range(100000) %}x{% endfor %}{% endfor %}\"\n    status: exploratory\n",
    );
    let err = p.validate_err();
    assert!(err.contains("fuel"), "{err}");
    assert!(err.contains("manifests/main.yaml:3:"), "{err}");
}

#[test]
fn a_table_template_cannot_print_every_global_with_debug() {
    let p = Project::with_manifest(
        "runs:\n  a:\n    cmd: echo 1 > {{ outs.o }}\n    outs: {o: o.txt}\n    status: exploratory\ntables:\n  t:\n    template: t.tex.j2\n    out: t.tex\n",
    )
    .file("t.tex.j2", "{{ debug() }}\n");
    let out = p.run(&["run", "--keep-going"]);
    assert_eq!(out.code, 3, "{}", out.stderr);
    assert!(out.stderr.contains("debug"), "{}", out.stderr);
}
