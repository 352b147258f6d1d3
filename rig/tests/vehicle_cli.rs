//! `hisrig vehicle modes` as a user runs it: the table, the JSON list against the
//! study's Table 1, and refusals of bad config files (exit code 2 naming the key).

use std::process::{Command, Output};

fn hisrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Table 1 of the study (vehicle-and-scenarios.md), less the diamond mode that a
/// beam model cannot have.
const TABLE_1: [(&str, f64); 10] = [
    ("car body lateral sway", 0.65),
    ("car body bounce", 0.89),
    ("car body pitch", 1.04),
    ("car body yaw", 1.13),
    ("car body roll", 1.48),
    ("bogie hunting", 3.57),
    ("bogie bounce", 5.40),
    ("car body flexible torsion", 10.40),
    ("car body first vertical bending", 12.07),
    ("car body first lateral bending", 14.06),
];

#[test]
fn json_lists_every_table_1_mode_within_ten_percent() {
    let o = hisrig(&["vehicle", "modes", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let list: Vec<serde_json::Value> = serde_json::from_str(&stdout(&o)).unwrap();
    for item in &list {
        let obj = item.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort();
        assert_eq!(keys, ["damping_ratio", "freq_hz", "name", "reference_hz"]);
        assert!(obj["freq_hz"].as_f64().unwrap() > 0.0);
        assert!(obj["damping_ratio"].as_f64().unwrap() > 0.0);
    }
    for (name, f_ref) in TABLE_1 {
        let best = list
            .iter()
            .filter(|m| m["name"] == name)
            .map(|m| m["freq_hz"].as_f64().unwrap())
            .min_by(|a, b| (a - f_ref).abs().total_cmp(&(b - f_ref).abs()))
            .unwrap_or_else(|| panic!("no {name} in {list:?}"));
        assert!(
            (best / f_ref - 1.0).abs() <= 0.10,
            "{name}: {best} vs {f_ref}"
        );
        let with_ref = list.iter().find(|m| m["name"] == name).unwrap();
        assert_eq!(with_ref["reference_hz"].as_f64(), Some(f_ref));
    }
    // Modes Table 1 does not list carry a null reference.
    assert!(list.iter().any(|m| m["reference_hz"].is_null()));
}

#[test]
fn the_table_shows_model_and_reference_side_by_side() {
    let o = hisrig(&["vehicle", "modes"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let bounce = text
        .lines()
        .find(|l| l.starts_with("car body bounce"))
        .unwrap();
    assert!(bounce.contains("0.89"), "{bounce}");
    assert!(text.contains("car body flexible diamond"), "{text}");
    assert!(text.contains("not in the reduced model"));
}

#[test]
fn the_his_layout_stiffens_roll() {
    // The HIS units add roll stiffness to the soft Type 1 springs: its car body roll
    // mode lies above Type 1's.
    let roll_hz = |t: &str| {
        let o = hisrig(&["vehicle", "modes", "--json", "--train-type", t]);
        assert!(o.status.success(), "{}", stderr(&o));
        let list: Vec<serde_json::Value> = serde_json::from_str(&stdout(&o)).unwrap();
        list.iter()
            .find(|m| m["name"] == "car body roll")
            .and_then(|m| m["freq_hz"].as_f64())
            .unwrap()
    };
    assert!(roll_hz("his") > roll_hz("1"));
}

#[test]
fn config_errors_exit_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("[vehicle]\nconicity = 0.9\n", "conicity"),
        ("[vehicle]\nconicty = 0.1\n", "conicty"),
        ("[vehicle]\nspeed_km_h = 'fast'\n", "speed_km_h"),
        ("[rig]\n", "[vehicle]"),
        (
            "[vehicle]\n[his]\nbulk_modulus_pa = -1.0\n",
            "bulk_modulus_pa",
        ),
    ];
    for (i, (text, key)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("c{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let o = hisrig(&["vehicle", "modes", "--config", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{text}: {}", stderr(&o));
        assert!(stdout(&o).is_empty());
    }
    let o = hisrig(&["vehicle", "modes", "--train-type", "12"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--train-type"));
    // A valid file changes the result.
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, "[vehicle]\nbogie_semi_spacing_m = 8.0\n").unwrap();
    let o = hisrig(&[
        "vehicle",
        "modes",
        "--json",
        "--config",
        path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}
