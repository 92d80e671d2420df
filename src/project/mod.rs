//! Reading and checking a campaign: the manifest format, the YAML loader with positioned
//! diagnostics, ids, matrices, selectors, templates in fields, splits, the table of audit kinds
//! and their fields, the validator, and the planner that orders the validated `Campaign`.

pub mod builtins;
pub mod campaign;
pub mod ids;
pub mod kinds;
pub mod loader;
pub mod manifest;
pub mod matrix;
pub mod planner;
pub mod reads;
pub mod resources;
pub mod schema;
pub mod selector;
pub mod splits;
pub mod template;
pub mod validator;
pub mod yaml;
