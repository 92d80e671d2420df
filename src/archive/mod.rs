//! The release archive: the packer ([`pack`]) writes a deterministic BagIt bag in a
//! tar; the verifier ([`verify`]) checks one in a single streaming pass through the hardened
//! reader ([`tar_read`]), with the BagIt rules in [`bagit`] and the reproducibility checklist
//! in [`checklist`]; `verify --reexecute` runs drawn run stages again in a private copy of the
//! release ([`reexecute`]).

pub mod bagit;
pub mod checklist;
pub mod layout;
pub mod pack;
pub mod reexecute;
pub mod tar_read;
pub mod verify;
