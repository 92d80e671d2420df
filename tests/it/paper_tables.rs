//! The `examples/paper-tables` fixture: copied to a temporary directory, run with the real
//! binary, and its rendered tables compared with the paper's printed ones
//! (`demonstration-unlearning.tex`, which this repository does not ship, cited below as
//! `paper:LINE`), then compiled
//! with pdflatex.
//!
//! Rows are compared as LaTeX text after a normalization that erases notation only: spaces
//! and `$`, dossier's text-mode minus `\ensuremath{-}` (the paper types `-`), its p-value bound
//! `10^{-3}` (the paper writes `0.001`) and the paper's `\thetaz` macro (the fixture writes
//! `\theta_0`). Every digit is compared. Where the rendered number differs from the printed
//! one, the expected value is dossier's and a comment says why.

use std::path::Path;

use crate::harness::run_in;

/// What `dossier run` writes inside the fixture; never copied.
const GENERATED: [&str; 6] = [
    ".dossier",
    "dossier.lock",
    "records",
    "results",
    "runs",
    "tables",
];

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name();
        if from.ends_with("paper-tables") && GENERATED.iter().any(|g| name == *g) {
            continue;
        }
        let target = to.join(&name);
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// The fixture, copied to a fresh directory and run (`--strict`: a placeholder fails).
fn run_fixture() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper-tables");
    copy_dir(&fixture, &dir.path().join("paper-tables"));
    let out = run_in(dir.path(), &["-C", "paper-tables", "run", "--strict"]);
    assert_eq!(
        out.code, 0,
        "`dossier run --strict` failed\nstdout:\n{}\nstderr:\n{}",
        out.stdout, out.stderr
    );
    assert!(!out.stderr.contains("placeholder"), "{}", out.stderr);
    dir
}

fn normalize(row: &str) -> String {
    row.trim()
        .trim_end_matches("\\\\")
        .replace("\\ensuremath{-}", "-")
        .replace("10^{-3}", "0.001")
        .replace("\\thetaz", "\\theta_0")
        .replace(['$', ' '], "")
}

/// The normalized rows (lines that end a row) of a rendered table.
fn rows(dir: &Path, table: &str) -> Vec<String> {
    let tex = std::fs::read_to_string(dir.join(format!("paper-tables/tables/{table}.tex")))
        .unwrap_or_else(|e| panic!("tables/{table}.tex: {e}"));
    tex.lines()
        .filter(|l| l.trim_end().ends_with("\\\\"))
        .map(normalize)
        .collect()
}

fn assert_rows(dir: &Path, table: &str, expected: &[&str]) {
    let got = rows(dir, table);
    let want: Vec<String> = expected.iter().map(|r| normalize(r)).collect();
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert_eq!(g, w, "table `{table}`, row {i}");
    }
    assert_eq!(got.len(), want.len(), "table `{table}`: {got:#?}");
}

fn result(dir: &Path, id: &str) -> serde_json::Value {
    let path = dir.join(format!("paper-tables/results/audits/{id}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{id}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// A number rounded as the paper prints it.
fn fixed(x: &serde_json::Value, digits: usize) -> String {
    format!("{:.*}", digits, x.as_f64().expect("a number"))
}

#[test]
fn paper_tables_reproduce_the_printed_numbers() {
    let dir = run_fixture();
    let d = dir.path();

    // Table tab:trials, paper:1528-1540, every row verbatim (header included).
    assert_rows(
        d,
        "trials",
        &[
            r"arm & condition & success & Wilson 95\% CI & McNemar vs.\ ceiling & dominant failure mode \\",
            r"ACT & ceiling & 20/20 & [0.84, 1.00] & --- & --- \\",
            r"ACT & redirect & 18/20 & [0.70, 0.97] & $b{=}2$, $c{=}0$, $p{=}0.500$ & dropped\_short (1) \\",
            r"ACT & FT & 9/20 & [0.26, 0.66] & $b{=}11$, $c{=}0$, $p{<}0.001$ & sway\_and\_knock (8) \\",
            r"ACT & ascent & 7/20 & [0.18, 0.57] & $b{=}13$, $c{=}0$, $p{<}0.001$ & sway\_and\_knock (10) \\",
            r"ACT & $\thetaz$ & 5/20 & [0.11, 0.47] & $b{=}15$, $c{=}0$, $p{<}0.001$ & sway\_and\_knock (14) \\",
            r"$\pi_{0.5}$ & ceiling & 19/20 & [0.76, 0.99] & --- & dropped\_short (1) \\",
            r"$\pi_{0.5}$ & redirect & 17/20 & [0.64, 0.95] & $b{=}3$, $c{=}1$, $p{=}0.625$ & dropped\_short (3) \\",
            r"$\pi_{0.5}$ & FT & 18/20 & [0.70, 0.97] & $b{=}2$, $c{=}1$, $p{=}1.000$ & dropped\_short (1) \\",
            r"$\pi_{0.5}$ & ascent & 8/20 & [0.22, 0.61] & $b{=}12$, $c{=}1$, $p{=}0.003$ & sway\_and\_knock (9) \\",
            r"$\pi_{0.5}$ & $\thetaz$ & 2/20 & [0.03, 0.30] & $b{=}17$, $c{=}0$, $p{<}0.001$ & sway\_and\_knock (17) \\",
        ],
    );

    // Table tab:pushtgate, paper:1349-1352; the last row is its caption's test (paper:1342).
    assert_rows(
        d,
        "pusht-gate",
        &[
            r" & success per seed (\%) & mean $\pm$ SD \\",
            r"ceiling (5 retrains) & 75.6 / 76.0 / 70.4 / 64.4 / 76.8 & $72.6 \pm 5.25$ \\",
            r"$\thetaz$ (3 seeds)  & 52.4 / 58.0 / 63.2               & $57.9 \pm 5.40$ \\",
            // The caption prints t = 3.78 (reproduced) and p ≈ 0.018. Welch on the printed
            // per-seed rates (exact: 250 rollouts each, every rate a multiple of 0.4) gives
            // p = 0.01747 (df 4.23), which rounds to 0.017: the last digit differs. The
            // paper's p was presumably computed before its rates were rounded for print
            // (t = 3.7788, df 4.27 gives 0.0176); it is not recoverable from the table.
            r"\multicolumn{3}{@{}l}{seed-level Welch $t$ = 3.78, df = 4.2, $p{=}0.017$} \\",
        ],
    );
    let gap = result(d, "pusht-gap");
    assert_eq!(fixed(&gap["value"], 1), "14.8", "gap in points, paper:1341");
    assert_eq!(
        result(d, "pusht-separated")["value"],
        true,
        "every theta0 seed below every ceiling seed, paper:1342"
    );

    // Table tab:floors, paper:1205-1219, every row verbatim (headers included).
    assert_rows(
        d,
        "floor",
        &[
            r" & \multicolumn{4}{c}{executed slice (25 steps, primary)} & & \multicolumn{4}{c}{full plan (50 steps, diagnostic)} \\",
            r" & BRANCH & POST & PRE & TAIL & & BRANCH & POST & PRE & TAIL \\",
            r"floor (3 pairs) & $1.81\pm0.07$ & $2.01\pm0.08$ & $2.83\pm0.14$ & $7.27\pm0.97$ & & $1.83\pm0.06$ & $3.27\pm0.03$ & $3.44\pm0.11$ & $8.93\pm0.64$ \\",
            r"$\thetaz$ & 3.99 & 13.25 & 4.48 & 16.51 & & 9.70 & 16.86 & 6.03 & 22.73 \\",
            r"R200 & 3.45 & 7.21 & 4.10 & 15.90 & & 3.79 & 9.02 & 5.09 & 22.12 \\",
            r"R400 & 3.48 & 6.27 & 3.84 & 16.37 & & 3.80 & 8.06 & 4.72 & 22.76 \\",
            r"B50 & 3.96 & 14.09 & 4.54 & 20.58 & & 10.49 & 20.14 & 6.02 & 25.82 \\",
            r"B100 & 4.30 & 14.28 & 4.80 & 21.72 & & 11.96 & 20.46 & 6.45 & 26.93 \\",
            r"B200 & 5.25 & 15.84 & 5.70 & 23.44 & & 13.83 & 22.21 & 7.60 & 28.60 \\",
            r"B300 & 8.01 & 19.26 & 9.90 & 29.12 & & 19.82 & 26.84 & 13.73 & 33.49 \\",
            r"B400 & 7.97 & 18.68 & 11.56 & 30.15 & & 19.98 & 26.28 & 16.18 & 34.43 \\",
            r"FT200 & 3.92 & 12.23 & 4.31 & 16.12 & & 9.58 & 16.04 & 5.72 & 22.24 \\",
        ],
    );
    // The caption's theta0 BRANCH gap over the floor, paper:1200: 2.2 executed, 7.9 full.
    assert_eq!(fixed(&result(d, "branch-gap-exec")["value"], 1), "2.2");
    assert_eq!(fixed(&result(d, "branch-gap-full")["value"], 1), "7.9");
    // R200's full-plan closure in the text, paper:359 and paper:434: 75.1%.
    let full = result(d, "closure-act-full@model=r200");
    assert_eq!(fixed(&full["regions"]["BRANCH"]["closure_pct"], 1), "75.1");

    // Table tab:matrix, its behavior column ("% of gap closed"), paper:1597-1617. The closure
    // of a model is computed from the divergences of Table tab:floors, which are transcribed
    // as printed (2 decimals); for three ACT cells that rounding moves the last digit of the
    // ratio 100 * (3.99 - m) / (3.99 - 1.81), whose denominator, 2.18, is itself rounded.
    let closure = [
        r"\quad $\thetaz$ & +0.0",
        // paper:1601 prints +24.9; the printed inputs give 100 * 0.54 / 2.18 = 24.77.
        r"\quad redirect R200 & +24.8",
        r"\quad redirect R400 & +23.4",
        r"\quad ascent B200 & -57.8",
        // paper:1604 prints -182.3; the printed inputs give 100 * -3.98 / 2.18 = -182.57.
        r"\quad ascent B400 & -182.6",
        // paper:1605 prints +3.4; the printed inputs give 100 * 0.07 / 2.18 = 3.21.
        r"\quad FT200 & +3.2",
        // PushT (s1000), paper:1608-1611: exact.
        r"\quad $\thetaz$ & +0.0",
        r"\quad ascent @0.20 (frozen) & -2.0",
        // Exact; the paper labels this rung exploratory, and so does its artifact's status,
        // so dossier adds the exploratory marker.
        r"\quad ascent @0.50 (exploratory) & +39.5$^\dagger$",
        r"\quad FT200 & +5.9",
        // pi0.5, paper:1614-1617: exact.
        r"\quad $\thetaz$ & +0.0",
        r"\quad redirect (robot) & +88.2",
        r"\quad ascent (robot) & +35.3",
        r"\quad FT (robot) & +94.1",
    ];
    let got: Vec<String> = rows(d, "closure")
        .into_iter()
        .filter(|r| r.starts_with("\\quad"))
        .collect();
    let want: Vec<String> = closure.iter().map(|r| normalize(r)).collect();
    assert_eq!(got, want);

    // Every cell is confirmatory except the exploratory rung's, and the sidecar says so.
    let sidecar: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("paper-tables/tables/closure.tex.json")).unwrap(),
    )
    .unwrap();
    let exploratory: Vec<&str> = sidecar["cells"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["status"] != "confirmatory")
        .map(|c| c["audit"].as_str().unwrap())
        .collect();
    assert_eq!(exploratory, ["closure-pusht-ascent050"]);

    // The shipped ledger still verifies in the copy, and the rules find nothing over it and
    // the records of this run (R5: every artifact was recorded after the freeze).
    for args in [["ledger", "verify"], ["ledger", "rules"]] {
        let out = run_in(d, &[&["-C", "paper-tables"][..], &args[..]].concat());
        assert_eq!(out.code, 0, "{args:?}\n{}\n{}", out.stdout, out.stderr);
    }
    let rules = run_in(d, &["-C", "paper-tables", "ledger", "rules"]);
    assert!(rules.stderr.contains("0 findings"), "{}", rules.stdout);
}

/// The tables of the built-in `grid` template (the second transcription,
/// `tools/transcribe_grid.py`), every row compared with the paper's. The fixture drops the
/// paper's `\citep{…}` after a method's name (the fixture has no bibliography) and writes
/// `fine-tune (retain)` for the paper's `fine-tune $\retain$` (a macro of the paper's).
#[test]
fn grid_tables_reproduce_the_printed_numbers() {
    let dir = run_fixture();
    let d = dir.path();

    // Table tab:fourteen, paper:1411-1426. The bold AUC-dist is the template's decision
    // (`best: min`), not typed.
    assert_rows(
        d,
        "fourteen",
        &[
            r"method & recovery & AUC-dist & note \\",
            r"redirect (ours) & $+12$ to $+33\%$ & 0.210 & only positive-recovery method \\",
            r"fine-tune (retain) & $-3.5\%$ & 0.249 & control; seed range $-36$ to $+49$ \\",
            r"EU-$k$ & $-101\%$ & \textbf{0.008} & best evidence score; policy destroyed \\",
            r"Blindspot & $-97\%$ & 0.097 & prior regression-unlearning method \\",
            r"RMU & $-101\%$ & 0.109 & \\",
            r"NegGrad+ & $-101\%$ & 0.109 & \\",
            r"Fisher & $-101\%$ & 0.165 & \\",
            r"SimNPO & $-85\%$ & 0.156 & \\",
            r"NPO & $-68\%$ & 0.135 & closest mechanism sans calibration \\",
            r"SSD & $-98\%$ & 0.157 & \\",
            r"task-vector & $-94\%$ & 0.391 & moves \emph{away} from the null \\",
            r"GA / SCRUB / relabel & $-46$ to $-130\%$ & 0.025--0.8 & earlier batch, same pattern \\",
        ],
    );

    // Table tab:fairness, paper:1445-1455; redirect's reference row reads tab:fourteen's audits.
    assert_rows(
        d,
        "fairness",
        &[
            r"best-tuned baseline & mean SR & recovery & AUC-dist \\",
            r"redirect (ref) & --- & $+12$ to $+33\%$ & 0.21 \\",
            r"NPO+tether(10) & 0.168 & $-31\%$ & 0.119 \\",
            r"NPO+tether(3) & 0.128 & $-41\%$ & 0.108 \\",
            r"SimNPO & 0.118 & $-53\%$ & 0.070 \\",
            r"NegGrad+{+}tether(10) & 0.068 & $-63\%$ & \textbf{0.024} \\",
            r"SSD & 0.070 & $-63\%$ & 0.218 \\",
            r"GA+tether(10) & 0.047 & $-70\%$ & 0.040 \\",
            r"Blindspot & 0.035 & $-77\%$ & 0.098 \\",
        ],
    );

    // Table tab:pushtseeds, paper:1269-1281. The deltas are computed from the rollouts
    // (success rate of the edit minus its seed's theta0, 250 rollouts each): exact. The
    // ratio-0.50 rows are exploratory (over budget, guard-stopped), as the paper says in its
    // caption, so their cells carry the exploratory marker the paper's table leaves out.
    assert_rows(
        d,
        "pushtseeds",
        &[
            r"seed & operator & $\Delta$success (pts) & retain & forget & steps \\",
            r"s1000 & ascent @0.20 (frozen) & -0.4 & +6.1\% & +43.1\% & 200/200 \\",
            r"s1000 & ascent @0.50 & +8.0$^\dagger$ & +42.7$^\dagger$\% & +180.9$^\dagger$\% & 150$^\dagger$/200$^\dagger$ \\",
            r"s1000 & FT200 & +1.2 & +2.2\% & +2.8\% & 200/200 \\",
            r"s2000 & ascent @0.20 (frozen) & +3.6 & +11.3\% & +40.4\% & 200/200 \\",
            r"s2000 & ascent @0.50 & +11.6$^\dagger$ & +33.8$^\dagger$\% & +141.0$^\dagger$\% & 150$^\dagger$/200$^\dagger$ \\",
            r"s2000 & FT200 & -1.2 & +3.6\% & +3.7\% & 200/200 \\",
            r"s3000 & ascent @0.20 (frozen) & +1.6 & +19.1\% & +77.5\% & 200/200 \\",
            r"s3000 & ascent @0.50 & +2.4$^\dagger$ & +68.7$^\dagger$\% & +249.6$^\dagger$\% & 150$^\dagger$/200$^\dagger$ \\",
            r"s3000 & FT200 & -6.4 & +5.0\% & +1.5\% & 200/200 \\",
        ],
    );

    // Table tab:lrcliff, paper:1241-1252 (the group headings end in `\\[1pt]` and are not
    // compared; the second leaves out the paper's "at 100/200 steps", which its rows show).
    assert_rows(
        d,
        "lrcliff",
        &[
            r" & & retain & forget & collateral \\",
            r"\quad lr $10^{-6}$ & steps 200/200 & +0.07\% & +1.62\% & +1.59\% \\",
            r"\quad lr $2.5\times10^{-6}$ & steps 200/200 & +2.15\% & +2.77\% & +1.86\% \\",
            r"\quad lr $10^{-5}$ & steps 200/200 & +12.29\% & +9.51\% & +3.50\% \\",
            r"\quad ratio 0.20 & steps 100/200 & +40.3\% & +325.3\% & +126.3\% \\",
            r"\quad ratio 0.32 & steps 100/200 & +72.9\% & +403.9\% & +158.1\% \\",
            r"\quad ratio 0.50 & steps 100/200 & +110.4\% & +356.0\% & +145.1\% \\",
        ],
    );

    // Table tab:regions, paper:1737-1742: the frame shares are audit values too.
    assert_rows(
        d,
        "regions",
        &[
            r"region (frame share) & $\thetaz$ & FT200 & redirect R200 & ascent B300 \\",
            r"PRE (46.6\%) & 0.33 & 0.32 & 0.52 & 2.31 \\",
            r"\textbf{BRANCH} (8.6\%) & 0.26 & 0.21 & 1.07 & 2.19 \\",
            r"POST (7.8\%) & 0.20 & 0.17 & 0.68 & 1.27 \\",
            r"TAIL (37.0\%) & 0.17 & 0.13 & 0.20 & 1.30 \\",
        ],
    );

    // Table tab:pi05robot, paper:561-567: successes from the blind-scored trials of
    // tab:trials, the channels' mean and SD over 20 trials.
    assert_rows(
        d,
        "pi05robot",
        &[
            r" & succ. & release ($^\circ$) & grasp ($^\circ$) & carry (s) \\",
            r"ceiling       & 19/20 & $15.1\pm1.6$ & $-20.6\pm0.8$ & 2.95 \\",
            r"redirect (H)  & 17/20 & $14.3\pm1.5$ & $-16.6\pm5.8$ & 2.43 \\",
            r"FT (D)        & 18/20 & $13.8\pm2.3$ & $-15.0\pm8.8$ & 2.87 \\",
            r"ascent (F)    &  8/20 & $13.3\pm1.8$ & $-15.5\pm7.0$ & 2.33 \\",
            r"$\thetaz$ (B) &  2/20 & $11.3\pm1.5$ & $-17.2\pm5.9$ & 1.92 \\",
        ],
    );

    // The fixture's own decision table: its two freezes, each cell's provenance the hash of
    // the freeze's ledger line (sha256 of the line, as `sha256sum` computes it).
    let ledger = std::fs::read_to_string(d.join("paper-tables/dossier.ledger")).unwrap();
    let freezes: Vec<String> = ledger
        .lines()
        .filter(|l| l.contains(r#""kind":"freeze""#))
        .map(|l| dossier::base::canonical::sha256_hex(l.as_bytes()))
        .collect();
    assert_eq!(freezes.len(), 2);
    let sidecar: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("paper-tables/tables/decisions.tex.json")).unwrap(),
    )
    .unwrap();
    let mut hashes: Vec<String> = sidecar["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["hash"].as_str().unwrap().to_owned())
        .collect();
    hashes.dedup();
    assert_eq!(hashes, freezes);
    let rows = rows(d, "decisions");
    assert!(rows[1].contains("freeze&transcription&"), "{rows:?}");
    assert!(rows[2].contains("freeze&transcription-grid&"), "{rows:?}");

    // Every number in these tables is a cell of its sidecar: no digit is template text.
    for table in [
        "fourteen",
        "fairness",
        "pushtseeds",
        "lrcliff",
        "regions",
        "pi05robot",
    ] {
        let sidecar: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join(format!("paper-tables/tables/{table}.tex.json")))
                .unwrap(),
        )
        .unwrap();
        let tex =
            std::fs::read_to_string(d.join(format!("paper-tables/tables/{table}.tex"))).unwrap();
        // Each line's cells (split at `&`), with each sidecar cell's text taken out of the
        // line and column the sidecar names.
        let mut grid: Vec<Vec<String>> = tex
            .lines()
            .map(|l| l.split('&').map(str::to_owned).collect())
            .collect();
        for cell in sidecar["cells"].as_array().unwrap() {
            let text = cell["text"].as_str().unwrap();
            let line = cell["line"].as_u64().unwrap() as usize - 1;
            let column = cell["column"].as_u64().unwrap() as usize;
            let slot = &mut grid[line][column];
            assert!(slot.contains(text), "{table}: `{text}` is not in {slot:?}");
            *slot = slot.replacen(text, "", 1);
        }
        // What is left of the body rows' cells past the label column is LaTeX and text: the
        // only digits left are in the operators' names of tab:pushtseeds (`@0.20`, `FT200`).
        let body = tex.lines().position(|l| l.contains("\\midrule")).unwrap();
        let digits: Vec<&String> = grid[body..]
            .iter()
            .filter(|cells| cells.len() > 1)
            .flat_map(|cells| cells.iter().skip(1))
            .filter(|c| c.chars().any(|ch| ch.is_ascii_digit()))
            .filter(|c| !(table == "pushtseeds" && (c.contains('@') || c.contains("FT200"))))
            .collect();
        assert!(
            digits.is_empty(),
            "{table}: digits outside cells: {digits:?}"
        );
    }
}

#[test]
fn paper_tables_compile_with_pdflatex() {
    let Some(_) = crate::tables::pdflatex() else {
        return;
    };
    let dir = run_fixture();
    let tables = dir.path().join("paper-tables/tables");
    let mut names: Vec<String> = std::fs::read_dir(&tables)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".tex").map(str::to_owned)
        })
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "closure",
            "decisions",
            "fairness",
            "floor",
            "fourteen",
            "lrcliff",
            "pi05robot",
            "pusht-gate",
            "pushtseeds",
            "regions",
            "trials"
        ]
    );
    let build = tempfile::tempdir().unwrap();
    for name in &names {
        let tex = std::fs::read_to_string(tables.join(format!("{name}.tex"))).unwrap();
        if let Err(log) = crate::tables::compile(build.path(), name, &tex) {
            panic!("`{name}` does not compile:\n{tex}\n--- log ---\n{log}");
        }
    }
}
