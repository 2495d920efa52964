//! The SIGSTOP cases: each loop process frozen for 300 ms, the monitor for a second, then
//! SIGCONT; nothing restarts.

use crate::matrix::fault_test;
use crate::plan::Action;

#[test]
fn sigstop_of_the_controller_for_300_ms() {
    fault_test(Action::Freeze, &["controller"]);
}

#[test]
fn sigstop_of_the_observer_for_300_ms() {
    fault_test(Action::Freeze, &["observer"]);
}

#[test]
fn sigstop_of_the_plant_for_300_ms() {
    fault_test(Action::Freeze, &["plant"]);
}

#[test]
fn sigstop_of_the_monitor_for_1_s() {
    fault_test(Action::Freeze, &["monitor"]);
}
