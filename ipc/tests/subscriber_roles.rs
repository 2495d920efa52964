//! A publisher tells which roles listen, not just how many ports: the plant waits for the
//! controller's and the monitor's State subscriptions, and another subscriber (a test's
//! injector) must not stand in for one of them.

use adrc_common::config::Config;
use adrc_common::sample::State;
use adrc_ipc::service::{cleanup_run, Stream};
use adrc_ipc::{LoopNode, Role};

/// Removes the run's shared memory however the test ends (nodes are dropped first).
struct Cleanup(String);

impl Drop for Cleanup {
    fn drop(&mut self) {
        let _ = cleanup_run(&self.0);
    }
}

#[test]
fn missing_subscribers_names_the_roles_not_yet_connected() {
    let prefix = format!("ipc-roles-{}", std::process::id());
    let _cleanup = Cleanup(prefix.clone());
    let config = Config::default();
    {
        let plant = LoopNode::new(&prefix, Role::Plant, &config).expect("plant node");
        let states = plant
            .outbox::<State>(Stream::State, false)
            .expect("State outbox");
        let wanted = [Role::Controller, Role::Monitor];
        assert_eq!(states.missing_subscribers(&wanted), wanted.to_vec());

        let injector = LoopNode::new(&prefix, Role::Injector, &config).expect("injector node");
        let _spy = injector
            .inbox::<State>(Stream::State, 4, false)
            .expect("injector's State inbox");
        let controller = LoopNode::new(&prefix, Role::Controller, &config).expect("controller");
        let _c = controller
            .inbox::<State>(Stream::State, 1, false)
            .expect("controller's State inbox");
        // Two State subscribers, but not the monitor.
        assert_eq!(states.subscribers(), 2);
        assert_eq!(states.missing_subscribers(&wanted), vec![Role::Monitor]);

        let monitor = LoopNode::new(&prefix, Role::Monitor, &config).expect("monitor node");
        let m = monitor
            .inbox::<State>(Stream::State, 16, false)
            .expect("monitor's State inbox");
        assert!(states.missing_subscribers(&wanted).is_empty());
        drop(m);
        assert_eq!(states.missing_subscribers(&wanted), vec![Role::Monitor]);
    }
    cleanup_run(&prefix).expect("cleanup");
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&format!("{prefix}_")))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
}
