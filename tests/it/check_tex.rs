//! `dossier check-tex`: numbers typed by hand in a paper (and in a project template) that equal
//! a computed value are named at their line and column with the value they equal, a line whose
//! comment allows it and a table dossier rendered are not; and `dossier verify` finds one
//! added to a released paper (`typed-number`).

use crate::archive::{edit, files_of, findings, has, pack, rebag, tar_of, verify};
use crate::harness::{Project, ok};

/// A wilson audit over 20 trials, 19 of them successes (Wilson 95%: [0.7639, 0.9911]), and a
/// table rendered from it with the project template `templates/t.tex.j2`.
const MANIFEST: &str = r#"runs:
  trials:
    cmd: cp trials.csv {{ outs.t }}
    deps: [trials.csv]
    outs: {t: out/trials.csv}
    status: exploratory
audits:
  success:
    kind: wilson
    outcomes: out("trials", "t")
    field: ok
tables:
  main:
    template: templates/t.tex.j2
    out: tables/main.tex
release:
  include: ["paper/*.tex", "paper/sections/*.tex"]
"#;

/// A template that draws every number from the result.
const CLEAN_TEMPLATE: &str =
    "success & {{ audits[\"success\"] | frac }} & {{ audits[\"success\"] | ci(2) }} \\\\\n";

/// The paper: one number typed by hand (line 3), one allowed (line 4), the rendered table.
const PAPER: &str = "\\documentclass{article}
\\begin{document}
Success was 19/20 (Wilson 95\\% CI [0.76, 0.99]).
The rate, 95.0\\%, is quoted from the abstract. % dossier: typed
\\input{tables/main}
\\input{sections/extra}
\\end{document}
";

fn project(template: &str) -> Project {
    let mut trials = String::from("trial,ok\n");
    for i in 0..20 {
        trials.push_str(&format!("{i},{}\n", u8::from(i != 7)));
    }
    Project::with_manifest(MANIFEST)
        .file("trials.csv", &trials)
        .file("templates/t.tex.j2", template)
        .file("paper/main.tex", PAPER)
        .file("paper/sections/extra.tex", "A gap of 0.23 units.\n")
}

/// `FILE:LINE:COL` of the first `what` on line `line` of `text`.
fn at(file: &str, text: &str, line: usize, what: &str) -> String {
    let l = text.lines().nth(line - 1).expect("the line");
    let col = l.find(what).expect("on the line") + 1;
    format!("{file}:{line}:{col}")
}

#[test]
fn a_number_typed_by_hand_is_named_at_its_line_and_column_and_fails() {
    let p = project(CLEAN_TEMPLATE);
    ok(&p, &["run"]);
    let out = p.run(&["check-tex", "paper/main.tex"]);
    assert_eq!(out.code, 1, "{}\n{}", out.stdout, out.stderr);
    let lines: Vec<&str> = out.stdout.lines().collect();
    assert_eq!(
        lines[0],
        format!(
            "{}: 19 equals audits[\"success\"].successes (exploratory); write \\dv{{...}} instead",
            at("paper/main.tex", PAPER, 3, "19")
        ),
        "{}",
        out.stdout
    );
    assert_eq!(
        lines[1],
        format!(
            "{}: 0.76 equals audits[\"success\"].lo (exploratory); write \\dv{{...}} instead",
            at("paper/main.tex", PAPER, 3, "0.76")
        )
    );
    assert!(lines[2].starts_with(&format!(
        "{}: 0.99 equals audits[\"success\"].hi",
        at("paper/main.tex", PAPER, 3, "0.99")
    )));
    // The allowed line, the rendered table (which prints 19/20 and the interval) and the
    // clean template are not named; the included section is read.
    assert_eq!(lines.len(), 4, "{}", out.stdout);
    assert_eq!(
        lines[3],
        "3 numbers typed by hand equal computed values (2 files and 1 template checked \
         against 5 values of 1 audit result, 1 rendered file skipped)"
    );
}

#[test]
fn a_project_template_that_prints_a_number_by_hand_is_named() {
    let template = "success & {{ audits[\"success\"] | frac }} \\\\\n\
                    typed & 19/20 & [0.76, 0.99] \\\\\n\
                    printed & {{ \"0.76\" }} & {% set hi = \"0.99\" %}{{ hi }} \\\\\n";
    let p = project(template);
    ok(&p, &["run"]);
    std::fs::write(p.join("paper/main.tex"), "No number here.\n").unwrap();
    let out = p.run(&["check-tex", "paper/main.tex"]);
    assert_eq!(out.code, 1, "{}\n{}", out.stdout, out.stderr);
    let named: Vec<String> = out
        .stdout
        .lines()
        .filter_map(|l| l.split(": ").next())
        .map(str::to_owned)
        .collect();
    assert_eq!(
        named[..3],
        [
            at("templates/t.tex.j2", template, 2, "19"),
            at("templates/t.tex.j2", template, 2, "0.76"),
            at("templates/t.tex.j2", template, 2, "0.99"),
        ],
        "{}",
        out.stdout
    );
    // What the template's code prints by hand, too.
    assert_eq!(
        named[3..5],
        [
            at("templates/t.tex.j2", template, 3, "0.76"),
            at("templates/t.tex.j2", template, 3, "0.99"),
        ],
        "{}",
        out.stdout
    );
}

#[test]
fn a_file_that_does_not_exist_is_an_error_and_no_results_is_nothing_to_compare() {
    let p = project(CLEAN_TEMPLATE);
    let out = p.run(&["check-tex", "paper/nope.tex"]);
    assert_eq!(out.code, 1);
    assert!(out.stderr.contains("`paper/nope.tex`"), "{}", out.stderr);
    // Before any run there is no result to compare with.
    let out = p.run(&["check-tex", "paper/main.tex"]);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stdout.contains("nothing to compare with"),
        "{}",
        out.stdout
    );
}

#[test]
fn verify_finds_a_number_typed_into_a_released_paper() {
    let p = project(CLEAN_TEMPLATE);
    ok(&p, &["run"]);
    std::fs::write(p.join("paper/main.tex"), "No number here.\n").unwrap();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let (out, json) = verify(&bytes, &[]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(
        json["checked"]["typed_texts"].as_u64() >= Some(2),
        "{json:#}"
    );
    let mut f = files_of(&bytes);
    edit(&mut f, "data/paper/main.tex", |b| {
        b.extend_from_slice(b"We saw 19 of 20 succeed.\n")
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "typed-number", "data/paper/main.tex:2:8"),
        "{:?}",
        findings(&json)
    );
    assert!(
        out.stderr
            .contains("19 equals audits[\"success\"].successes (exploratory)"),
        "{}",
        out.stderr
    );

    // A file the paper `\input`s that is not named `.tex` is searched too.
    let mut f = files_of(&bytes);
    let (main, _, mode) = f
        .iter()
        .find(|(p, _, _)| p.ends_with("data/paper/main.tex"))
        .cloned()
        .expect("the paper is archived");
    f.push((
        main.replace("main.tex", "body.txt"),
        b"Lower bound 0.76.\n".to_vec(),
        mode,
    ));
    edit(&mut f, "data/paper/main.tex", |b| {
        b.extend_from_slice(b"\\input{body.txt}\n")
    });
    rebag(&mut f);
    let (out, json) = verify(&tar_of(&f), &[]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        has(&json, "typed-number", "data/paper/body.txt:1:13"),
        "{:?}",
        findings(&json)
    );
}

/// A `\dv{key}` no `values` table defines would print a red ?? in the PDF: check-tex names it,
/// with the key it probably meant; a hand-typed number that a values table prints is named
/// with its key.
#[test]
fn an_undefined_dv_key_is_named_and_a_typed_number_gets_its_key() {
    let p = project(CLEAN_TEMPLATE).file(
        "manifests/values.yaml",
        "tables:\n  vals:\n    template: values\n    out: paper/values.tex\n    context:\n      values:\n        - {key: success-lo, audit: success, field: lo, format: num(2)}\n",
    );
    ok(&p, &["run"]);
    std::fs::write(
        p.join("paper/main.tex"),
        "Lower bound 0.76, or \\dv{success-lo}; \\dv{succes-lo} is a typo.\n1\\dv{success-lo} and\n\\renewcommand{\\dv}[1]{0.999}\n",
    )
    .unwrap();
    let out = p.run(&["check-tex", "paper/main.tex"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(
        out.stdout.contains("paper/main.tex:1:13: 0.76 equals audits[\"success\"].lo (exploratory); write \\dv{success-lo} instead"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout.contains("paper/main.tex:1:39: \\dv{succes-lo} is not a key of any `values` table: it prints a red ?? (did you mean `success-lo`?)"),
        "{}",
        out.stdout
    );
    // A digit touching `\dv`, and `\dv` redefined by the paper.
    assert!(
        out.stdout
            .contains("paper/main.tex:2:2: a digit touches \\dv{success-lo}"),
        "{}",
        out.stdout
    );
    assert!(
        out.stdout
            .contains("paper/main.tex:3:7: redefines \\dv or what it prints"),
        "{}",
        out.stdout
    );
}
