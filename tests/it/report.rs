//! The reviewer's HTML report (`dossier verify --report`, `dossier report`), checked in a real
//! headless Chromium: the rendered DOM (one timeline marker per ledger entry, one row per
//! stage, each finding of `--json`, every value of every table and figure), a screenshot that
//! is not blank, and Chromium's own network log (no request leaves the page). Without Chromium
//! the browser half of each test is skipped with a note, unless `DOSSIER_BROWSER_TESTS=require`
//! (CI), where a missing Chromium fails them.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use scraper::{Html, Selector};

use crate::archive::{archived, campaign, dossier, edit, files_of, pack, rebag, tar_of};
use crate::harness::Project;

/// A headless Chromium, as the tests start it.
pub(crate) struct Browser {
    bin: PathBuf,
}

/// The browser, or `None` (with a note) when there is none and none is required.
pub(crate) fn browser() -> Option<Browser> {
    let candidates = [
        std::env::var_os("DOSSIER_CHROMIUM").map(PathBuf::from),
        Some(PathBuf::from("/usr/bin/chromium")),
        Some(PathBuf::from("/usr/bin/chromium-browser")),
    ];
    let found = candidates.into_iter().flatten().find(|p| p.is_file());
    match found {
        Some(bin) => Some(Browser { bin }),
        None if std::env::var("DOSSIER_BROWSER_TESTS").as_deref() == Ok("require") => {
            panic!(
                "DOSSIER_BROWSER_TESTS=require, but no Chromium: install Debian's `chromium` or set DOSSIER_CHROMIUM"
            )
        }
        None => {
            eprintln!("note: no Chromium (/usr/bin/chromium): the browser checks are skipped");
            None
        }
    }
}

/// What the browser made of a page.
pub(crate) struct Seen {
    pub dom: Html,
    /// Every request the page made that is not to a `file:` or `data:` URL.
    pub external: Vec<String>,
}

impl Browser {
    fn command(&self, profile: &Path) -> Command {
        let mut c = Command::new(&self.bin);
        // As root in a container: no sandbox. No background networking, so that the network
        // log holds what the page asked for and nothing of the browser's own.
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-default-apps",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.display()));
        c
    }

    /// The DOM after load and script, and the page's requests from the network log.
    pub(crate) fn open(&self, page: &Path) -> Seen {
        let dir = tempfile::tempdir().unwrap();
        let netlog = dir.path().join("net.json");
        let out = self
            .command(&dir.path().join("profile"))
            .arg(format!("--log-net-log={}", netlog.display()))
            .arg("--dump-dom")
            .arg(format!("file://{}", page.display()))
            .output()
            .expect("run chromium");
        assert!(
            out.status.success(),
            "chromium --dump-dom failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let dom = String::from_utf8(out.stdout).unwrap();
        assert!(dom.contains("</html>"), "no DOM dumped:\n{dom}");
        Seen {
            dom: Html::parse_document(&dom),
            external: page_requests(&std::fs::read_to_string(&netlog).expect("a network log")),
        }
    }

    /// A PNG of the page's top `height` pixels, 1280 wide.
    pub(crate) fn screenshot(&self, page: &Path, png: &Path, height: u32) {
        let dir = tempfile::tempdir().unwrap();
        let out = self
            .command(&dir.path().join("profile"))
            .arg(format!("--window-size=1280,{height}"))
            .arg(format!("--screenshot={}", png.display()))
            .arg(format!("file://{}", page.display()))
            .output()
            .expect("run chromium");
        assert!(
            out.status.success() && png.is_file(),
            "chromium --screenshot failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// The URLs the page (not the browser) asked for that are not local: every request Chromium
/// started for a document loaded from `file://` (its network isolation key names the page's
/// origin), less `file:` and `data:` URLs.
fn page_requests(netlog: &str) -> Vec<String> {
    let log: serde_json::Value = serde_json::from_str(netlog).expect("the network log is JSON");
    let start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
        .as_u64()
        .expect("the log names URL_REQUEST_START_JOB");
    log["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"].as_u64() == Some(start))
        .filter(|e| {
            e["params"]["network_isolation_key"]
                .as_str()
                .is_some_and(|k| k.contains("file://"))
        })
        .filter_map(|e| e["params"]["url"].as_str())
        .filter(|u| !u.starts_with("file:") && !u.starts_with("data:"))
        .map(str::to_owned)
        .collect()
}

/// How many elements of the page match `css`.
pub(crate) fn select_all(seen: &Seen, css: &str) -> usize {
    select(&seen.dom, css).len()
}

fn select<'a>(dom: &'a Html, css: &str) -> Vec<scraper::ElementRef<'a>> {
    dom.select(&Selector::parse(css).unwrap()).collect()
}

fn attr(e: &scraper::ElementRef<'_>, name: &str) -> String {
    e.value().attr(name).unwrap_or_default().to_owned()
}

fn text(e: &scraper::ElementRef<'_>) -> String {
    e.text().collect::<String>()
}

/// What refers outside the page: a `src`, `href` (but to a `#fragment`), `srcset`, `action`,
/// `poster` or `data` attribute, a stylesheet link or an image, a `url()` but to the page's own
/// `#id`s, an `@import`, any `http://` or `https://` at all.
fn outside_references(dom: &Html, html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for e in select(dom, "*") {
        for (name, value) in e.value().attrs() {
            let refers = matches!(
                name,
                "src" | "href" | "srcset" | "action" | "poster" | "data" | "xlink:href"
            );
            if refers && !value.starts_with('#') {
                out.push(format!("<{} {name}=\"{value}\">", e.value().name()));
            }
        }
    }
    for e in select(dom, "link, img, iframe, object, embed, audio, video") {
        out.push(format!("a <{}> element", e.value().name()));
    }
    for css in html.split("url(").skip(1) {
        if !css.starts_with('#') {
            out.push(format!("url({:.40}", css));
        }
    }
    for bad in ["@import", "http://", "https://"] {
        if html.contains(bad) {
            out.push(format!("`{bad}` in the page"));
        }
    }
    out
}

/// The PNG is a picture, not a blank page: many pixels are neither white nor one colour.
fn assert_not_blank(png: &Path) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = &buf[..info.buffer_size()];
    let mut colours = BTreeSet::new();
    let mut inked = 0usize;
    for px in pixels.chunks(channels) {
        colours.insert(px[..3.min(px.len())].to_vec());
        if px[..3.min(px.len())].iter().any(|&c| c < 200) {
            inked += 1;
        }
    }
    let total = pixels.len() / channels;
    assert!(
        colours.len() > 20 && inked * 100 > total,
        "the screenshot looks blank: {} colours, {inked} of {total} pixels inked",
        colours.len()
    );
}

/// `dossier verify ARCHIVE --report PATH --json` in `dir`: (exit code, JSON, page bytes).
fn verify_with_report(
    dir: &Path,
    archive: &Path,
    page: &Path,
    extra: &[&str],
) -> (i32, serde_json::Value, Vec<u8>) {
    let mut args = vec![
        "verify",
        archive.to_str().unwrap(),
        "--json",
        "--report",
        page.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = dossier(dir, "0", &args);
    assert!(out.code == 0 || out.code == 1, "{}", out.stderr);
    let json = serde_json::from_str(&out.stdout).unwrap_or_else(|e| panic!("{e}\n{}", out.stdout));
    (
        out.code,
        json,
        std::fs::read(page).expect("the page is written"),
    )
}

/// `(code, subject, message)` of every finding of `verify --json`.
fn json_findings(json: &serde_json::Value) -> BTreeSet<(String, String, String)> {
    json["findings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["code"].as_str().unwrap().to_owned(),
                f["subject"].as_str().unwrap().to_owned(),
                f["message"].as_str().unwrap().to_owned(),
            )
        })
        .collect()
}

/// The findings the page lists, as `(code, subject, message)`.
fn page_findings(dom: &Html) -> BTreeSet<(String, String, String)> {
    select(dom, "tr[data-finding]")
        .iter()
        .map(|tr| {
            let cells = select_in(tr, "td");
            (attr(tr, "data-finding"), text(&cells[1]), text(&cells[2]))
        })
        .collect()
}

fn select_in<'a>(e: &scraper::ElementRef<'a>, css: &str) -> Vec<scraper::ElementRef<'a>> {
    e.select(&Selector::parse(css).unwrap()).collect()
}

/// What every page of a release must show, checked against the project it came from: a
/// marker and a row per ledger entry, a row per stage, every finding of `--json` and nothing
/// else, and for every table and figure one provenance row per value its sidecar lists.
pub(crate) fn assert_page_shows_everything(
    seen: &Seen,
    html: &str,
    project: &Path,
    stages: usize,
    json: &serde_json::Value,
) {
    let dom = &seen.dom;
    assert_eq!(
        seen.external,
        Vec::<String>::new(),
        "the page made requests"
    );
    assert_eq!(outside_references(dom, html), Vec::<String>::new());
    let ledger = std::fs::read_to_string(project.join("dossier.ledger")).unwrap_or_default();
    let entries = ledger.lines().count();
    let marks: Vec<String> = select(dom, "svg.timeline [data-ledger-seq]")
        .iter()
        .map(|m| attr(m, "data-ledger-seq"))
        .collect();
    let seqs: Vec<String> = (1..=entries).map(|n| n.to_string()).collect();
    assert_eq!(marks, seqs, "one timeline marker per ledger entry");
    assert_eq!(select(dom, "tr[data-ledger-entry]").len(), entries);
    assert_eq!(
        select(dom, "tr[data-stage]").len(),
        stages,
        "a row per stage"
    );
    assert_eq!(page_findings(dom), json_findings(json));
    let verdict = &select(dom, "#verdict")[0];
    let n = json["findings"].as_array().unwrap().len();
    assert_eq!(attr(verdict, "data-findings"), n.to_string());
    let said = text(verdict);
    if n == 0 {
        assert!(said.contains("verified: no finding"), "{said}");
    } else {
        assert!(
            said.contains(&format!("{n} finding{}", if n == 1 { "" } else { "s" })),
            "{said}"
        );
    }
    let head = json["ledger_head"].as_str().unwrap_or("no ledger");
    assert_eq!(text(&select(dom, "#ledger-head")[0]), head);
    for article in select(dom, "article[data-exhibit]") {
        let tex = attr(&article, "data-tex");
        let sidecar: serde_json::Value =
            serde_json::from_slice(&std::fs::read(project.join(format!("{tex}.json"))).unwrap())
                .unwrap();
        let cells = sidecar["cells"].as_array().unwrap();
        let rows = select_in(&article, "tr[data-provenance]");
        assert_eq!(rows.len(), cells.len(), "every value of `{tex}` is listed");
        for (row, cell) in rows.iter().zip(cells) {
            let shown = text(row);
            let Some(audit) = cell["audit"].as_str() else {
                continue;
            };
            assert!(shown.contains(audit), "{shown}");
            // The row links to its audit's block, which names the result's sha256.
            let link = select_in(row, "a[href]")
                .first()
                .map(|a| attr(a, "href"))
                .unwrap_or_default();
            let block = select(dom, &format!("tr[id='{}']", link.trim_start_matches('#')));
            let block = block.first().unwrap_or_else(|| panic!("no block `{link}`"));
            assert_eq!(attr(block, "data-audit-block"), audit);
            if let Some(hash) = cell["hash"].as_str() {
                assert!(text(block).contains(hash), "the result's sha256 is shown");
            }
        }
    }
}

#[test]
fn a_release_report_is_deterministic_self_contained_and_shows_every_entry_stage_and_value() {
    let p = campaign();
    let (_, identity, archive) = pack(&p, "1700000000", None);
    let dir = tempfile::tempdir().unwrap();
    let (code, json, first) = verify_with_report(
        dir.path(),
        &archive,
        &dir.path().join("a.html"),
        &["--recompute"],
    );
    assert_eq!(code, 0, "{json:#}");
    let (_, _, second) = verify_with_report(
        dir.path(),
        &archive,
        &dir.path().join("b.html"),
        &["--recompute"],
    );
    assert!(first == second, "the same archive gives the same page");
    let html = String::from_utf8(first).unwrap();
    assert!(html.contains(&identity), "the archive's identity is shown");
    assert!(html.contains("data-recompute=\"true\""));
    // The working project's page is the release's page, but for where it came from.
    let project_page = p.join("report.html");
    let out = dossier(
        p.path(),
        "0",
        &["report", "--out", project_page.to_str().unwrap()],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let project_html = std::fs::read_to_string(&project_page).unwrap();
    let stages = |h: &str| {
        let dom = Html::parse_document(h);
        select(&dom, "section#stages")
            .first()
            .map(|s| s.html())
            .unwrap()
    };
    assert_eq!(stages(&project_html), stages(&html));
    // A page on stdout too.
    let out = dossier(p.path(), "0", &["report"]);
    assert!(out.stdout.starts_with("<!DOCTYPE html>"));

    let Some(browser) = browser() else { return };
    let page = dir.path().join("a.html");
    let seen = browser.open(&page);
    // two runs, an audit, two tables
    assert_page_shows_everything(&seen, &html, p.path(), 5, &json);
    let predictions = select(&seen.dom, "tr[data-prediction]");
    assert!(predictions.is_empty(), "the plan declares no prediction");
    // The R1 guide: the freeze came before the confirmatory runs.
    let guides = select(&seen.dom, "[data-rule=R1]");
    assert_eq!(guides.len(), 1);
    assert_eq!(attr(&guides[0], "data-ok"), "true");
    // Every execution of the two runs is a span in the timeline.
    let runs = select(&seen.dom, "svg.timeline rect[data-stage^=train]");
    assert_eq!(runs.len(), 2);
    // The script ran (the page's hash allows it): the stage filter is shown.
    assert!(select(&seen.dom, "div.filters[hidden]").is_empty());
    let png = dir.path().join("a.png");
    browser.screenshot(&page, &png, 1400);
    assert_not_blank(&png);
}

#[test]
fn a_tampered_release_shows_exactly_the_findings_of_json_and_draws_the_broken_rule() {
    let p = campaign();
    let (bytes, _, _) = pack(&p, "1700000000", None);
    let mut f = files_of(&bytes);
    // A consistent forger moves the freeze after the runs: the ledger line stays canonical
    // (a time of the same length), the bag's manifests and head are recomputed.
    let ledger = String::from_utf8(archived(&f, "data/dossier.ledger").to_vec()).unwrap();
    let record = String::from_utf8(archived(&f, "data/records/train@seed=1.jsonl").to_vec())
        .unwrap_or_else(|_| panic!("a record of the first run"));
    let last_end = record
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v["end"].as_str().map(str::to_owned))
        .max()
        .expect("an ended line");
    let frozen: serde_json::Value = serde_json::from_str(ledger.lines().next().unwrap()).unwrap();
    let at = frozen["at"].as_str().unwrap().to_owned();
    let later = format!("2099{}", &last_end[4..]);
    assert_eq!(later.len(), at.len());
    edit(&mut f, "data/dossier.ledger", |b| {
        *b = String::from_utf8(b.clone())
            .unwrap()
            .replacen(&at, &later, 1)
            .into_bytes();
    });
    rebag(&mut f);
    let dir = tempfile::tempdir().unwrap();
    let archive = dir.path().join("t.tar");
    std::fs::write(&archive, tar_of(&f)).unwrap();
    let page = dir.path().join("t.html");
    let (code, json, html) = verify_with_report(dir.path(), &archive, &page, &[]);
    assert_eq!(code, 1);
    let codes: BTreeSet<String> = json_findings(&json).into_iter().map(|f| f.0).collect();
    assert!(codes.contains("rule-R1"), "{json:#}");
    let html = String::from_utf8(html).unwrap();
    assert!(html.contains("data-ok=\"false\""));

    let Some(browser) = browser() else { return };
    let seen = browser.open(&page);
    assert_page_shows_everything(&seen, &html, p.path(), 5, &json);
    let dom = &seen.dom;
    let n = json["findings"].as_array().unwrap().len();
    let title = text(&select(dom, "title")[0]);
    assert!(title.starts_with(&format!("{n} finding")), "{title}");
    // The broken rule is drawn as such: its guide, its order row, the runs' spans.
    let guide = select(dom, "[data-rule=R1]");
    assert_eq!(attr(&guide[0], "data-ok"), "false");
    let order = select(dom, "tr[data-order=R1]");
    assert_eq!(attr(&order[0], "data-ok"), "false");
    let violating = select(dom, "svg.timeline rect.violation");
    assert_eq!(violating.len(), 2, "both runs executed before the freeze");
    let png = dir.path().join("t.png");
    browser.screenshot(&page, &png, 1000);
    assert_not_blank(&png);
}

#[test]
fn strings_from_the_project_are_text_on_the_page_never_markup() {
    let evil = "<script>document.title='pwned'</script><img src=x onerror=alert(1)>";
    let manifest = format!(
        r#"preregistrations:
  plan:
    title: "{evil}"
    text: prereg/plan.md
    predictions:
      p1:
        text: "{evil}"
        rule: audits["s"].mean > 0
runs:
  gen:
    cmd: echo 1.5 > {{{{ outs.o }}}}
    outs: {{o: out/v.txt}}
    status: confirmatory
    prereg: plan
audits:
  s:
    kind: summary
    values: out("gen", "o")
tables:
  t:
    template: templates/t.tex.j2
    out: tables/t.tex
    context: {{label: "{evil}"}}
"#
    );
    let p = Project::with_manifest(&manifest)
        .file("prereg/plan.md", "# The plan\n")
        .file(
            "templates/t.tex.j2",
            "\\begin{tabular}{lc}\n{{ context.label }} & {{ audits.s.mean | num(2) }} \\\\\n\\end{tabular}\n",
        )
        .file(
            "archive/checklist.yaml",
            &format!("items:\n  - id: x\n    text: \"{evil}\"\n    require: [records]\n"),
        );
    let out = dossier(p.path(), "0", &["freeze", "plan", "--yes"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = dossier(p.path(), "0", &["run"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let page = p.join("r.html");
    let out = dossier(p.path(), "0", &["report", "--out", page.to_str().unwrap()]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(!html.contains("<script>document"), "escaped in the bytes");
    assert!(!html.contains("<img"), "escaped in the bytes");
    // The prediction says what its rule read, from the result.
    assert!(
        html.contains("read: <code>s.mean</code> = <code>1.5</code>"),
        "the value the rule read is shown"
    );

    let Some(browser) = browser() else { return };
    let seen = browser.open(&page);
    let dom = &seen.dom;
    // The page's own script only, no image, the title untouched, and the label shown as the
    // text it is: in the table, the prediction and the checklist.
    assert_eq!(select(dom, "script").len(), 1);
    assert!(select(dom, "img").is_empty());
    assert!(!text(&select(dom, "title")[0]).contains("pwned"));
    let cell = select(dom, "article[data-exhibit=t] table.grid-table td");
    assert_eq!(text(&cell[0]), evil);
    let prediction = select(dom, "tr[data-prediction=p1]");
    assert!(text(&prediction[0]).contains(evil));
    let item = select(dom, "tr[data-checklist=x]");
    assert!(text(&item[0]).contains(evil));
    assert_eq!(seen.external, Vec::<String>::new());
}

#[test]
fn the_network_check_catches_a_page_that_loads_from_outside() {
    // The check of the tests above, shown to fail: a page with an external image and style.
    let Some(browser) = browser() else { return };
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("x.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><head><link rel=stylesheet href=\"https://fonts.invalid/x.css\"></head><body><img src=\"http://images.invalid/x.png\"></body></html>",
    )
    .unwrap();
    let seen = browser.open(&page);
    assert_eq!(
        seen.external.iter().collect::<BTreeSet<_>>(),
        ["http://images.invalid/x.png", "https://fonts.invalid/x.css"]
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .iter()
            .collect::<BTreeSet<_>>()
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(
        outside_references(&seen.dom, &html).len(),
        6,
        "the DOM check catches it too (two attributes, two elements, both schemes)"
    );
}

/// The page's DOM as the bytes give it (no browser: what does not need one is checked
/// everywhere).
fn parsed(html: &str) -> Html {
    Html::parse_document(html)
}

#[test]
fn a_value_keeps_its_own_audit_after_a_header_that_breaks_a_line_inside_braces() {
    // `\makecell{..\\..}` starts a row where the renderer counts one: every value must still
    // link to the audit it came from.
    let manifest = r#"runs:
  a:
    cmd: echo 1 > {{ outs.o }}
    outs: {o: out/a.txt}
    status: exploratory
  b:
    cmd: echo 3.5 > {{ outs.o }}
    outs: {o: out/b.txt}
    status: exploratory
audits:
  sa: {kind: summary, values: 'out("a", "o")'}
  sb: {kind: summary, values: 'out("b", "o")'}
tables:
  t: {template: templates/t.tex.j2, out: tables/t.tex}
"#;
    let p = Project::with_manifest(manifest).file(
        "templates/t.tex.j2",
        "\\begin{tabular}{lc}\n\\toprule\ncondition & \\makecell{mean\\\\(seed 1)} \\\\\n\\midrule\nA & {{ audits.sa.mean | num(2) }} \\\\\nB & {{ audits.sb.mean | num(3) }} \\\\\n\\bottomrule\n\\end{tabular}\n",
    );
    let out = dossier(p.path(), "0", &["run"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let out = dossier(p.path(), "0", &["report"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let dom = parsed(&out.stdout);
    for (shown, audit) in [("1.00†", "sa"), ("3.500†", "sb")] {
        let cell = select(&dom, "td[data-cell]")
            .into_iter()
            .find(|td| text(td) == shown)
            .unwrap_or_else(|| panic!("no linked cell `{shown}`"));
        let row = select(&dom, &format!("tr[id='{}']", attr(&cell, "data-cell")));
        assert!(
            text(&row[0]).contains(audit),
            "`{shown}` links to `{audit}`"
        );
    }
}

#[test]
fn a_rejected_archive_gives_a_page_of_its_verdict_and_finding_only() {
    let dir = tempfile::tempdir().unwrap();
    let archive = dir.path().join("x.tar");
    std::fs::write(&archive, "hello\n").unwrap();
    let page = dir.path().join("x.html");
    let (code, json, html) = verify_with_report(dir.path(), &archive, &page, &[]);
    assert_eq!(code, 1);
    let html = String::from_utf8(html).unwrap();
    let dom = parsed(&html);
    let sections: Vec<String> = select(&dom, "section")
        .iter()
        .map(|s| attr(s, "id"))
        .collect();
    assert_eq!(sections, ["verdict", "findings"]);
    assert_eq!(page_findings(&dom), json_findings(&json));
    assert!(text(&select(&dom, "#verdict")[0]).contains("rejected"));
    // No tar identity, but the file's sha256, to compare a download with.
    use sha2::Digest as _;
    let sha: String = sha2::Sha256::digest(b"hello\n")
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(text(&select(&dom, "#file-sha256")[0]), sha);
}

#[test]
fn report_refuses_to_write_over_the_archive_or_into_a_missing_directory() {
    let p = campaign();
    let (bytes, _, archive) = pack(&p, "1700000000", None);
    for target in [archive.clone(), p.join("no/such/dir/r.html")] {
        let out = dossier(
            p.path(),
            "0",
            &[
                "verify",
                archive.to_str().unwrap(),
                "--report",
                target.to_str().unwrap(),
            ],
        );
        assert_eq!(out.code, 2, "{}", out.stderr);
        assert!(out.stderr.contains("report"), "{}", out.stderr);
    }
    assert_eq!(
        std::fs::read(&archive).unwrap(),
        bytes,
        "the archive is intact"
    );
    assert!(!p.join("no").exists());
    // Nor over a file of the project that is not a page.
    let lock = std::fs::read(p.join("dossier.lock")).unwrap();
    let out = dossier(p.path(), "0", &["report", "--out", "dossier.lock"]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert_eq!(std::fs::read(p.join("dossier.lock")).unwrap(), lock);
    // An earlier page is replaced.
    for _ in 0..2 {
        let out = dossier(p.path(), "0", &["report", "--out", "r.html"]);
        assert_eq!(out.code, 0, "{}", out.stderr);
    }
}

#[test]
fn a_declared_stage_never_run_is_no_green_verdict_in_the_project_or_its_release() {
    let p = campaign();
    // A second table, declared and never run.
    let manifest = std::fs::read_to_string(p.join("manifests/main.yaml")).unwrap();
    assert!(manifest.contains("  preds:\n"));
    std::fs::write(
        p.join("manifests/main.yaml"),
        manifest.replace(
            "  preds:\n",
            "  extra:\n    template: templates/t.tex.j2\n    out: tables/extra.tex\n    context: {audit: summary}\n  preds:\n",
        ),
    )
    .unwrap();
    let out = dossier(p.path(), "0", &["report"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let dom = parsed(&out.stdout);
    let refusals: Vec<String> = select(&dom, "[data-refusal]").iter().map(text).collect();
    assert!(
        refusals.iter().any(|r| r.contains("extra")),
        "pack's refusal is on the page: {refusals:?}"
    );
    assert_eq!(
        select(&dom, "#verdict.bad").len(),
        1,
        "the verdict is not green"
    );
    // Packed anyway: verify finds the table missing.
    let out = dossier(
        p.path(),
        "1700000000",
        &["pack", "--allow-stale", "--allow-findings"],
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let dir = tempfile::tempdir().unwrap();
    let (code, json, _) = verify_with_report(
        dir.path(),
        &p.join("t-1.tar"),
        &dir.path().join("r.html"),
        &[],
    );
    assert_eq!(code, 1);
    assert!(
        json_findings(&json)
            .iter()
            .any(|(c, _, m)| c == "stale-stage" && m.contains("`extra`")),
        "{json:#}"
    );
}
