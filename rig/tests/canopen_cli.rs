//! `hisrig can busload --protocol canopen` and `hisrig canopen ...` as a user
//! runs them, without a bus: the CANopen frame table and its total, a rate
//! above the budget (exit 1), bad arguments (exit 2, naming the argument, the
//! value and the range), and the bus lock: writing commands refuse while a run
//! holds the interface, read-only ones warn. (Against the simulated CANopen
//! rig over vcan: other tests.)

use std::path::Path;
use std::process::{Command, Output};

use hisrig_drivers::canopen::bus_lock::BusLock;

/// An interface name no machine has, so nothing reaches a real bus.
const NO_IFACE: &str = "hisrigtest0";

fn hisrig_in(lock_dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .env("HISRIG_LOCK_DIR", lock_dir)
        .output()
        .expect("hisrig runs")
}

fn hisrig(args: &[&str]) -> Output {
    let dir = tempfile::tempdir().unwrap();
    hisrig_in(dir.path(), args)
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The exit code, asserting the message on stderr contains every one of `needles`.
fn assert_fails(o: &Output, code: i32, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{}\n{err}", stdout(o));
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

/// The percentage of the `total:` line.
fn total_percent(out: &str) -> f64 {
    let line = out
        .lines()
        .find(|l| l.starts_with("total: "))
        .unwrap_or_else(|| panic!("no total line in:\n{out}"));
    line["total: ".len()..]
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn canopen_busload_prints_every_frame_and_the_total_within_the_budget() {
    let o = hisrig(&["can", "busload", "--protocol", "canopen"]);
    let out = stdout(&o);
    assert!(o.status.success(), "{out}\n{}", stderr(&o));
    assert!(
        out.starts_with("worst-case CANopen bus load at a 1000 Hz SYNC on a 1000 kbit/s"),
        "{out}"
    );
    for frame in [
        "SYNC",
        "left axis RPDO1",
        "right axis TPDO1",
        "forces TPDO1",
        "forces TPDO2",
        "master heartbeat",
    ] {
        assert!(out.contains(frame), "{frame} missing:\n{out}");
    }
    assert!(out.contains("0x080"), "{out}");
    let total = total_percent(&out);
    assert!(total > 30.0 && total <= 70.0, "{total}");
    assert!(
        out.contains("(budget 70 %, canopen.busload_budget)"),
        "{out}"
    );
    // The rows add up to the total.
    let sum: f64 = out
        .lines()
        .skip(2)
        .take_while(|l| !l.starts_with("total"))
        .map(|l| l.split_whitespace().last().unwrap().parse::<f64>().unwrap())
        .sum();
    assert!((sum - total).abs() < 0.1, "{sum} vs {total}");
}

#[test]
fn canopen_busload_above_the_budget_exits_1_naming_the_total_and_the_budget() {
    let o = hisrig(&[
        "can",
        "busload",
        "--protocol",
        "canopen",
        "--rate-hz",
        "2000",
    ]);
    let total = total_percent(&stdout(&o));
    assert!(total > 70.0, "{total}");
    assert_fails(
        &o,
        1,
        &[
            &format!("CANopen bus load {total:.2} %"),
            "exceeds the 70 % budget",
            "2000 Hz",
        ],
    );
}

#[test]
fn canopen_busload_reads_the_canopen_table_and_rate_of_a_rig_config() {
    let dir = tempfile::tempdir().unwrap();
    // A config a run would refuse (its PDO set exceeds the budget at 2 kHz):
    // the bus-load command shows why instead of refusing to read it.
    let cfg = dir.path().join("rig.toml");
    std::fs::write(
        &cfg,
        "[rig]\nrate_hz = 2000\ndevice = \"canopen:vcan0\"\n\
         [canopen]\nbusload_budget = 0.9\nbitrate_bps = 500000\n",
    )
    .unwrap();
    let c = cfg.to_str().unwrap();
    let o = hisrig(&["can", "busload", "--protocol", "canopen", "--config", c]);
    let out = stdout(&o);
    assert!(
        out.starts_with("worst-case CANopen bus load at a 2000 Hz SYNC on a 500 kbit/s"),
        "{out}"
    );
    assert!(out.contains("(budget 90 %"), "{out}");
    assert_fails(&o, 1, &["exceeds the 90 % budget"]);

    // --rate-hz overrides the config's rate; the budget stays the config's.
    let o = hisrig(&[
        "can",
        "busload",
        "--protocol",
        "canopen",
        "--config",
        c,
        "--rate-hz",
        "250",
    ]);
    assert!(o.status.success(), "{}\n{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("at a 250 Hz SYNC"), "{}", stdout(&o));

    // Unknown keys and bad values in [canopen] are bad input.
    std::fs::write(&cfg, "[canopen]\nbogus_key = 1\n").unwrap();
    let o = hisrig(&["can", "busload", "--protocol", "canopen", "--config", c]);
    assert_fails(&o, 2, &["bogus_key"]);
    std::fs::write(&cfg, "[canopen]\nbusload_budget = 1.5\n").unwrap();
    let o = hisrig(&["can", "busload", "--protocol", "canopen", "--config", c]);
    assert_fails(&o, 2, &["canopen.busload_budget = 1.5"]);
    let o = hisrig(&[
        "can",
        "busload",
        "--protocol",
        "canopen",
        "--config",
        dir.path().join("missing.toml").to_str().unwrap(),
    ]);
    assert_fails(&o, 2, &["missing.toml", "cannot read"]);
}

#[test]
fn busload_defaults_to_the_hisrig_protocol_and_refuses_bad_rates() {
    let o = hisrig(&["can", "busload"]);
    let out = stdout(&o);
    assert!(o.status.success(), "{out}\n{}", stderr(&o));
    assert!(
        out.starts_with("worst-case bus load at a 1000 Hz loop"),
        "{out}"
    );
    assert!(out.contains("(budget 50 %)"), "{out}");
    let same = hisrig(&["can", "busload", "--protocol", "hisrig-can"]);
    assert_eq!(stdout(&same), out);

    for proto in ["hisrig-can", "canopen"] {
        for (rate, shown) in [("0", "0"), ("20000", "20000"), ("nan", "NaN")] {
            let o = hisrig(&["can", "busload", "--protocol", proto, "--rate-hz", rate]);
            assert_fails(&o, 2, &[&format!("--rate-hz = {shown}:"), "[1, 10000] Hz"]);
        }
    }
    let o = hisrig(&[
        "can",
        "busload",
        "--protocol",
        "canopen",
        "--bitrate",
        "2000000",
    ]);
    assert_fails(&o, 2, &["--bitrate = 2000000", "[10000, 1000000]"]);
    let o = hisrig(&["can", "busload", "--config", "rig.toml"]);
    assert_fails(&o, 2, &["--config", "--protocol canopen"]);
    let o = hisrig(&["can", "busload", "--protocol", "j1939"]);
    assert_fails(&o, 2, &["j1939", "hisrig-can", "canopen"]);
}

#[test]
fn canopen_arguments_out_of_range_exit_2_naming_the_argument_value_and_range() {
    let cases: &[(&[&str], &[&str])] = &[
        (
            &[
                "sdo-read", "--can", NO_IFACE, "--node", "200", "--index", "0x1000",
            ],
            &["--node", "200", "[1, 127]"],
        ),
        (
            &[
                "sdo-read", "--can", NO_IFACE, "--node", "1", "--index", "0x10000",
            ],
            &["--index", "0x10000", "[0x0001, 0xFFFF]"],
        ),
        (
            &[
                "sdo-read", "--can", NO_IFACE, "--node", "1", "--index", "0x1000", "--sub", "300",
            ],
            &["--sub", "300", "[0, 255]"],
        ),
        (
            &[
                "sdo-read", "--can", NO_IFACE, "--node", "1", "--index", "0x1000", "--type", "f32",
            ],
            &["--type", "f32", "u32"],
        ),
        (
            &["scan", "--can", NO_IFACE, "--nodes", "0-200"],
            &["--nodes", "0-200", "1 <= A <= B <= 127"],
        ),
        (
            &["scan", "--can", NO_IFACE, "--node-timeout-s", "20"],
            &["--node-timeout-s", "20", "[0.001, 10] s"],
        ),
        (
            &["scan", "--can", NO_IFACE, "--timeout-s", "0"],
            &["--timeout-s", "0", "[0.001, 60] s"],
        ),
        (
            &["nmt", "--can", NO_IFACE, "--node", "128", "start"],
            &["--node", "128", "[1, 127] or `all`"],
        ),
        (
            &["nmt", "--can", NO_IFACE, "--node", "1", "restart"],
            &["restart", "reset-node"],
        ),
        (
            &[
                "sdo-write",
                "--can",
                NO_IFACE,
                "--node",
                "1",
                "--index",
                "0x6060",
                "--type",
                "u8",
                "--value",
                "300",
            ],
            &["--value = 300", "does not fit --type u8", "[0, 255]"],
        ),
        (
            &[
                "sdo-write",
                "--can",
                NO_IFACE,
                "--node",
                "1",
                "--index",
                "0x607A",
                "--type",
                "i16",
                "--value",
                "-40000",
            ],
            &["--value = -40000", "[-32768, 32767]"],
        ),
        (
            &[
                "sdo-write",
                "--can",
                NO_IFACE,
                "--node",
                "1",
                "--index",
                "0x1008",
                "--type",
                "hex",
                "--value",
                "zz",
            ],
            &["--value = zz", "pairs of hex digits"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec!["canopen"];
        all.extend_from_slice(args);
        let o = hisrig(&all);
        assert_fails(&o, 2, needles);
    }
}

#[test]
fn writing_commands_refuse_while_a_run_holds_the_bus_and_reading_ones_warn() {
    let dir = tempfile::tempdir().unwrap();
    let held = BusLock::acquire_in(dir.path(), NO_IFACE).unwrap();
    let pid = format!("pid {}", std::process::id());

    let write = [
        "canopen",
        "sdo-write",
        "--can",
        NO_IFACE,
        "--node",
        "1",
        "--index",
        "0x6060",
        "--type",
        "i8",
        "--value",
        "8",
    ];
    let o = hisrig_in(dir.path(), &write);
    assert_fails(&o, 2, &["sdo-write", NO_IFACE, "in use by", &pid]);
    let o = hisrig_in(
        dir.path(),
        &["canopen", "nmt", "--can", NO_IFACE, "--node", "all", "stop"],
    );
    assert_fails(&o, 2, &["nmt", NO_IFACE, "in use by", &pid]);

    // Read-only: a warning naming the holder, then the missing interface fails (exit 1).
    let o = hisrig_in(
        dir.path(),
        &[
            "canopen", "sdo-read", "--can", NO_IFACE, "--node", "1", "--index", "0x1000",
        ],
    );
    assert_fails(
        &o,
        1,
        &["warning: CAN interface hisrigtest0 is in use by", &pid],
    );
    let o = hisrig_in(
        dir.path(),
        &["canopen", "scan", "--can", NO_IFACE, "--nodes", "1-2"],
    );
    assert_fails(&o, 1, &["warning:", &pid]);

    // Released: the write gets past the lock and fails only on the missing interface.
    drop(held);
    let o = hisrig_in(dir.path(), &write);
    assert_fails(&o, 1, &[NO_IFACE]);
    assert!(!stderr(&o).contains("in use by"), "{}", stderr(&o));
    let o = hisrig_in(
        dir.path(),
        &[
            "canopen", "sdo-read", "--can", NO_IFACE, "--node", "1", "--index", "0x1000",
        ],
    );
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
}

#[test]
fn the_help_says_what_each_command_is_for() {
    let o = hisrig(&["canopen", "--help"]);
    assert!(o.status.success());
    let help = stdout(&o);
    for cmd in ["scan", "sdo-read", "sdo-write", "nmt"] {
        assert!(help.contains(cmd), "{help}");
    }
    let o = hisrig(&["canopen", "sdo-write", "--help"]);
    let help = stdout(&o);
    assert!(
        help.contains("bus lock") && help.contains("PRE-OPERATIONAL"),
        "{help}"
    );
    let o = hisrig(&["can", "busload", "--help"]);
    let help = stdout(&o);
    assert!(
        help.contains("canopen.busload_budget") && help.contains("retransmissions"),
        "{help}"
    );
}

#[test]
fn the_command_line_parses_the_documented_forms() {
    use hisrig::cli::Cli;
    let ok = |args: &[&str]| {
        let mut all = vec!["hisrig".to_string(), "canopen".to_string()];
        all.extend(args.iter().map(|a| a.to_string()));
        Cli::try_parse_from_args(all)
    };
    for args in [
        &["scan", "--can", "can0"][..],
        &[
            "scan",
            "--can",
            "can0",
            "--nodes",
            "1-3",
            "--node-timeout-s",
            "0.1",
        ],
        &[
            "sdo-read", "--can", "can0", "--node", "1", "--index", "0x6041",
        ],
        &[
            "sdo-read", "--can", "can0", "--node", "1", "--index", "0x607D", "--sub", "1",
            "--type", "i32",
        ],
        &[
            "sdo-write",
            "--can",
            "can0",
            "--node",
            "1",
            "--index",
            "0x607D",
            "--sub",
            "1",
            "--type",
            "i32",
            "--value",
            "-5",
        ],
        &[
            "nmt",
            "--can",
            "can0",
            "--node",
            "all",
            "reset-communication",
        ],
        &[
            "nmt",
            "--can",
            "can0",
            "--node",
            "2",
            "pre-operational",
            "--timeout-s",
            "2",
        ],
    ] {
        assert!(ok(args).is_ok(), "{args:?}: {}", ok(args).unwrap_err());
    }
    for args in [
        &["scan"][..],
        &[
            "sdo-read", "--can", "can0", "--node", "0", "--index", "0x6041",
        ],
        &[
            "sdo-write",
            "--can",
            "can0",
            "--node",
            "1",
            "--index",
            "0x6041",
            "--type",
            "u16",
        ],
        &["nmt", "--can", "can0", "--node", "1", "boot"],
    ] {
        let e = ok(args).unwrap_err();
        assert_eq!(e.exit_code(), 2, "{args:?}");
    }
}
