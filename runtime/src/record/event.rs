//! Safety and run events: the fixed-size, `Copy` [`Event`] the loop hands to the
//! recorder now and then, which is also the `/safety/events` message.

use std::fmt;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::Deserializer;
use serde::ser::Serializer;
use serde::{Deserialize, Serialize};

use super::topic::{nan, unknown, Topic};

/// What an [`Event`] reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EventKind {
    /// Something worth noting, nothing wrong.
    #[default]
    Info = 0,
    /// The run state or the device state changed.
    StateChange = 1,
    /// A safety limit clipped or refused what the program asked.
    LimitApplied = 2,
    /// Something unexpected that the run survives.
    Warning = 3,
    /// A fault was detected (device fault bit, watchdog, lost feedback, ...).
    Fault = 4,
    /// A safe stop started.
    SafeStop = 5,
}

impl EventKind {
    /// Every kind, in code order.
    pub const ALL: [EventKind; 6] = [
        EventKind::Info,
        EventKind::StateChange,
        EventKind::LimitApplied,
        EventKind::Warning,
        EventKind::Fault,
        EventKind::SafeStop,
    ];

    /// The name recorded in `/safety/events` (`kind`).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Info => "info",
            EventKind::StateChange => "state_change",
            EventKind::LimitApplied => "limit_applied",
            EventKind::Warning => "warning",
            EventKind::Fault => "fault",
            EventKind::SafeStop => "safe_stop",
        }
    }

    /// The number recorded in `/safety/events` (`kind_code`).
    pub fn code(self) -> u8 {
        self as u8
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Capacity of a [`FixedText`], bytes.
pub const FIXED_TEXT_CAPACITY: usize = 120;

/// A short UTF-8 text stored inline (no heap): at most [`FIXED_TEXT_CAPACITY`] bytes, longer
/// text is cut at a character boundary. Implements [`fmt::Write`], so `write!` fills it
/// without allocating.
#[derive(Clone, Copy)]
pub struct FixedText {
    bytes: [u8; FIXED_TEXT_CAPACITY],
    len: u8,
}

impl FixedText {
    /// An empty text.
    pub const fn new() -> Self {
        FixedText {
            bytes: [0; FIXED_TEXT_CAPACITY],
            len: 0,
        }
    }

    /// `text`, cut to the capacity at a character boundary.
    pub fn from_str_truncated(text: &str) -> Self {
        let mut t = FixedText::new();
        t.push_str_truncated(text);
        t
    }

    /// Appends as much of `text` as fits (whole characters only); returns false when cut.
    pub fn push_str_truncated(&mut self, text: &str) -> bool {
        let len = self.len as usize;
        let room = FIXED_TEXT_CAPACITY - len;
        let mut take = text.len().min(room);
        while !text.is_char_boundary(take) {
            take -= 1;
        }
        self.bytes[len..len + take].copy_from_slice(&text.as_bytes()[..take]);
        self.len = (len + take) as u8;
        take == text.len()
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only whole characters of `&str`s are ever copied in.
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }

    /// Length, bytes.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Default for FixedText {
    fn default() -> Self {
        FixedText::new()
    }
}

impl fmt::Write for FixedText {
    /// Never fails: text past the capacity is dropped.
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push_str_truncated(s);
        Ok(())
    }
}

impl fmt::Debug for FixedText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for FixedText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq for FixedText {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for FixedText {}

/// A safety or run event (rare), and the `/safety/events` message. Fixed size and
/// `Copy`, so the loop can push it without allocating: build it with
/// [`Event::new`] and fill [`Event::text`] with `write!`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Event {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// event kind: info, state_change, limit_applied, warning, fault, safe_stop
    pub kind: EventKind,
    /// event kind as a number (0 info .. 5 safe_stop)
    #[serde(default)]
    kind_code: u8,
    /// description
    pub text: FixedText,
}

impl Event {
    /// An event with `text` cut to [`FIXED_TEXT_CAPACITY`] bytes.
    pub fn new(t_s: f64, cycle: u64, kind: EventKind, text: &str) -> Self {
        Event {
            cycle,
            t_s,
            kind,
            kind_code: kind.code(),
            text: FixedText::from_str_truncated(text),
        }
    }
}

/// `/safety/events`: the loop's [`Event`](super::Event) is this message.
impl Topic for Event {
    const NAME: &'static str = "/safety/events";
    const SCHEMA_NAME: &'static str = "hisrig.SafetyEvent";
    const DESCRIPTION: &'static str =
        "Safety and run events (state changes, faults, limits applied, safe stops)";
}

impl Serialize for FixedText {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for FixedText {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Ok(FixedText::from_str_truncated(&text))
    }
}

impl JsonSchema for FixedText {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "FixedText".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "string"})
    }
}

impl Serialize for EventKind {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for EventKind {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let word = String::deserialize(d)?;
        EventKind::ALL
            .iter()
            .find(|k| k.name() == word)
            .copied()
            .ok_or_else(|| serde::de::Error::custom(format!("unknown event kind {word}")))
    }
}

impl JsonSchema for EventKind {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "EventKind".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "string"})
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;

    #[test]
    fn fixed_text_cuts_at_a_character_boundary() {
        let long = "é".repeat(100); // 200 bytes
        let t = FixedText::from_str_truncated(&long);
        assert_eq!(t.len(), 120);
        assert_eq!(t.as_str(), "é".repeat(60));
        let mut t = FixedText::from_str_truncated(&"a".repeat(119));
        assert!(!t.push_str_truncated("é"));
        assert_eq!(t.len(), 119);
    }

    #[test]
    fn fixed_text_formats_without_allocating_api() {
        let mut t = FixedText::new();
        let side = "left";
        write!(t, "limit {:.3} m on {side}", 0.0125).unwrap();
        assert_eq!(t.as_str(), "limit 0.013 m on left");
        assert_eq!(format!("{t:?}"), "\"limit 0.013 m on left\"");
    }

    #[test]
    fn event_kind_codes_follow_all() {
        for (i, k) in EventKind::ALL.iter().enumerate() {
            assert_eq!(k.code() as usize, i);
        }
    }
}
