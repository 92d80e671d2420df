//! Table stages: the LaTeX renderer (`latex`: cells, filters, placeholders, status markers,
//! sidecars) and the table job that feeds it audit results and writes `.tex` and `.tex.json`
//! (`table`).

pub mod latex;
pub mod table;
