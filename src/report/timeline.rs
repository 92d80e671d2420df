//! The geometry of the page's drawings, computed here so the template only places shapes:
//! the campaign's timeline (every ledger entry a marker, every execution a span in the lane of
//! its declaration, the rules that order them as guides) and a figure series' small plot.
//!
//! Time runs left to right on a broken axis: spans and entries closer than a fiftieth of the
//! whole history are one stretch, drawn to scale (its width half its share of the time, half
//! its share of the events); the idle gaps between stretches are cut to a fixed break
//! labelled with how long they were. So a campaign run in two sittings a week
//! apart still shows each sitting, and every entry of a burst of freezes stays apart.

use std::collections::{BTreeMap, BTreeSet};
use std::time::UNIX_EPOCH;

use serde::Serialize;

use crate::archive::verify::Finding;
use crate::ledger::chain::{Kind, Ledger};
use crate::ledger::rules::{Execution, Statuses, status_str};
use crate::project::campaign::{Campaign, StageKind};
use crate::project::manifest::DeclaredStatus;

const LEFT: f64 = 230.0;
const PLOT: f64 = 900.0;
const RIGHT: f64 = 30.0;
const AXIS: f64 = 34.0;
const SUBROW: f64 = 18.0;
const LANE: f64 = 13.0;
const LANE_GAP: f64 = 2.0;
const BREAK: f64 = 26.0;
const MIN_STRETCH: f64 = 40.0;
/// Ledger markers closer than this many pixels go to another sub-row.
const MARK_SPACE: f64 = 14.0;
const MAX_SUBROWS: usize = 6;

/// The timeline drawing.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timeline {
    pub width: f64,
    pub height: f64,
    pub left: f64,
    /// Where the plot area begins and ends vertically (under the axis).
    pub top: f64,
    pub bottom: f64,
    /// The ledger's own lane.
    pub ledger_y: f64,
    pub ledger_h: f64,
    pub lanes: Vec<Lane>,
    pub marks: Vec<Mark>,
    pub spans: Vec<Span>,
    pub guides: Vec<Guide>,
    pub ticks: Vec<Tick>,
    pub breaks: Vec<Break>,
    /// Nothing happened: no ledger entry, no execution.
    pub empty: bool,
}

/// A lane: the stages of one declaration (a matrix's expansions share one).
#[derive(Debug, Clone, Serialize)]
pub struct Lane {
    pub label: String,
    /// The label cut to fit the margin.
    pub short: String,
    pub kind: &'static str,
    pub stages: usize,
    pub y: f64,
    pub h: f64,
}

/// A ledger entry.
#[derive(Debug, Clone, Serialize)]
pub struct Mark {
    pub seq: u64,
    pub kind: &'static str,
    pub id: String,
    pub at: String,
    pub x: f64,
    pub y: f64,
    /// A rule the entry takes part in was broken.
    pub violation: bool,
}

/// One execution.
#[derive(Debug, Clone, Serialize)]
pub struct Span {
    pub stage: String,
    pub execution: String,
    pub x: f64,
    pub w: f64,
    pub y: f64,
    pub h: f64,
    pub status: &'static str,
    /// `succeeded`, `failed`, `killed`, `missing_output`, or `no result`.
    pub outcome: String,
    pub start: String,
    pub end: Option<String>,
    /// It is an execution a rule judges and it broke that rule (a finding names its stage).
    pub violation: bool,
    /// A success of a key that succeeded before: a reproduction, which the rules do not judge.
    pub reproduction: bool,
}

/// A rule drawn as "this entry came before (or after) these executions".
#[derive(Debug, Clone, Serialize)]
pub struct Guide {
    pub rule: &'static str,
    pub x: f64,
    pub y1: f64,
    pub y2: f64,
    pub ok: bool,
    pub label: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Tick {
    pub x: f64,
    pub label: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Break {
    pub x: f64,
    pub w: f64,
    pub label: String,
}

/// One ordering a rule requires, said in words: the page's "Order" table.
#[derive(Debug, Clone, Serialize)]
pub struct Order {
    pub rule: &'static str,
    pub first: String,
    pub first_at: Option<String>,
    pub then: String,
    pub then_at: Option<String>,
    pub ok: bool,
    /// The findings that say otherwise.
    pub findings: Vec<String>,
}

impl Order {
    /// `first` (a description and its time) before `then`; kept when no finding says otherwise.
    fn new(
        rule: &'static str,
        first: (String, Option<String>),
        then: (String, Option<String>),
        findings: Vec<String>,
    ) -> Order {
        Order {
            rule,
            first: first.0,
            first_at: first.1,
            then: then.0,
            then_at: then.1,
            ok: findings.is_empty(),
            findings,
        }
    }
}

fn seconds(at: &str) -> Option<f64> {
    let t = humantime::parse_rfc3339(at).ok()?;
    Some(t.duration_since(UNIX_EPOCH).ok()?.as_secs_f64())
}

/// The broken time axis: stretches of activity drawn to scale, gaps between them cut.
struct Axis {
    /// (start, end, x, width) of each stretch.
    stretches: Vec<(f64, f64, f64, f64)>,
}

impl Axis {
    fn new(mut intervals: Vec<(f64, f64)>) -> Axis {
        intervals.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let (Some(first), Some(last)) = (
            intervals.first().map(|i| i.0),
            intervals.iter().map(|i| i.1).max_by(f64::total_cmp),
        ) else {
            return Axis {
                stretches: Vec::new(),
            };
        };
        let join = ((last - first) / 50.0).max(1.0);
        // (start, end, how many intervals)
        let mut merged: Vec<(f64, f64, usize)> = Vec::new();
        for (s, e) in intervals {
            match merged.last_mut() {
                Some(m) if s <= m.1 + join => {
                    m.1 = m.1.max(e);
                    m.2 += 1;
                }
                _ => merged.push((s, e, 1)),
            }
        }
        // A stretch's width is half its share of the time, half its share of what happened
        // in it: a burst of many short executions is not squeezed by a long quiet stretch.
        let n = merged.len() as f64;
        let free = (PLOT - BREAK * (n - 1.0) - MIN_STRETCH * n).max(0.0);
        let total: f64 = merged.iter().map(|m| m.1 - m.0).sum();
        let events: usize = merged.iter().map(|m| m.2).sum();
        let mut x = LEFT;
        let mut stretches = Vec::new();
        for (s, e, k) in merged {
            let time = if total > 0.0 {
                (e - s) / total
            } else {
                1.0 / n
            };
            let share = 0.5 * time + 0.5 * k as f64 / events as f64;
            let w = MIN_STRETCH + free * share;
            stretches.push((s, e, x, w));
            x += w + BREAK;
        }
        Axis { stretches }
    }

    /// The x of time `t` (seconds).
    fn x(&self, t: f64) -> f64 {
        for &(s, e, x, w) in &self.stretches {
            if t <= e {
                if t <= s || e <= s {
                    return if e <= s { x + w / 2.0 } else { x };
                }
                // A little room at both ends, so a marker at a stretch's edge is not cut.
                return x + 4.0 + (t - s) / (e - s) * (w - 8.0);
            }
        }
        self.stretches.last().map_or(LEFT, |&(_, _, x, w)| x + w)
    }
}

/// The first execution of each key (R1 judges these; a later one with a key already seen
/// reproduces it).
fn first_of_each_key(xs: &[Execution]) -> impl Iterator<Item = (usize, &Execution)> {
    let mut seen = BTreeSet::new();
    xs.iter()
        .enumerate()
        .filter(move |(_, x)| seen.insert(x.key.as_str()))
}

/// The first success of each key, with its index (R6 judges these).
fn first_successes(xs: &[Execution]) -> impl Iterator<Item = (usize, &Execution)> {
    let mut seen = BTreeSet::new();
    xs.iter()
        .enumerate()
        .filter(|(_, x)| x.outcome == Some(crate::store::record::Outcome::Succeeded))
        .filter(move |(_, x)| seen.insert(x.key.as_str()))
}

/// For each execution of stage `i`, whether it is one a rule judges and it broke that rule,
/// as the rules judge them (R1: the first execution of each key of a confirmatory run starts
/// after its preregistration's freeze; R3: the stage's first execution starts after every
/// amendment that affects it; R6: the first success of each key of a blind run ends before the
/// unseal). Only the rules a finding says the stage broke (`broke`) are looked at.
fn judged_broken(
    c: &Campaign,
    ledger: &Ledger,
    i: usize,
    xs: &[Execution],
    broke: &dyn Fn(&str) -> bool,
) -> Vec<bool> {
    let s = &c.stages[i];
    let mut out = vec![false; xs.len()];
    let at = |e: Option<&crate::ledger::chain::Entry>| e.and_then(|e| seconds(&e.at));
    let before = |x: &Execution, limit: Option<f64>| match (seconds(&x.start), limit) {
        (_, None) => true,
        (Some(t), Some(l)) => t < l,
        (None, Some(_)) => false,
    };
    if broke("R1") && s.status == Some(DeclaredStatus::Confirmatory) {
        let freeze = at(s.prereg.as_deref().and_then(|p| ledger.frozen(p)));
        for (k, x) in first_of_each_key(xs) {
            out[k] |= before(x, freeze);
        }
    }
    if broke("R3") && !xs.is_empty() {
        for (aid, d) in &c.decisions.amendments {
            if crate::ledger::frozen::selected(c, ledger, aid, d).contains(&i) {
                out[0] |= before(&xs[0], at(ledger.frozen(aid)));
            }
        }
    }
    if broke("R6")
        && let Some(reveal) = s
            .blind_to
            .as_deref()
            .and_then(|seal| at(ledger.find(Kind::Unseal, seal)))
    {
        for (k, x) in first_successes(xs) {
            out[k] |= x
                .end
                .as_deref()
                .and_then(seconds)
                .is_none_or(|e| e > reveal);
        }
    }
    out
}

/// `1 run`, `3 runs`.
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// `2h 5m`, `3d 4h`, `40s`.
fn duration(secs: f64) -> String {
    let s = secs.round() as u64;
    let (d, h, m) = (s / 86_400, s % 86_400 / 3_600, s % 3_600 / 60);
    if d > 0 {
        format!("{d}d {h}h")
    } else if h > 0 {
        format!("{h}h {m}m")
    } else if m > 0 {
        format!("{m}m {}s", s % 60)
    } else {
        format!("{}s", s % 60)
    }
}

/// `06:36:19` (UTC), with the date before it when it is not `day`'s, from an RFC 3339 time.
fn clock(at: &str, day: &mut String) -> String {
    let t = at.split('.').next().unwrap_or(at).trim_end_matches('Z');
    let (date, time) = t.split_once('T').unwrap_or(("", t));
    if date != day {
        *day = date.to_owned();
        format!("{date} {time}")
    } else {
        time.to_owned()
    }
}

/// Ticks closer than this many pixels are not labelled both.
const TICK_SPACE: f64 = 110.0;

fn round(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// The timeline and the orders the rules require.
pub fn build(
    c: &Campaign,
    ledger: &Ledger,
    statuses: &Statuses,
    executions: &[Vec<Execution>],
    findings: &[Finding],
) -> (Timeline, Vec<Order>) {
    let violated: BTreeMap<&str, BTreeSet<&str>> = findings
        .iter()
        .filter_map(|f| {
            f.code
                .strip_prefix("rule-")
                .map(|r| (r, f.subject.as_str()))
        })
        .fold(BTreeMap::new(), |mut m, (r, s)| {
            m.entry(r).or_insert_with(BTreeSet::new).insert(s);
            m
        });
    let broke = |rule: &str, subject: &str| violated.get(rule).is_some_and(|s| s.contains(subject));
    let findings_on = |rule: &str, subjects: &[&str]| -> Vec<String> {
        findings
            .iter()
            .filter(|f| {
                f.code.strip_prefix("rule-") == Some(rule) && subjects.contains(&f.subject.as_str())
            })
            .map(|f| f.message.clone())
            .collect()
    };

    // The axis.
    let mut intervals = Vec::new();
    for e in &ledger.entries {
        if let Some(t) = seconds(&e.at) {
            intervals.push((t, t));
        }
    }
    for xs in executions {
        for x in xs {
            if let Some(s) = seconds(&x.start) {
                let e = x.end.as_deref().and_then(seconds).unwrap_or(s).max(s);
                intervals.push((s, e));
            }
        }
    }
    let mut tl = Timeline {
        left: LEFT,
        empty: intervals.is_empty(),
        ..Timeline::default()
    };
    let axis = Axis::new(intervals);

    // Ledger markers, in sub-rows so that none hides another.
    let mut rows_end: Vec<f64> = Vec::new();
    let mut placed: Vec<(usize, f64)> = Vec::new();
    for e in &ledger.entries {
        let x = seconds(&e.at).map_or(LEFT, |t| axis.x(t));
        let row = match rows_end.iter().position(|&end| x >= end + MARK_SPACE) {
            Some(r) => r,
            None if rows_end.len() < MAX_SUBROWS => {
                rows_end.push(f64::NEG_INFINITY);
                rows_end.len() - 1
            }
            None => (e.seq as usize) % MAX_SUBROWS,
        };
        rows_end[row] = rows_end[row].max(x);
        placed.push((row, x));
    }
    let subrows = rows_end.len().max(1) as f64;
    tl.top = AXIS;
    tl.ledger_y = AXIS;
    tl.ledger_h = subrows * SUBROW + 6.0;

    // Lanes: one per declaration, runs first, in declaration order.
    let mut lane_of: Vec<usize> = vec![0; c.stages.len()];
    let mut keys: Vec<(StageKind, String)> = Vec::new();
    for kind in [
        StageKind::Run,
        StageKind::Audit,
        StageKind::Table,
        StageKind::Figure,
    ] {
        for (i, s) in c.stages.iter().enumerate() {
            if s.kind() != kind {
                continue;
            }
            let key = (kind, s.decl.clone());
            let lane = match keys.iter().position(|k| *k == key) {
                Some(l) => l,
                None => {
                    keys.push(key);
                    keys.len() - 1
                }
            };
            lane_of[i] = lane;
        }
    }
    let first_lane = tl.ledger_y + tl.ledger_h + 8.0;
    let lane_y = |l: usize| first_lane + l as f64 * (LANE + LANE_GAP);
    for (l, (kind, decl)) in keys.iter().enumerate() {
        let stages = lane_of
            .iter()
            .enumerate()
            .filter(|&(i, &x)| x == l && c.stages[i].kind() == *kind)
            .count();
        let short = if decl.chars().count() > 30 {
            format!("{}…", decl.chars().take(29).collect::<String>())
        } else {
            decl.clone()
        };
        tl.lanes.push(Lane {
            label: decl.clone(),
            short,
            kind: kind.as_str(),
            stages,
            y: round(lane_y(l)),
            h: LANE,
        });
    }
    tl.bottom = round(lane_y(keys.len()));
    tl.height = tl.bottom + AXIS;
    tl.width = LEFT + PLOT + RIGHT;

    // Spans: which executions each rule judges, and which of those broke it.
    for (i, xs) in executions.iter().enumerate() {
        let s = &c.stages[i];
        let broken = judged_broken(c, ledger, i, xs, &|r| broke(r, &s.id));
        let mut keys = BTreeSet::new();
        for (k, x) in xs.iter().enumerate() {
            // A success whose key succeeded before reproduces it; no rule judges it (a
            // failure is only a failure, and a first success after failures is judged).
            let reproduction = x.outcome == Some(crate::store::record::Outcome::Succeeded)
                && !keys.insert(x.key.as_str());
            let Some(start) = seconds(&x.start) else {
                continue;
            };
            let end = x.end.as_deref().and_then(seconds).unwrap_or(start);
            let (x1, x2) = (axis.x(start), axis.x(end.max(start)));
            tl.spans.push(Span {
                stage: s.id.clone(),
                execution: x.execution.clone(),
                x: round(x1),
                w: round((x2 - x1).max(2.0)),
                y: round(lane_y(lane_of[i]) + 2.0),
                h: LANE - 4.0,
                status: status_str(statuses.stages[i]),
                outcome: super::outcome_str(x.outcome),
                start: x.start.clone(),
                end: x.end.clone(),
                violation: broken[k],
                reproduction,
            });
        }
    }

    // Rules: guides and orders.
    let mut orders = Vec::new();
    let lanes_of = |stages: &[usize]| -> Option<(f64, f64)> {
        let ys: Vec<f64> = stages.iter().map(|&i| lane_y(lane_of[i])).collect();
        let lo = ys.iter().copied().min_by(f64::total_cmp)?;
        let hi = ys.iter().copied().max_by(f64::total_cmp)?;
        Some((lo, hi + LANE))
    };
    let first_start = |stages: &[usize]| -> Option<String> {
        stages
            .iter()
            .flat_map(|&i| executions[i].iter().map(|x| x.start.clone()))
            .min_by(|a, b| {
                seconds(a)
                    .unwrap_or(0.0)
                    .total_cmp(&seconds(b).unwrap_or(0.0))
            })
    };
    let guide = |tl: &mut Timeline, rule, seq: u64, stages: &[usize], ok, label: String| {
        let Some(pos) = ledger.entries.iter().position(|e| e.seq == seq) else {
            return;
        };
        let Some((_, hi)) = lanes_of(stages) else {
            return;
        };
        let (row, x) = placed[pos];
        tl.guides.push(Guide {
            rule,
            x: round(x),
            y1: round(tl.ledger_y + row as f64 * SUBROW + SUBROW),
            y2: round(hi),
            ok,
            label,
        });
    };
    // An order, and its guide from `entry` through the lanes of `stages` when the entry exists.
    let mut ordered = |tl: &mut Timeline,
                       order: Order,
                       entry: Option<&crate::ledger::chain::Entry>,
                       stages: &[usize],
                       label: String| {
        if let Some(e) = entry {
            guide(tl, order.rule, e.seq, stages, order.ok, label);
        }
        orders.push(order);
    };
    // R1: a confirmatory run executes only after its preregistration is frozen.
    for pid in c.decisions.preregs.keys() {
        let runs: Vec<usize> = c
            .stages
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                s.kind() == StageKind::Run
                    && s.prereg.as_deref() == Some(pid.as_str())
                    && s.status == Some(DeclaredStatus::Confirmatory)
            })
            .map(|(i, _)| i)
            .collect();
        if runs.is_empty() {
            continue;
        }
        let ids: Vec<&str> = runs.iter().map(|&i| c.stages[i].id.as_str()).collect();
        let freeze = ledger.frozen(pid).filter(|e| e.kind == Kind::Freeze);
        let order = Order::new(
            "R1",
            (
                format!("freeze of preregistration `{pid}`"),
                freeze.map(|e| e.at.clone()),
            ),
            (
                format!(
                    "the first execution of its {}",
                    count(runs.len(), "confirmatory run")
                ),
                first_start(&runs),
            ),
            findings_on("R1", &ids),
        );
        ordered(
            &mut tl,
            order,
            freeze,
            &runs,
            format!("R1: `{pid}` frozen before its confirmatory runs"),
        );
    }
    // R3: an amendment is frozen before the first execution of any run it affects.
    for (aid, d) in &c.decisions.amendments {
        let runs: Vec<usize> = crate::ledger::frozen::selected(c, ledger, aid, d)
            .into_iter()
            .filter(|&i| c.stages[i].kind() == StageKind::Run)
            .collect();
        if runs.is_empty() {
            continue;
        }
        let ids: Vec<&str> = runs.iter().map(|&i| c.stages[i].id.as_str()).collect();
        let entry = ledger.frozen(aid);
        let order = Order::new(
            "R3",
            (
                format!("freeze of amendment `{aid}`"),
                entry.map(|e| e.at.clone()),
            ),
            (
                format!(
                    "the first execution of the {} it affects",
                    count(runs.len(), "run")
                ),
                first_start(&runs),
            ),
            findings_on("R3", &ids),
        );
        ordered(
            &mut tl,
            order,
            entry,
            &runs,
            format!("R3: amendment `{aid}` frozen before what it affects"),
        );
    }
    // R5: an external confirmatory artifact is recorded after its preregistration's freeze.
    for (id, a) in &c.decisions.artifacts {
        let (Some(DeclaredStatus::Confirmatory), Some(p)) = (a.status, &a.prereg) else {
            continue;
        };
        let order = Order::new(
            "R5",
            (
                format!("freeze of preregistration `{p}`"),
                ledger.frozen(p).map(|e| e.at.clone()),
            ),
            (
                format!("the record of artifact `{id}`"),
                ledger.find(Kind::Record, id).map(|e| e.at.clone()),
            ),
            findings_on("R5", &[id.as_str()]),
        );
        ordered(&mut tl, order, None, &[], String::new());
    }
    // R6: a sealed file is unsealed only after every run blind to it has finished.
    for sid in c.decisions.seals.keys() {
        let runs: Vec<usize> = c
            .stages
            .iter()
            .enumerate()
            .filter(|(_, s)| s.blind_to.as_deref() == Some(sid.as_str()))
            .map(|(i, _)| i)
            .collect();
        let artifacts: Vec<&str> = c
            .decisions
            .artifacts
            .iter()
            .filter(|(_, a)| a.blind_to.as_deref() == Some(sid.as_str()))
            .map(|(id, _)| id.as_str())
            .collect();
        if runs.is_empty() && artifacts.is_empty() {
            continue;
        }
        let mut ids: Vec<&str> = runs.iter().map(|&i| c.stages[i].id.as_str()).collect();
        ids.extend(&artifacts);
        let unseal = ledger.find(Kind::Unseal, sid);
        // What R6 judges: the first success of each key (a later one reproduces it).
        let last_end = runs
            .iter()
            .flat_map(|&i| first_successes(&executions[i]).filter_map(|(_, x)| x.end.clone()))
            .max_by(|a, b| {
                seconds(a)
                    .unwrap_or(0.0)
                    .total_cmp(&seconds(b).unwrap_or(0.0))
            });
        let mut blind = Vec::new();
        if !runs.is_empty() {
            blind.push(count(runs.len(), "blind run"));
        }
        if !artifacts.is_empty() {
            blind.push(count(artifacts.len(), "blind artifact"));
        }
        let order = Order::new(
            "R6",
            (
                format!(
                    "the end of its {} (the first success of each key)",
                    blind.join(" and ")
                ),
                last_end,
            ),
            (
                format!("the unseal of `{sid}`"),
                unseal.map(|e| e.at.clone()),
            ),
            findings_on("R6", &ids),
        );
        ordered(
            &mut tl,
            order,
            unseal,
            &runs,
            format!("R6: `{sid}` unsealed after its blind runs ended"),
        );
    }

    // Ledger markers (a marker is a violation when an order it is part of is not kept).
    let bad_ids: BTreeSet<&str> = orders
        .iter()
        .filter(|o| !o.ok)
        .flat_map(|o| [o.first.as_str(), o.then.as_str()])
        .collect();
    for (e, &(row, x)) in ledger.entries.iter().zip(&placed) {
        let named = format!("`{}`", e.id);
        tl.marks.push(Mark {
            seq: e.seq,
            kind: e.kind.as_str(),
            id: e.id.clone(),
            at: e.at.clone(),
            x: round(x),
            y: round(tl.ledger_y + row as f64 * SUBROW + SUBROW / 2.0 + 3.0),
            violation: bad_ids.iter().any(|o| o.contains(&named)),
        });
    }

    // Ticks at each stretch's start (and end when there is room), breaks between stretches.
    let mut previous: Option<(f64, f64, f64, f64)> = None;
    let times: Vec<String> = {
        let mut t: Vec<String> = ledger.entries.iter().map(|e| e.at.clone()).collect();
        for xs in executions {
            for x in xs {
                t.push(x.start.clone());
                t.extend(x.end.clone());
            }
        }
        t
    };
    let nearest = |secs: f64| -> String {
        // The label is the recorded time nearest to the tick (the page never invents times).
        times
            .iter()
            .min_by(|a, b| {
                (seconds(a).unwrap_or(0.0) - secs)
                    .abs()
                    .total_cmp(&(seconds(b).unwrap_or(0.0) - secs).abs())
            })
            .cloned()
            .unwrap_or_default()
    };
    let mut day = String::new();
    let mut last_tick = f64::NEG_INFINITY;
    let mut tick = |tl: &mut Timeline, x: f64, secs: f64| {
        if x - last_tick < TICK_SPACE {
            return;
        }
        last_tick = x;
        tl.ticks.push(Tick {
            x: round(x),
            label: clock(&nearest(secs), &mut day),
        });
    };
    for &(s, e, x, w) in &axis.stretches {
        if let Some((_, pe, px, pw)) = previous {
            tl.breaks.push(Break {
                x: round(px + pw),
                w: BREAK,
                label: format!("+{}", duration(s - pe)),
            });
        }
        tick(&mut tl, x + 4.0, s);
        if e > s {
            tick(&mut tl, x + w - 4.0, e);
        }
        previous = Some((s, e, x, w));
    }
    (tl, orders)
}

/// A figure series' small plot: one point per x (its `y`, `center`, `q50` or `mean`), with a
/// whisker from its `lo`/`hi` (or `q25`/`q75`) where it has them.
#[derive(Debug, Clone, Serialize)]
pub struct Plot {
    pub width: f64,
    pub height: f64,
    pub points: Vec<PlotPoint>,
    /// The polyline through the points.
    pub line: String,
    pub y_min: String,
    pub y_max: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlotPoint {
    pub x: f64,
    pub y: f64,
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub label: String,
    pub value: String,
}

/// The plot of `points` (`None` when no point has a number to draw).
pub fn plot(points: &[super::Point]) -> Option<Plot> {
    let value = |p: &super::Point, role: &str| -> Option<(f64, String)> {
        p.values
            .iter()
            .find(|(r, _, _)| r == role)
            .and_then(|(_, text, _)| text.parse::<f64>().ok().map(|v| (v, text.clone())))
    };
    let first = |p: &super::Point, roles: &[&str]| roles.iter().find_map(|r| value(p, r));
    // (x, y, y as printed, lo, hi)
    type Row = (String, f64, String, Option<f64>, Option<f64>);
    let rows: Vec<Row> = points
        .iter()
        .filter_map(|p| {
            let (y, text) = first(p, &["y", "q50", "center", "mean", "median"])?;
            let pair = |a: &str, b: &str| Some((value(p, a)?.0, value(p, b)?.0));
            let spread = |c: &str, d: &str| {
                let (c, d) = (value(p, c)?.0, value(p, d)?.0);
                Some((c - d, c + d))
            };
            let (lo, hi) = pair("lo", "hi")
                .or_else(|| pair("q25", "q75"))
                .or_else(|| spread("center", "halfwidth"))
                .or_else(|| spread("mean", "sd"))
                .unzip();
            Some((p.x.clone(), y, text, lo, hi))
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    let all = rows
        .iter()
        .flat_map(|r| [Some(r.1), r.3, r.4])
        .flatten()
        .filter(|v| v.is_finite());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        return None;
    }
    // The labels are the drawn extremes; the box is padded only when they are one value.
    let (y_min, y_max) = (significant(lo), significant(hi));
    let (lo_box, hi_box) = if lo < hi {
        (lo, hi)
    } else {
        (lo - lo.abs().max(1.0), hi + hi.abs().max(1.0))
    };
    let (w, h, pad) = (320.0, 150.0, 24.0);
    let step = (w - 2.0 * pad) / (rows.len().max(2) - 1) as f64;
    let yof = |v: f64| round(h - pad - (v - lo_box) / (hi_box - lo_box) * (h - 2.0 * pad));
    let pts: Vec<PlotPoint> = rows
        .iter()
        .enumerate()
        .map(|(k, (x, y, text, l, u))| PlotPoint {
            x: round(
                pad + step * k as f64
                    + if rows.len() == 1 {
                        (w - 2.0 * pad) / 2.0
                    } else {
                        0.0
                    },
            ),
            y: yof(*y),
            lo: l.map(yof),
            hi: u.map(yof),
            label: x.clone(),
            value: text.clone(),
        })
        .collect();
    let line = pts
        .iter()
        .map(|p| format!("{},{}", p.x, p.y))
        .collect::<Vec<_>>()
        .join(" ");
    Some(Plot {
        width: w,
        height: h,
        points: pts,
        line,
        y_min: if lo < hi { y_min } else { String::new() },
        y_max,
    })
}

/// `v` with at most four significant digits, for an axis label (`0.4183`, `50.13`, `1.2e-5`).
fn significant(v: f64) -> String {
    if v == 0.0 {
        return "0".to_owned();
    }
    let exp = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&exp) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - exp).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_idle_gap_is_cut_and_both_sittings_keep_their_width() {
        let day = 86_400.0;
        let axis = Axis::new(vec![
            (0.0, 60.0),
            (30.0, 90.0),
            (7.0 * day, 7.0 * day + 60.0),
        ]);
        assert_eq!(axis.stretches.len(), 2);
        let (a, b) = (axis.stretches[0], axis.stretches[1]);
        assert!(a.3 >= MIN_STRETCH && b.3 >= MIN_STRETCH);
        assert!((b.2 - (a.2 + a.3) - BREAK).abs() < 1e-9);
        assert!(axis.x(45.0) > axis.x(0.0) && axis.x(45.0) < axis.x(90.0));
        assert!(axis.x(7.0 * day + 30.0) > a.2 + a.3);
        assert_eq!(duration(7.0 * day - 90.0), "6d 23h");
    }

    #[test]
    fn a_plot_scales_values_into_its_box_and_keeps_the_printed_digits() {
        let p = |x: &str, y: &str| crate::report::Point {
            x: x.to_owned(),
            values: vec![("y".to_owned(), y.to_owned(), String::new())],
        };
        let plot = plot(&[p("1", "0.5"), p("2", "1.5")]).unwrap();
        assert_eq!(plot.points[0].value, "0.5");
        assert!(plot.points[0].y > plot.points[1].y);
        assert_eq!(plot.y_min, "0.5");
        assert_eq!(plot.y_max, "1.5");
        // One value: one label, and it is the value.
        let one = super::plot(&[p("1", "0.56600000000000001")]).unwrap();
        assert_eq!((one.y_min.as_str(), one.y_max.as_str()), ("", "0.566"));
        assert_eq!(significant(50.12649987607587), "50.13");
        assert_eq!(significant(-0.5660000000000001), "-0.566");
    }
}
