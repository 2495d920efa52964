//! The per-run iceoryx2 setup: config with the run's global prefix, the node of a role, and
//! the one definition of each service's options (every role opens services through here, so
//! creator and openers always agree).

use std::fmt::Debug;
use std::time::Duration;

use adrc_common::config::Config as LoopConfig;
use adrc_common::replica::Replica;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use crate::channel::{Inbox, Outbox};

/// Why the transport could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The run prefix cannot name shared-memory files.
    #[error("invalid prefix {prefix:?}: {why}")]
    InvalidPrefix {
        /// The prefix given.
        prefix: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// Another process of the same role is running under this prefix.
    #[error("another {role} is already running with prefix {prefix:?}; stop it or pick another --prefix")]
    RoleTaken {
        /// The role (and replica: `controller-b`).
        role: String,
        /// The prefix.
        prefix: String,
    },
    /// A service exists with another sample layout (a binary built from other sources).
    #[error(
        "service {service:?} carries another sample layout than this binary's {type_name} \
         (a process built from a different version is running on this prefix)"
    )]
    IncompatibleLayout {
        /// The service.
        service: String,
        /// This binary's type name.
        type_name: &'static str,
    },
    /// Any other iceoryx2 failure, with the step that failed.
    #[error("{step}: {detail}")]
    Iceoryx {
        /// What was being done.
        step: String,
        /// iceoryx2's error.
        detail: String,
    },
}

pub(crate) fn iox(step: impl Into<String>, e: impl Debug) -> IpcError {
    IpcError::Iceoryx {
        step: step.into(),
        detail: format!("{e:?}"),
    }
}

/// The processes of the loop, and the test-only injector of bad samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Publishes `State`.
    Plant,
    /// Publishes `Torque`.
    Controller,
    /// Publishes `Estimate`.
    Observer,
    /// Subscribes to everything, publishes its progress.
    Monitor,
    /// Test tool: publishes malformed samples; not unique.
    Injector,
}

impl Role {
    /// The role's name, also its iceoryx2 node name and the name of its subscriber ports.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Observer => "observer",
            Role::Monitor => "monitor",
            Role::Injector => "injector",
        }
    }
}

/// "controller and monitor": roles for a message.
#[must_use]
pub fn role_names(roles: &[Role]) -> String {
    let v: Vec<&str> = roles.iter().map(|r| r.name()).collect();
    v.join(" and ")
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The sample streams of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `State`, plant → controller, monitor.
    State,
    /// `Torque`, controller → plant, observer, monitor.
    Torque,
    /// `Estimate`, observer → controller, monitor.
    Estimate,
    /// Monitor progress (last tick recorded), monitor → plant (lockstep flow control).
    Progress,
}

impl Stream {
    /// The last part of the service name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Stream::State => "state",
            Stream::Torque => "torque",
            Stream::Estimate => "estimate",
            Stream::Progress => "monitor-progress",
        }
    }
}

/// The monitor's progress: the last tick it has recorded, for lockstep flow control.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("adrc_loop::Progress.v1")]
pub struct Progress {
    /// Plant epoch the tick belongs to.
    pub epoch: u64,
    /// Last tick written to the log.
    pub tick: u64,
}

/// Checks that a run prefix can name files: 1–40 characters of `[A-Za-z0-9_-]`.
pub fn validate_prefix(prefix: &str) -> Result<(), IpcError> {
    let bad = |why| IpcError::InvalidPrefix {
        prefix: prefix.to_string(),
        why,
    };
    if prefix.is_empty() {
        return Err(bad("it is empty"));
    }
    // Listener sockets live at <root>/<prefix><id>.event and must fit a 108-byte sun_path.
    if prefix.len() > 40 {
        return Err(bad("it is longer than 40 characters"));
    }
    if !prefix
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(bad("only letters, digits, '_' and '-' are allowed"));
    }
    Ok(())
}

/// The iceoryx2 config of a run: the global prefix `<prefix>_` separates its shared-memory
/// files from every other run's (the root path alone does not, docs/design.md, Waiting and pinning).
pub fn iceoryx_config(prefix: &str) -> Result<iceoryx2::config::Config, IpcError> {
    validate_prefix(prefix)?;
    let mut c = iceoryx2::config::Config::default();
    c.global.prefix =
        FileName::new(format!("{prefix}_").as_bytes()).map_err(|e| iox("global prefix", e))?;
    Ok(c)
}

/// A role's iceoryx2 node, with the run's config and its service options.
#[derive(Debug)]
pub struct LoopNode {
    node: Node<ipc::Service>,
    role: Role,
    prefix: String,
    buffer: usize,
    _role_lock: Option<Notifier<ipc::Service>>,
}

impl LoopNode {
    /// Creates the node of `role` for the run `prefix`. Creating a node also removes the
    /// resources of dead nodes of this prefix (iceoryx2's default), so a restarted process
    /// rejoins after a SIGKILL without manual cleanup.
    ///
    /// Refuses with [`IpcError::RoleTaken`] when a live process already holds the role.
    pub fn new(prefix: &str, role: Role, config: &LoopConfig) -> Result<LoopNode, IpcError> {
        LoopNode::replica(prefix, role, Replica::A, config)
    }

    /// As [`LoopNode::new`], for replica `replica` of `role` (docs/design.md, Hot standby):
    /// replica A is the role itself (node `controller`), B its standby (node `controller-b`),
    /// each unique in the run.
    pub fn replica(
        prefix: &str,
        role: Role,
        replica: Replica,
        config: &LoopConfig,
    ) -> Result<LoopNode, IpcError> {
        let cfg = iceoryx_config(prefix)?;
        let name = format!("{}{}", role.name(), replica.suffix());
        let node = NodeBuilder::new()
            .name(&NodeName::new(&name).map_err(|e| iox("node name", e))?)
            .config(&cfg)
            .create::<ipc::Service>()
            .map_err(|e| iox(format!("creating the {} node", role.name()), e))?;
        // iceoryx2 installs its SIGINT/SIGTERM handler lazily, on the first wait: do it now, so
        // that a signal during setup already means "shut down cleanly".
        let _ = node.wait(Duration::ZERO);
        let mut n = LoopNode {
            node,
            role,
            prefix: prefix.to_string(),
            buffer: config.runtime.monitor_buffer_ticks as usize,
            _role_lock: None,
        };
        if role != Role::Injector {
            n._role_lock = Some(n.take_role(&name)?);
        }
        Ok(n)
    }

    /// One notifier slot per role (and replica): a second process of it cannot get it.
    fn take_role(&self, name: &str) -> Result<Notifier<ipc::Service>, IpcError> {
        let service = self.service_name(&format!("role/{name}"))?;
        let svc = self
            .node
            .service_builder(&service)
            .event()
            .max_notifiers(1)
            .max_listeners(4)
            .open_or_create()
            .map_err(|e| iox("opening the role service", e))?;
        svc.notifier_builder().create().map_err(|e| match e {
            iceoryx2::port::notifier::NotifierCreateError::ExceedsMaxSupportedNotifiers => {
                IpcError::RoleTaken {
                    role: name.to_string(),
                    prefix: self.prefix.clone(),
                }
            }
            other => iox("taking the role", other),
        })
    }

    /// The run prefix.
    #[must_use]
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The iceoryx2 node.
    #[must_use]
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// True once SIGINT or SIGTERM arrived (consumes the request: call it from one place).
    #[must_use]
    pub fn termination_requested(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    fn service_name(&self, stream: &str) -> Result<ServiceName, IpcError> {
        ServiceName::new(&format!("{}/{}", self.prefix, stream)).map_err(|e| iox("service name", e))
    }

    fn open_stream<T>(
        &self,
        stream: Stream,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        IpcError,
    >
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        let name = self.service_name(stream.name())?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            // Two replicas (hot standby) plus the test injector; the role lock keeps each
            // replica unique.
            .max_publishers(3)
            .max_subscribers(6)
            .max_nodes(12)
            // Every publisher keeps its last `monitor_buffer_ticks` samples, so that a monitor
            // that restarts gets what it missed while it was gone (`catch_up_inbox`); the
            // loop's own subscribers ask for none (`inbox`).
            .history_size(self.buffer)
            .subscriber_max_buffer_size(self.buffer)
            .subscriber_max_borrowed_samples(2)
            // A stalled subscriber (a frozen monitor) must never block a publisher: the oldest
            // sample in its queue is overwritten instead.
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| {
                use iceoryx2::service::builder::publish_subscribe::{
                    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
                };
                match e {
                    PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                        PublishSubscribeOpenError::IncompatibleTypes,
                    ) => IpcError::IncompatibleLayout {
                        service: name.to_string(),
                        type_name: std::any::type_name::<T>(),
                    },
                    other => iox(format!("opening service {name}"), other),
                }
            })
    }

    fn open_event(
        &self,
        stream: Stream,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, IpcError> {
        let name = self.service_name(&format!("{}/event", stream.name()))?;
        self.node
            .service_builder(&name)
            .event()
            .max_notifiers(2)
            .max_listeners(6)
            .max_nodes(12)
            .open_or_create()
            .map_err(|e| iox(format!("opening event service {name}"), e))
    }

    /// The publishing end of `stream`; `notify` when a subscriber blocks on events.
    pub fn outbox<T>(&self, stream: Stream, notify: bool) -> Result<Outbox<T>, IpcError>
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        let service = self.open_stream::<T>(stream)?;
        let publisher = service
            .publisher_builder()
            .create()
            .map_err(|e| iox(format!("creating the {} publisher", stream.name()), e))?;
        let notifier = if notify {
            let ev = self.open_event(stream)?;
            Some(
                ev.notifier_builder()
                    .create()
                    .map_err(|e| iox(format!("creating the {} notifier", stream.name()), e))?,
            )
        } else {
            None
        };
        Ok(Outbox::new(service, publisher, notifier))
    }

    /// The subscribing end of `stream`, queueing up to `buffer` samples (1 = newest only);
    /// `listen` attaches an event listener for the block/hybrid strategies. It receives only
    /// samples published after it connected: a restarted controller must not answer States
    /// from before its start.
    pub fn inbox<T>(
        &self,
        stream: Stream,
        buffer: usize,
        listen: bool,
    ) -> Result<Inbox<T>, IpcError>
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        self.subscribe(stream, buffer, 0, listen)
    }

    /// Like [`Self::inbox`], but it also asks each publisher for the last `history` samples it
    /// sent before this inbox connected (at most `buffer`), delivered at the publisher's next
    /// send or `update_connections`. For lockstep, where the plant waits for the very tick a
    /// restarted controller (observer) must answer, published before it came; in realtime a
    /// restarted process must not answer old samples, so there `history` is 0.
    pub fn inbox_with_history<T>(
        &self,
        stream: Stream,
        buffer: usize,
        history: usize,
        listen: bool,
    ) -> Result<Inbox<T>, IpcError>
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        self.subscribe(stream, buffer, history, listen)
    }

    /// Like [`Self::inbox`] with `buffer` = `runtime.monitor_buffer_ticks`, but it first
    /// receives each publisher's history: the last `monitor_buffer_ticks` samples it
    /// published, delivered when the publisher next publishes. For the recorder: a monitor
    /// back within that many ticks misses no sample (it drops those it already has).
    pub fn catch_up_inbox<T>(&self, stream: Stream) -> Result<Inbox<T>, IpcError>
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        self.subscribe(stream, self.buffer, self.buffer, false)
    }

    fn subscribe<T>(
        &self,
        stream: Stream,
        buffer: usize,
        history: usize,
        listen: bool,
    ) -> Result<Inbox<T>, IpcError>
    where
        T: Debug + Copy + ZeroCopySend + 'static,
    {
        let buffer = buffer.clamp(1, self.buffer);
        let service = self.open_stream::<T>(stream)?;
        // Named after the role, so that a publisher can tell which roles listen
        // (`Outbox::missing_subscribers`) rather than only how many ports do.
        let port_name = PortName::new(self.role.name()).map_err(|e| iox("port name", e))?;
        let subscriber = service
            .subscriber_builder()
            .name(&port_name)
            .buffer_size(buffer)
            .history_request(history.min(buffer))
            .create()
            .map_err(|e| iox(format!("creating the {} subscriber", stream.name()), e))?;
        let listener = if listen {
            let ev = self.open_event(stream)?;
            Some(
                ev.listener_builder()
                    .create()
                    .map_err(|e| iox(format!("creating the {} listener", stream.name()), e))?,
            )
        } else {
            None
        };
        Ok(Inbox::new(subscriber, listener))
    }
}

/// Removes what a run left in shared memory: the resources of its dead nodes and the
/// per-prefix management segment. For launchers and test harnesses, after every process of the
/// run has exited; live nodes are left alone. Returns the number of dead nodes cleaned.
pub fn cleanup_run(prefix: &str) -> Result<usize, IpcError> {
    let cfg = iceoryx_config(prefix)?;
    let mut alive = 0;
    let cleaned = sweep_nodes(&cfg, |_, _| alive += 1)?;
    if alive == 0 {
        // SAFETY: no live node of this prefix uses the segment any more (checked just above); it
        // only counts nodes and is recreated by the next node of the prefix.
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&cfg) }
            .map_err(|e| iox("removing the management segment", e))?;
    }
    Ok(cleaned)
}

/// Lists the nodes of a run: calls `on_alive` with each live node's name and id, removes the
/// resources of dead ones; returns how many dead nodes were cleaned.
fn sweep_nodes(
    cfg: &iceoryx2::config::Config,
    mut on_alive: impl FnMut(Option<&str>, NodeId),
) -> Result<usize, IpcError> {
    use iceoryx2::node::NodeView;
    let mut cleaned = 0;
    Node::<ipc::Service>::list(cfg, |state| {
        match state {
            NodeState::Alive(view) => {
                // iceoryx2 shows the id only as hex text (its value is crate-private).
                let id = u128::from_str_radix(&view.id().to_string(), 16).unwrap_or(0);
                on_alive(view.details().as_ref().map(|d| d.name().as_str()), id);
            }
            NodeState::Dead(view) => {
                cleaned += usize::from(view.try_remove_stale_resources().is_ok());
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| iox("listing nodes", e))?;
    Ok(cleaned)
}

/// An iceoryx2 node's unique id: a restarted process has a new one.
pub type NodeId = u128;

/// Liveness of the roles of a run, as iceoryx2 sees their nodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Liveness {
    /// A live plant node exists.
    pub plant: bool,
    /// A live controller node exists.
    pub controller: bool,
    /// A live observer node exists.
    pub observer: bool,
    /// A live monitor node exists.
    pub monitor: bool,
    /// The live node's id per role (plant, controller, observer, monitor), when alive: a
    /// different id than at the last reading means the process was restarted in between,
    /// however short its absence.
    pub node_ids: [Option<NodeId>; 4],
    /// A live standby (replica B) node exists: controller, observer.
    pub standby: [bool; 2],
    /// The live standby node's id: controller, observer.
    pub standby_node_ids: [Option<NodeId>; 2],
}

impl Liveness {
    /// Whether replica `replica` of `role` has a live node.
    #[must_use]
    pub fn is_alive(&self, role: Role, replica: Replica) -> bool {
        match (role, replica) {
            (Role::Plant, Replica::A) => self.plant,
            (Role::Controller, Replica::A) => self.controller,
            (Role::Observer, Replica::A) => self.observer,
            (Role::Monitor, Replica::A) => self.monitor,
            (Role::Controller, Replica::B) => self.standby[0],
            (Role::Observer, Replica::B) => self.standby[1],
            _ => false,
        }
    }
}

/// Lists the nodes of a run; dead ones are cleaned on the way.
pub fn liveness(prefix: &str) -> Result<Liveness, IpcError> {
    let cfg = iceoryx_config(prefix)?;
    let mut l = Liveness::default();
    sweep_nodes(&cfg, |name, id| {
        let standby = match name {
            Some("controller-b") => Some(0),
            Some("observer-b") => Some(1),
            _ => None,
        };
        if let Some(i) = standby {
            l.standby[i] = true;
            l.standby_node_ids[i] = Some(id);
            return;
        }
        let slot = match name {
            Some("plant") => (&mut l.plant, 0),
            Some("controller") => (&mut l.controller, 1),
            Some("observer") => (&mut l.observer, 2),
            Some("monitor") => (&mut l.monitor, 3),
            _ => return,
        };
        *slot.0 = true;
        l.node_ids[slot.1] = Some(id);
    })?;
    Ok(l)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_are_checked() {
        assert!(validate_prefix("adrc-run_42").is_ok());
        for bad in ["", "a/b", "a b", &"x".repeat(41)] {
            assert!(validate_prefix(bad).is_err(), "{bad:?}");
        }
    }
}
