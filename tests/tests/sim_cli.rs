//! The `sim` binary as a user runs it: `sim --law both` writes every file docs/outputs.md and
//! its `--help` promise, each figure is a real, non-blank PNG, each law's run directory is what a
//! single-law run writes, and its summaries are what the in-process `simulate` returns (whose
//! numbers tests/tests/paper_scenario.rs pins). The `compare` and `figures` subcommands redraw
//! the same figures from the run directories. `--mcap` adds `run.mcap` and nothing else.
//!
//! `sim` has no IPC; the runs still go through `support::Run` for their directories, the
//! bounded waits and the logs shown on failure.

#[path = "sim_cli/figure_check.rs"]
mod figure_check;
#[path = "sim_cli/law_both.rs"]
mod law_both;
#[path = "sim_cli/mcap_output.rs"]
mod mcap_output;
#[path = "sim_cli/outputs.rs"]
mod outputs;
#[path = "sim_cli/png.rs"]
mod png;
#[path = "sim_cli/redraw.rs"]
mod redraw;
mod support;
