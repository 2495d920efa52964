//! The JSON Schemas (`jsonschema` encoding) of `run.mcap`'s channels, so that Foxglove and
//! other MCAP readers plot the messages without a plug-in ([MCAP's well-known schema
//! encodings](https://mcap.dev/spec/registry#jsonschema)). Each message of [`crate::mcap`]
//! has one; the FrameTransform follows Foxglove's `foxglove.FrameTransform` (the name Foxglove
//! recognises it by; its quaternion is x, y, z, w).
//!
//! A float that is unknown in `ticks.csv` (NaN: a tick whose Torque never came) is `null`
//! in a message, so every float field admits `null`.

use serde_json::{json, Value};

/// A float, `null` when unknown.
fn num(description: &str) -> Value {
    json!({ "type": ["number", "null"], "description": description })
}

/// An array of `n` floats (each `null` when unknown).
fn floats(n: usize, description: &str) -> Value {
    json!({
        "type": "array",
        "items": { "type": ["number", "null"] },
        "minItems": n,
        "maxItems": n,
        "description": description,
    })
}

/// An array of `n` booleans.
fn bools(n: usize, description: &str) -> Value {
    json!({
        "type": "array",
        "items": { "type": "boolean" },
        "minItems": n,
        "maxItems": n,
        "description": description,
    })
}

fn int(description: &str) -> Value {
    json!({ "type": "integer", "minimum": 0, "description": description })
}

/// An integer, `null` when unknown.
fn opt_int(description: &str) -> Value {
    json!({ "type": ["integer", "null"], "minimum": 0, "description": description })
}

fn boolean(description: &str) -> Value {
    json!({ "type": "boolean", "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

/// An object schema titled `title` with `fields` (all required).
fn object(title: &str, description: &str, fields: &[(&str, Value)]) -> Value {
    let mut properties = serde_json::Map::new();
    for (name, schema) in fields {
        properties.insert((*name).to_string(), schema.clone());
    }
    let required: Vec<&str> = fields.iter().map(|(n, _)| *n).collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn tick_fields() -> [(&'static str, Value); 3] {
    [
        ("tick", int("tick k of the plant epoch")),
        (
            "epoch",
            int("plant epoch (changes when the plant restarts)"),
        ),
        ("t_s", num("t_k = k h, s")),
    ]
}

fn with_tick(extra: Vec<(&'static str, Value)>) -> Vec<(&'static str, Value)> {
    let mut f: Vec<(&'static str, Value)> = tick_fields().into_iter().collect();
    f.extend(extra);
    f
}

/// `(schema name, schema)` of a channel's messages.
pub type Schema = (&'static str, Value);

/// `/state`: the true q(k) and ω(k), and the measured ones.
#[must_use]
pub fn state() -> Schema {
    (
        "adrc.State",
        object(
            "adrc.State",
            "The plant's true attitude and rate at tick k, and what its sensor measured of them",
            &with_tick(vec![
                (
                    "q",
                    floats(4, "true attitude q(k), scalar first [q0, q1, q2, q3]"),
                ),
                (
                    "omega_rad_s",
                    floats(3, "true body angular velocity omega(k), rad/s"),
                ),
                (
                    "measured_q",
                    floats(
                        4,
                        "measured attitude (the controller's input), scalar first; equal to q \
                         unless [robustness] sets a sensor delay",
                    ),
                ),
                (
                    "measured_omega_rad_s",
                    floats(
                        3,
                        "measured body angular velocity (the controller's input), rad/s; equal \
                         to omega_rad_s unless [robustness] sets a gyro noise, bias or delay",
                    ),
                ),
            ]),
        ),
    )
}

/// `/reference`: q_d(k) and ω_d(t_k).
#[must_use]
pub fn reference() -> Schema {
    (
        "adrc.Reference",
        object(
            "adrc.Reference",
            "The desired attitude and rate at tick k",
            &with_tick(vec![
                ("q_d", floats(4, "desired attitude q_d(k), scalar first")),
                (
                    "omega_d_rad_s",
                    floats(3, "desired angular velocity omega_d(t_k), rad/s"),
                ),
            ]),
        ),
    )
}

/// `/error`: q̃(k), ω_e(k), β̃ and |q̃_v|.
#[must_use]
pub fn error() -> Schema {
    (
        "adrc.Error",
        object(
            "adrc.Error",
            "The attitude and rate errors at tick k (eq. (6))",
            &with_tick(vec![
                ("q_err", floats(4, "quaternion error q~(k), scalar first")),
                (
                    "omega_e_rad_s",
                    floats(3, "angular velocity error omega_e(k), rad/s"),
                ),
                ("beta_rad", num("error angle beta~ = 2 acos q~0, rad")),
                ("qv_norm", num("|q~_v|")),
            ]),
        ),
    )
}

/// `/torque`: commanded and applied torque, the bounds, the flags.
#[must_use]
pub fn torque() -> Schema {
    (
        "adrc.Torque",
        object(
            "adrc.Torque",
            "The torque commanded at tick k, the torque the plant applied, the actuator bounds \
             and the tick's flags",
            &with_tick(vec![
                ("torque_nm", floats(3, "commanded torque Gamma(k), N m")),
                (
                    "applied_torque_nm",
                    floats(
                        3,
                        "torque the plant applied over [t_(k-1), t_k] after saturation, N m",
                    ),
                ),
                ("bound_nm", floats(3, "actuator bound Gamma-bar, N m")),
                ("neg_bound_nm", floats(3, "-Gamma-bar, N m")),
                ("has_torque", boolean("Torque(k) reached the monitor")),
                (
                    "flags",
                    int("state.flags | torque.flags (adrc_common::flags)"),
                ),
                (
                    "deadline_missed",
                    boolean("the plant missed the torque deadline"),
                ),
                ("torque_held", boolean("the plant held the last torque")),
                (
                    "failsafe",
                    boolean("the plant applied zero torque (failsafe)"),
                ),
                (
                    "degraded",
                    boolean("the controller ran without feedforward"),
                ),
                ("saturated", bools(3, "the law saturated axis i")),
                (
                    "actuator_clipped",
                    boolean("the plant clipped the torque to the bound"),
                ),
                (
                    "schedule_slipped",
                    boolean("the plant re-anchored its schedule"),
                ),
            ]),
        ),
    )
}

/// `/estimate`: ζ̂ used at tick k.
#[must_use]
pub fn estimate() -> Schema {
    (
        "adrc.Estimate",
        object(
            "adrc.Estimate",
            "The ESO's estimate of the total disturbance used at tick k",
            &with_tick(vec![(
                "zeta_hat_nm",
                floats(3, "zeta-hat used at tick k, N m"),
            )]),
        ),
    )
}

/// `/disturbance`: Γ_d(t_k) and ζ(k).
#[must_use]
pub fn disturbance() -> Schema {
    (
        "adrc.Disturbance",
        object(
            "adrc.Disturbance",
            "The external disturbance and the true total disturbance (eq. (12)) at tick k",
            &with_tick(vec![
                (
                    "disturbance_nm",
                    floats(3, "external disturbance Gamma_d(t_k), N m"),
                ),
                ("zeta_nm", floats(3, "true total disturbance zeta(k), N m")),
            ]),
        ),
    )
}

/// `/timing`: a row of `timing.csv` (CLOCK_MONOTONIC, ns; `null` when unknown).
#[must_use]
pub fn timing() -> Schema {
    let ns = |d: &str| opt_int(&format!("{d}, ns (CLOCK_MONOTONIC); null when unknown"));
    (
        "adrc.Timing",
        object(
            "adrc.Timing",
            "Tick k's time stamps and durations, as timing.csv",
            &[
                ("tick", int("tick k")),
                ("epoch", int("plant epoch")),
                (
                    "state_publish_ns",
                    int("when the plant published State(k), ns"),
                ),
                (
                    "controller_receive_ns",
                    ns("when the controller received State(k)"),
                ),
                ("compute_ns", ns("the controller's compute time")),
                (
                    "torque_publish_ns",
                    ns("when the controller published Torque(k)"),
                ),
                ("plant_receive_ns", ns("when the plant received Torque(k)")),
                (
                    "loop_latency_ns",
                    ns("State(k) published -> Torque(k) received"),
                ),
                (
                    "state_hop_ns",
                    ns("State(k) published -> received by the controller"),
                ),
                (
                    "torque_hop_ns",
                    ns("Torque(k) published -> received by the plant"),
                ),
                ("estimate_age_ns", ns("age of the estimate used")),
                (
                    "tick_lateness_ns",
                    int("how late the plant woke for tick k, ns"),
                ),
            ],
        ),
    )
}

/// `/faults`: a loss, recovery or restart.
#[must_use]
pub fn fault() -> Schema {
    (
        "adrc.FaultEvent",
        object(
            "adrc.FaultEvent",
            "A process lost, recovered or restarted (the summary's faults)",
            &[
                ("event", string("lost, recovered or restarted")),
                ("process", string("plant, controller, observer or monitor")),
                ("tick", int("the tick of the event")),
                ("epoch", int("plant epoch of that tick")),
                ("t_s", num("t of that tick, s")),
                (
                    "how",
                    json!({ "type": ["string", "null"],
                            "description": "dead-node or silent (losses and recoveries)" }),
                ),
                (
                    "outage_s",
                    num("wall time of the outage, s (recoveries; null if unknown)"),
                ),
            ],
        ),
    )
}

/// `/tf`: `foxglove.FrameTransform` of the body frame in the world frame.
#[must_use]
pub fn frame_transform() -> Schema {
    let xyz = |names: &[&str], description: &str| {
        let fields: Vec<(&str, Value)> = names
            .iter()
            .map(|n| (*n, json!({ "type": "number" })))
            .collect();
        let mut o = object("", description, &fields);
        let m = o.as_object_mut().expect("an object");
        m.remove("$schema");
        m.remove("title");
        o
    };
    let mut timestamp = object(
        "",
        "Timestamp of the transform",
        &[
            ("sec", json!({ "type": "integer", "minimum": 0 })),
            (
                "nsec",
                json!({ "type": "integer", "minimum": 0, "maximum": 999_999_999 }),
            ),
        ],
    );
    for k in ["$schema", "title"] {
        timestamp.as_object_mut().expect("an object").remove(k);
    }
    (
        "foxglove.FrameTransform",
        object(
            "foxglove.FrameTransform",
            "A transform between two reference frames in 3D space: the body frame's attitude \
             q(k) in the world (inertial) frame",
            &[
                ("timestamp", timestamp),
                ("parent_frame_id", string("Name of the parent frame")),
                ("child_frame_id", string("Name of the child frame")),
                (
                    "translation",
                    xyz(&["x", "y", "z"], "Translation component"),
                ),
                (
                    "rotation",
                    xyz(&["x", "y", "z", "w"], "Rotation component (x, y, z, w)"),
                ),
            ],
        ),
    )
}
