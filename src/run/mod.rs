//! Running the campaign: the scheduler and stage keys (`executor`), the launcher interface and
//! the local launcher (`launcher`), and the Slurm launcher (`slurm`).

pub mod executor;
pub mod launcher;
pub mod slurm;
