//! A sample layout of another version is refused at connect. Its own module: it needs no
//! running loop, only the injector holding the State service with the other layout.

use std::ffi::OsString;

use adrc_common::config::Mode;

use super::harness::{injector, process_args, QUICK_TIMEOUT};
use crate::support::{bin, describe, machine_serial, scenario, Run};

/// The injector holds `<prefix>/state` with `adrc_loop::State.v3`; the real controller, plant
/// and monitor must each refuse to connect: exit 2, naming the service and "another sample
/// layout".
#[test]
fn a_sample_layout_of_another_version_is_refused_at_connect() {
    let _serial = machine_serial();
    let mut run = Run::new("other-layout");
    let config = run.write_config("config.toml", &scenario(1.0, Mode::Realtime));
    let args: Vec<OsString> = vec![
        "--prefix".into(),
        run.prefix.clone().into(),
        "--other-layout".into(),
        "--config".into(),
        config.clone().into(),
    ];
    run.spawn("inject", &injector(), args);
    let held = run.wait_stdout("inject", "adrc-inject: holding", QUICK_TIMEOUT);
    eprintln!("{}", held.trim());
    let service = format!("\"{}/state\"", run.prefix);
    let prefix = run.prefix.clone();
    for binary in ["controller", "plant", "monitor"] {
        let out = run.path(&format!("out-{binary}"));
        let args = process_args(binary, &config, &prefix, &out);
        let status = run.run_tool(binary, &bin(binary), args, QUICK_TIMEOUT);
        let stderr = run.stderr(binary);
        eprintln!("{binary}: {}", describe(status));
        eprintln!("{}", stderr.trim());
        assert_eq!(
            status.code(),
            Some(2),
            "{binary} on a prefix whose State service has another layout: expected exit 2, \
             got {}; stderr:\n{stderr}",
            describe(status)
        );
        let line = format!("{binary}: error: ");
        assert!(
            stderr.contains(&line) && stderr.contains(&service),
            "{binary}: the error does not name the service {service}:\n{stderr}"
        );
        assert!(
            stderr.contains("another sample layout"),
            "{binary}: the error does not say \"another sample layout\":\n{stderr}"
        );
    }
    run.terminate("inject");
    run.expect_success("inject", QUICK_TIMEOUT);
    run.finish();
}
