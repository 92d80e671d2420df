//! Running the campaign: the executor (`executor`: targets, staleness, starting stages and
//! recording their ends), stage keys and staleness (`keys`), the order stages start in
//! (`scheduler`), what a run reports (`events`) and how it is shown (`reporter`), the launcher
//! interface and the local launcher (`launcher`), and the Slurm launcher (`slurm`).

pub mod events;
pub mod executor;
pub mod keys;
pub mod launcher;
pub mod reporter;
pub mod scheduler;
pub mod slurm;
