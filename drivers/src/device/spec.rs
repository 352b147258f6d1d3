//! Which device a run talks to, as the rig config and the command line name it:
//! parsed once, here, into a [`DeviceSpec`].

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The device of a run.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub enum DeviceSpec {
    /// The simulated device in the same process, on the in-memory bus (`sim`).
    #[default]
    Sim,
    /// A device speaking the hisrig CAN protocol on a SocketCAN interface
    /// (`hisrig-can:IFACE`; `can:IFACE` is accepted as well).
    HisrigCan {
        /// The interface, e.g. `can0`, `vcan0`.
        iface: String,
    },
    /// CANopen drives (CiA 301 / 402) and an optional CiA 404 force node on a
    /// SocketCAN interface (`canopen:IFACE`), as the rig config's `[canopen]`
    /// table describes them.
    Canopen {
        /// The interface.
        iface: String,
    },
    /// The simulated CANopen rig (two CiA 402 axes and a CiA 404 force node) in
    /// the same process, on the in-memory bus (`sim:canopen`).
    SimCanopen,
}

/// A device name that is not one of the forms [`DeviceSpec`] knows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{text}: {why}")]
pub struct SpecError {
    /// The text given.
    pub text: String,
    /// What is wrong with it.
    pub why: &'static str,
}

/// What every refusal says the allowed forms are.
pub const FORMS: &str =
    "must be \"sim\", \"sim:canopen\", \"hisrig-can:IFACE\" or \"canopen:IFACE\" \
     (e.g. hisrig-can:vcan0; can:IFACE is the same as hisrig-can:IFACE)";

impl FromStr for DeviceSpec {
    type Err = SpecError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let err = |why| SpecError {
            text: text.to_string(),
            why,
        };
        match text {
            "sim" | "sim:hisrig-can" => return Ok(DeviceSpec::Sim),
            "sim:canopen" => return Ok(DeviceSpec::SimCanopen),
            _ => {}
        }
        let (kind, iface) = text.split_once(':').ok_or_else(|| err(FORMS))?;
        let valid_iface = !iface.is_empty()
            && iface.len() < 16
            && iface
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        match kind {
            "hisrig-can" | "can" if valid_iface => Ok(DeviceSpec::HisrigCan {
                iface: iface.to_string(),
            }),
            "canopen" if valid_iface => Ok(DeviceSpec::Canopen {
                iface: iface.to_string(),
            }),
            "hisrig-can" | "can" | "canopen" => Err(err(
                "the interface name must be 1 to 15 letters, digits, '-', '_' or '.'",
            )),
            _ => Err(err(FORMS)),
        }
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceSpec::Sim => f.write_str("sim"),
            DeviceSpec::HisrigCan { iface } => write!(f, "hisrig-can:{iface}"),
            DeviceSpec::Canopen { iface } => write!(f, "canopen:{iface}"),
            DeviceSpec::SimCanopen => f.write_str("sim:canopen"),
        }
    }
}

impl Serialize for DeviceSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for DeviceSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

impl DeviceSpec {
    /// True for an in-process simulated device.
    pub fn is_sim(&self) -> bool {
        matches!(self, DeviceSpec::Sim | DeviceSpec::SimCanopen)
    }

    /// True for a CANopen device (real or simulated): it needs the rig config's
    /// `[canopen]` table.
    pub fn is_canopen(&self) -> bool {
        matches!(self, DeviceSpec::Canopen { .. } | DeviceSpec::SimCanopen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_form_parses_and_prints_back() {
        assert_eq!("sim".parse::<DeviceSpec>(), Ok(DeviceSpec::Sim));
        let can = DeviceSpec::HisrigCan {
            iface: "vcan0".into(),
        };
        assert_eq!("hisrig-can:vcan0".parse::<DeviceSpec>(), Ok(can.clone()));
        assert_eq!("can:vcan0".parse::<DeviceSpec>(), Ok(can.clone()));
        assert_eq!(can.to_string(), "hisrig-can:vcan0");
        assert_eq!(can.to_string().parse::<DeviceSpec>(), Ok(can));
        assert_eq!(DeviceSpec::Sim.to_string(), "sim");
        let co = DeviceSpec::Canopen {
            iface: "can1".into(),
        };
        assert_eq!("canopen:can1".parse::<DeviceSpec>(), Ok(co.clone()));
        assert_eq!(co.to_string(), "canopen:can1");
        assert_eq!(
            "sim:canopen".parse::<DeviceSpec>(),
            Ok(DeviceSpec::SimCanopen)
        );
        assert_eq!(DeviceSpec::SimCanopen.to_string(), "sim:canopen");
        assert!(DeviceSpec::SimCanopen.is_sim() && DeviceSpec::SimCanopen.is_canopen());
        assert!(co.is_canopen() && !co.is_sim() && !DeviceSpec::Sim.is_canopen());
    }

    #[test]
    fn bad_names_say_what_is_allowed() {
        for (text, want) in [
            ("usb", "usb: must be \"sim\", \"sim:canopen\""),
            ("can:", "can:: the interface name must be"),
            (
                "hisrig-can:a b",
                "hisrig-can:a b: the interface name must be",
            ),
            ("canopen:", "canopen:: the interface name must be"),
            ("sim:x", "sim:x: must be"),
            ("", ": must be"),
        ] {
            let e = text.parse::<DeviceSpec>().unwrap_err().to_string();
            assert!(e.starts_with(want), "{text}: {e}");
        }
    }

    #[test]
    fn serde_goes_through_the_text_form() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct T {
            device: DeviceSpec,
        }
        let t: T = toml::from_str("device = \"can:can1\"").unwrap();
        assert_eq!(
            toml::to_string(&t).unwrap().trim(),
            "device = \"hisrig-can:can1\""
        );
        let e = toml::from_str::<T>("device = \"x\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("must be \"sim\""), "{e}");
    }
}
