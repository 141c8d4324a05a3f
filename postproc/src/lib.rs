//! Stage 3 of agglo (docs/methods.md §5): outcome classification, agglomerate
//! diagnostics, the study's tables, PNG figures and ParaView field output,
//! all computed from run files (`data-schema`) alone.
pub mod compare;
pub mod diag;
pub mod effective;
pub mod encounter;
pub mod ensemble;
pub mod make;
pub mod fields;
pub mod figures;
pub mod outcome;
pub mod runs;
pub mod summary;
