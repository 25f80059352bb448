//! The subcommands of `planner`, one file each: its arguments and what it does with them.

pub(crate) mod bench;
pub(crate) mod bench_service;
pub(crate) mod plan;
pub(crate) mod serve;
