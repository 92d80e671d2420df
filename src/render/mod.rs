//! Table stages: the LaTeX renderer (`latex`: cells, filters, placeholders, status markers,
//! sidecars) and the table job that feeds it audit results and writes `.tex` and `.tex.json`
//! (`table`); the decision rows of the `ledger` global (`decisions`); and the lint that finds
//! numbers typed by hand that equal a computed value (`typed`).

pub mod decisions;
pub mod latex;
pub mod table;
pub mod typed;
