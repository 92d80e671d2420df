//! `dossier graph`: the campaign's DAG as text or Graphviz dot.

use std::fmt::Write as _;

use crate::project::campaign::{Campaign, StageKind};

/// One line per stage in dependency order: `id (kind) <- inputs`.
pub fn text(c: &Campaign) -> String {
    let inputs = c.inputs_of();
    let mut out = String::new();
    for &i in &c.order {
        let s = &c.stages[i];
        let _ = write!(out, "{} ({})", s.id, s.kind().as_str());
        if !inputs[i].is_empty() {
            let names: Vec<&str> = inputs[i].iter().map(|&j| c.stages[j].id.as_str()).collect();
            let _ = write!(out, " <- {}", names.join(", "));
        }
        out.push('\n');
    }
    out
}

/// A Graphviz digraph; runs are boxes, audits ellipses, tables notes.
pub fn dot(c: &Campaign) -> String {
    let mut out = String::from("digraph dossier {\n  rankdir=LR;\n");
    for &i in &c.order {
        let s = &c.stages[i];
        let shape = match s.kind() {
            StageKind::Run => "box",
            StageKind::Audit => "ellipse",
            StageKind::Table => "note",
        };
        let _ = writeln!(out, "  {} [shape={shape}];", quote(&s.id));
    }
    for &(a, b) in &c.edges {
        let _ = writeln!(
            out,
            "  {} -> {};",
            quote(&c.stages[a].id),
            quote(&c.stages[b].id)
        );
    }
    out.push_str("}\n");
    out
}

fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
}
