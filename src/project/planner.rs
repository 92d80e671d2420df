//! The planner: the DAG of expanded stages.
//!
//! Edges run from the stage that declares an output to every stage that reads it: through
//! `out()`, an audit reference, or a dependency path equal to (or inside) a declared output.
//! A cycle is an error that prints the cycle, `a -> b -> a`.

use std::collections::BTreeSet;

use petgraph::algo::tarjan_scc;
use petgraph::graph::{DiGraph, NodeIndex};

use crate::base::diagnostic::Diagnostic;
use crate::project::campaign::{Campaign, Stage};

/// The DAG's edges and an order to run it in.
#[derive(Debug, Default)]
pub struct Plan {
    /// `(producer, consumer)`, sorted and unique.
    pub edges: Vec<(usize, usize)>,
    /// Every stage once, producers before consumers, otherwise in declaration order.
    pub order: Vec<usize>,
}

/// Plans the stages of `campaign`, or reports every cycle and returns `None`.
pub fn plan(campaign: &Campaign, diags: &mut Vec<Diagnostic>) -> Option<Plan> {
    let stages = &campaign.stages;
    let producers = campaign.producers();
    let mut edges = BTreeSet::new();
    for (i, s) in stages.iter().enumerate() {
        for &j in &s.after {
            edges.insert((j, i));
        }
        for dep in &s.deps {
            if let Some(j) = producers.of_or_above(dep) {
                edges.insert((j, i));
            }
        }
    }
    match stable_order(stages.len(), &edges) {
        Some(order) => Some(Plan {
            edges: edges.into_iter().collect(),
            order,
        }),
        None => {
            let mut graph: DiGraph<usize, ()> = DiGraph::with_capacity(stages.len(), edges.len());
            let nodes: Vec<NodeIndex> = (0..stages.len()).map(|i| graph.add_node(i)).collect();
            for &(a, b) in &edges {
                graph.add_edge(nodes[a], nodes[b], ());
            }
            report_cycles(&graph, stages, diags);
            None
        }
    }
}

/// Kahn's algorithm, always taking the earliest-declared ready stage, so the order is the
/// declaration order wherever dependencies allow; `None` when there is a cycle.
fn stable_order(n: usize, edges: &BTreeSet<(usize, usize)>) -> Option<Vec<usize>> {
    let mut indegree = vec![0usize; n];
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(a, b) in edges {
        indegree[b] += 1;
        out[a].push(b);
    }
    let mut ready: BTreeSet<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(i) = ready.pop_first() {
        order.push(i);
        for &j in &out[i] {
            indegree[j] -= 1;
            if indegree[j] == 0 {
                ready.insert(j);
            }
        }
    }
    (order.len() == n).then_some(order)
}

fn report_cycles(graph: &DiGraph<usize, ()>, stages: &[Stage], diags: &mut Vec<Diagnostic>) {
    let mut seen_shapes = BTreeSet::new();
    for scc in tarjan_scc(graph) {
        let self_loop = scc.len() == 1 && graph.contains_edge(scc[0], scc[0]);
        if scc.len() < 2 && !self_loop {
            continue;
        }
        let members: BTreeSet<usize> = scc.iter().map(|n| graph[*n]).collect();
        let Some(&start) = members.iter().next() else {
            continue;
        };
        let cycle = find_cycle(graph, start, &members);
        // A matrix repeats one cycle per expansion; report each shape of declarations once.
        let shape: Vec<&str> = cycle.iter().map(|&i| stages[i].decl.as_str()).collect();
        if !seen_shapes.insert(shape) {
            continue;
        }
        let mut names: Vec<&str> = cycle.iter().map(|&i| stages[i].id.as_str()).collect();
        names.push(&stages[start].id);
        let first = &stages[start];
        diags.push(
            Diagnostic::at(
                format!("dependency cycle: {}", names.join(" -> ")),
                first.file,
                first.loc,
            )
            .with_hint("a stage cannot read, even indirectly, what it produces"),
        );
    }
}

/// A cycle through `start` inside `members`, as stage numbers (without repeating `start`).
fn find_cycle(graph: &DiGraph<usize, ()>, start: usize, members: &BTreeSet<usize>) -> Vec<usize> {
    let index_of = |i: usize| NodeIndex::new(i);
    // Depth-first search with sorted successors, so the reported cycle is deterministic.
    let mut path = vec![start];
    let mut visited = BTreeSet::from([start]);
    let mut stack: Vec<Vec<usize>> = vec![successors(graph, index_of(start), members)];
    while let Some(next) = stack.last_mut() {
        match next.pop() {
            Some(n) if n == start => return path,
            Some(n) if visited.insert(n) => {
                path.push(n);
                stack.push(successors(graph, index_of(n), members));
            }
            Some(_) => {}
            None => {
                stack.pop();
                path.pop();
            }
        }
    }
    vec![start]
}

fn successors(graph: &DiGraph<usize, ()>, n: NodeIndex, members: &BTreeSet<usize>) -> Vec<usize> {
    let mut s: Vec<usize> = graph
        .neighbors(n)
        .map(|m| graph[m])
        .filter(|m| members.contains(m))
        .collect();
    s.sort_unstable_by(|a, b| b.cmp(a));
    s.dedup();
    s
}
