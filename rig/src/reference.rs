//! The book's reference pages that are made from the code: the rig config's keys
//! (from `rig/rig.example.toml`, which a test keeps equal to the defaults), the
//! recorded topics and their fields (from the topic tables the recorder writes
//! the schemas from) and the exit statuses. `rig/tests/reference_pages.rs` checks
//! the files in `docs/src/reference/generated/` against these (`HISRIG_BLESS=1`
//! rewrites them).

use std::fmt::Write as _;

use hisrig_runtime::config::RigConfig;
use hisrig_runtime::record::topics::{self, FieldType, TopicInfo};
use hisrig_runtime::record::ProgramTopics;

use crate::programs::hil::HilState;

use crate::exit::ExitStatus;

/// The rig config example, with every key, its default, unit and range.
pub const EXAMPLE_CONFIG: &str = include_str!("../rig.example.toml");

/// Every generated page: (path below `docs/src/reference/generated/`, text).
pub fn pages() -> Vec<(&'static str, String)> {
    vec![
        ("config.md", config_md()),
        ("topics.md", topics_md()),
        ("exit-codes.md", exit_codes_md()),
    ]
}

const HEADER: &str =
    "<!-- generated from the code (rig/src/reference.rs): do not edit by hand -->\n\n";

/// The exit statuses of `hisrig`.
pub fn exit_codes_md() -> String {
    let mut s = String::from(HEADER);
    s.push_str("| exit | meaning |\n|---|---|\n");
    for e in ExitStatus::ALL {
        let _ = writeln!(s, "| {} | {} |", e.code(), e.meaning());
    }
    s
}

fn type_name(t: FieldType) -> &'static str {
    match t {
        FieldType::Number => "number (left out when unknown)",
        FieldType::Integer => "integer",
        FieldType::String => "string",
        FieldType::StringArray => "array of strings",
    }
}

fn topic_md(s: &mut String, t: &TopicInfo, when: &str) {
    let _ = writeln!(s, "### `{}`{when}\n", t.name);
    let _ = writeln!(s, "{} (schema `{}`).\n", t.description, t.schema_name);
    s.push_str("| field | type | meaning |\n|---|---|---|\n");
    for f in &t.fields {
        let _ = writeln!(
            s,
            "| `{}` | {} | {} |",
            f.name,
            type_name(f.ty),
            f.description
        );
    }
    s.push('\n');
}

/// Every recorded topic with its fields.
pub fn topics_md() -> String {
    let mut s = String::from(HEADER);
    for t in topics::core() {
        topic_md(&mut s, &t, "");
    }
    topic_md(&mut s, &topics::hpu(), " (only with `[hpu] enabled`)");
    for t in HilState::topics() {
        topic_md(&mut s, &t, " (`hisrig hil` only)");
    }
    s.trim_end().to_string() + "\n"
}

/// One key of the example config.
struct Key {
    table: String,
    key: String,
    default: String,
    meaning: String,
}

/// The keys of the example config, in its order, with the comment on their line.
fn example_keys() -> Vec<Key> {
    let mut table = String::new();
    let mut out = Vec::new();
    for line in EXAMPLE_CONFIG.lines() {
        let line = line.trim();
        if let Some(t) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            table = t.to_string();
            continue;
        }
        if line.starts_with('#') || !line.contains('=') {
            continue;
        }
        let (code, comment) = match line.split_once(" #") {
            Some((c, m)) => (c, m.trim()),
            None => (line, ""),
        };
        let Some((key, default)) = code.split_once('=') else {
            continue;
        };
        out.push(Key {
            table: table.clone(),
            key: key.trim().to_string(),
            default: default.trim().to_string(),
            meaning: comment.to_string(),
        });
    }
    out
}

/// The flattened keys of `value` (`table.key`), leaves only.
fn flatten(prefix: &str, value: &toml::Value, out: &mut Vec<String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// The keys of the rig config that the example does not list (must be none).
pub fn undocumented_keys() -> Vec<String> {
    let value = toml::Value::try_from(RigConfig::default()).unwrap_or(toml::Value::Boolean(false));
    let mut keys = Vec::new();
    flatten("", &value, &mut keys);
    let listed: Vec<String> = example_keys()
        .iter()
        .map(|k| format!("{}.{}", k.table, k.key))
        .collect();
    keys.into_iter().filter(|k| !listed.contains(k)).collect()
}

/// Every key of the rig config, table by table.
pub fn config_md() -> String {
    let keys = example_keys();
    let mut s = String::from(HEADER);
    let mut table = None;
    for k in &keys {
        if table.as_deref() != Some(k.table.as_str()) {
            let _ = writeln!(s, "\n### `[{}]`\n", k.table);
            s.push_str("| key | default | meaning, unit, allowed range |\n|---|---|---|\n");
            table = Some(k.table.clone());
        }
        // A key without its own comment reads as the same key of an earlier table
        // ([safety.right] as [safety.left]).
        let meaning = if k.meaning.is_empty() {
            keys.iter()
                .find(|o| o.key == k.key && !o.meaning.is_empty())
                .map_or("", |o| o.meaning.as_str())
        } else {
            k.meaning.as_str()
        };
        let meaning = meaning.replace('|', "\\|");
        let _ = writeln!(s, "| `{}` | `{}` | {} |", k.key, k.default, meaning);
    }
    s.trim_end().to_string() + "\n"
}
