//! What makes a Rust type a recorded topic: its MCAP topic and schema names and
//! its JSON Schema, generated from the type (schemars) in the subset Foxglove
//! parses: an object whose properties come in field order, one type each,
//! numbers left out when unknown (so never `required`), no extra properties.
//! The writer serialises messages through the type and the reports deserialise
//! them through the same type, so a field is declared once.

use std::fmt;

use schemars::generate::{Contract, SchemaSettings};
use schemars::JsonSchema;
use serde::de::{DeserializeOwned, IgnoredAny, MapAccess, Visitor};
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use serde_json::Value;

/// A recorded topic: one message type.
pub trait Topic: Serialize + DeserializeOwned + JsonSchema + Default {
    /// MCAP topic, e.g. `/rig/setpoint`.
    const NAME: &'static str;
    /// MCAP schema name (also the JSON Schema `title`), e.g. `hisrig.Setpoint`.
    const SCHEMA_NAME: &'static str;
    /// What the topic holds.
    const DESCRIPTION: &'static str;
}

/// JSON type of a recorded field, as its schema says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// A float; left out of the message when unknown, so not `required`.
    Number,
    /// A non-negative integer.
    Integer,
    /// A string.
    String,
    /// An array of strings.
    StringArray,
}

/// One field of a topic, read from its schema.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldInfo {
    /// JSON key (with the unit as suffix where it has one).
    pub name: String,
    /// JSON type.
    pub ty: FieldType,
    /// What it is (the field's doc comment).
    pub description: String,
}

/// A topic as the recorder writes it: names, description, schema and fields.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicInfo {
    /// MCAP topic.
    pub name: &'static str,
    /// MCAP schema name.
    pub schema_name: &'static str,
    /// What it holds.
    pub description: &'static str,
    /// The JSON Schema document, as written to the file.
    pub schema: Vec<u8>,
    /// Its fields, in order.
    pub fields: Vec<FieldInfo>,
}

impl TopicInfo {
    /// The info of topic `T`.
    pub fn of<T: Topic>() -> TopicInfo {
        let (schema, fields) = schema_of::<T>();
        TopicInfo {
            name: T::NAME,
            schema_name: T::SCHEMA_NAME,
            description: T::DESCRIPTION,
            schema,
            fields,
        }
    }

    /// The schema, parsed.
    pub fn json_schema(&self) -> Value {
        serde_json::from_slice(&self.schema).unwrap_or(Value::Null)
    }
}

/// Unknown: a value not known this cycle (no feedback yet). Left out of the
/// message (JSON has no NaN; Foxglove shows a gap).
pub fn unknown(x: &f64) -> bool {
    !x.is_finite()
}

/// What a number left out of a message reads back as.
pub fn nan() -> f64 {
    f64::NAN
}

/// The keys of `T::default()` as serialised: the fields in declaration order.
fn field_order<T: Topic>() -> Vec<String> {
    struct Keys;
    impl<'de> Visitor<'de> for Keys {
        type Value = Vec<String>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a topic message")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Vec<String>, A::Error> {
            let mut out = Vec::new();
            while let Some(k) = map.next_key::<String>()? {
                map.next_value::<IgnoredAny>()?;
                out.push(k);
            }
            Ok(out)
        }
    }
    let bytes = serde_json::to_vec(&T::default()).unwrap_or_default();
    let mut de = serde_json::Deserializer::from_slice(&bytes);
    serde::Deserializer::deserialize_map(&mut de, Keys).unwrap_or_default()
}

/// The schema document of `T` and its fields.
fn schema_of<T: Topic>() -> (Vec<u8>, Vec<FieldInfo>) {
    let generator = SchemaSettings::draft2020_12()
        .with(|s| {
            // What the writer emits: a field it may skip is not required.
            s.contract = Contract::Serialize;
            s.inline_subschemas = true;
        })
        .into_generator();
    let schema = generator.into_root_schema_for::<T>();
    let root = schema.as_value();
    let props = root.get("properties").cloned().unwrap_or(Value::Null);
    let required: Vec<String> = root
        .get("required")
        .and_then(Value::as_array)
        .map(|r| {
            r.iter()
                .filter_map(|x| x.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let mut fields = Vec::new();
    let mut properties = Vec::new();
    for name in field_order::<T>() {
        let p = props.get(&name).cloned().unwrap_or(Value::Null);
        let property = property(&p);
        let ty = match property.get("type").and_then(Value::as_str) {
            Some("number") => FieldType::Number,
            Some("integer") => FieldType::Integer,
            Some("array") => FieldType::StringArray,
            _ => FieldType::String,
        };
        let description = p
            .get("description")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        fields.push(FieldInfo {
            name: name.clone(),
            ty,
            description,
        });
        properties.push((name, property));
    }
    let doc = SchemaDoc {
        title: T::SCHEMA_NAME,
        description: T::DESCRIPTION,
        properties: &properties,
        required: &required,
    };
    (serde_json::to_vec(&doc).unwrap_or_default(), fields)
}

/// One property in Foxglove's subset: one type (the `null` schemars adds for an
/// optional field dropped), the description, and for integers their minimum.
fn property(p: &Value) -> Value {
    let mut out = serde_json::Map::new();
    let ty = match p.get("type") {
        Some(Value::Array(types)) => types
            .iter()
            .find(|t| t.as_str() != Some("null"))
            .cloned()
            .unwrap_or(Value::Null),
        Some(t) => t.clone(),
        // An enum of names (a state's name) is a string.
        None if p.get("enum").is_some() || p.get("oneOf").is_some() => Value::from("string"),
        None => Value::Null,
    };
    out.insert("type".into(), ty.clone());
    if ty == "integer" {
        out.insert("minimum".into(), Value::from(0));
    }
    if ty == "array" {
        out.insert("items".into(), serde_json::json!({"type": "string"}));
    }
    if let Some(d) = p.get("description") {
        out.insert("description".into(), d.clone());
    }
    Value::Object(out)
}

/// A topic's JSON Schema document, with its properties in field order.
struct SchemaDoc<'a> {
    title: &'a str,
    description: &'a str,
    properties: &'a [(String, Value)],
    required: &'a [String],
}

impl Serialize for SchemaDoc<'_> {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        struct Properties<'a>(&'a [(String, Value)]);
        impl Serialize for Properties<'_> {
            fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
                let mut map = serializer.serialize_map(Some(self.0.len()))?;
                for (k, v) in self.0 {
                    map.serialize_entry(k, v)?;
                }
                map.end()
            }
        }
        // In field order, as the writer emits them.
        let required: Vec<&String> = self
            .properties
            .iter()
            .map(|(k, _)| k)
            .filter(|k| self.required.contains(k))
            .collect();
        let mut map = serializer.serialize_map(Some(7))?;
        map.serialize_entry("$schema", "https://json-schema.org/draft/2020-12/schema")?;
        map.serialize_entry("title", self.title)?;
        map.serialize_entry("description", self.description)?;
        map.serialize_entry("type", "object")?;
        map.serialize_entry("properties", &Properties(self.properties))?;
        map.serialize_entry("required", &required)?;
        map.serialize_entry("additionalProperties", &false)?;
        map.end()
    }
}
