//! The SIGKILL cases: each process killed at the test's T and restarted by the launcher, and the
//! controller and the observer killed at once.

use crate::matrix::fault_test;
use crate::plan::Action;

#[test]
fn sigkill_of_the_controller_then_restart() {
    fault_test(Action::Kill, &["controller"]);
}

#[test]
fn sigkill_of_the_observer_then_restart() {
    fault_test(Action::Kill, &["observer"]);
}

#[test]
fn sigkill_of_the_plant_then_restart() {
    fault_test(Action::Kill, &["plant"]);
}

#[test]
fn sigkill_of_the_monitor_then_restart() {
    fault_test(Action::Kill, &["monitor"]);
}

#[test]
fn sigkill_of_controller_and_observer_at_once() {
    fault_test(Action::Kill, &["controller", "observer"]);
}
