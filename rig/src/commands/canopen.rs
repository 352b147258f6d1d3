//! `hisrig canopen ...`: commissioning a CANopen rig from the command line:
//! find the nodes on a bus (`scan`), read and write one object by SDO
//! (`sdo-read`, `sdo-write`) and switch NMT states (`nmt`). The logic runs over
//! any [`Transport`], the commands open SocketCAN. Commands that write to the
//! bus take the interface's [`BusLock`] and so refuse while a run holds it;
//! read-only ones only warn.

use std::fmt;
use std::fmt::Write as _;
use std::ops::RangeInclusive;
use std::time::{Duration, Instant};

use clap::{Args, Subcommand, ValueEnum};
use hisrig_drivers::canopen::bus_lock::{BusLock, BusLockError};
use hisrig_drivers::canopen::nmt::{decode_error_control, NmtCommand, NmtState};
use hisrig_drivers::canopen::sdo::{SdoClient, SdoError};
use hisrig_drivers::canopen::NodeId;
use hisrig_drivers::transport::socketcan::SocketCanTransport;
use hisrig_drivers::transport::{BusEvent, SendError, Transport};

use crate::exit::CommandError;

/// The options every `hisrig canopen` command takes.
#[derive(Debug, Clone, Args)]
pub struct BusArgs {
    /// CAN interface the nodes are on (e.g. can0, vcan0); its bit rate is set
    /// with `ip link` beforehand and must match the nodes'.
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// How long to wait for each SDO response (s), 0.001..=60. Raise it for
    /// slow nodes or an emulated bus. For `nmt`: how long to wait for the
    /// node's heartbeat or boot-up.
    #[arg(long, default_value_t = 1.0, value_name = "S", value_parser = parse_timeout_s)]
    pub timeout_s: f64,
}

/// `hisrig canopen scan`.
#[derive(Debug, Clone, Args)]
pub struct ScanArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// Node ids to try: `A-B` or one id, within 1-127.
    #[arg(long, default_value = "1-127", value_name = "A-B", value_parser = parse_node_range)]
    pub nodes: RangeInclusive<u8>,
    /// How long to wait for each node's answer to the first request (s),
    /// 0.001..=10: a node that does not answer within it counts as absent.
    #[arg(long, default_value_t = 0.05, value_name = "S", value_parser = parse_node_timeout_s)]
    pub node_timeout_s: f64,
}

/// `hisrig canopen sdo-read`.
#[derive(Debug, Clone, Args)]
pub struct SdoReadArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// Node id, 1..=127.
    #[arg(long, value_name = "N", value_parser = parse_node)]
    pub node: NodeId,
    /// Object index, 0x0001..=0xFFFF (hex with 0x, or decimal).
    #[arg(long, value_name = "0xIIII", value_parser = parse_index)]
    pub index: u16,
    /// Sub-index, 0..=255 (decimal or hex with 0x).
    #[arg(long, default_value = "0", value_name = "S", value_parser = parse_sub)]
    pub sub: u8,
    /// How to show the value; without it: the bytes in hex and, for 1, 2 or 4
    /// bytes, the unsigned and signed value. A typed read fails when the
    /// object's length does not match the type.
    #[arg(long = "type", value_enum, value_name = "T")]
    pub ty: Option<ValueType>,
}

/// `hisrig canopen sdo-write`.
#[derive(Debug, Clone, Args)]
pub struct SdoWriteArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// Node id, 1..=127.
    #[arg(long, value_name = "N", value_parser = parse_node)]
    pub node: NodeId,
    /// Object index, 0x0001..=0xFFFF (hex with 0x, or decimal).
    #[arg(long, value_name = "0xIIII", value_parser = parse_index)]
    pub index: u16,
    /// Sub-index, 0..=255 (decimal or hex with 0x).
    #[arg(long, default_value = "0", value_name = "S", value_parser = parse_sub)]
    pub sub: u8,
    /// The object's type: it sets how many bytes are written.
    #[arg(long = "type", value_enum, value_name = "T")]
    pub ty: ValueType,
    /// The value: an integer for the integer types (decimal or 0x hex; it must
    /// fit the type), text for `str`, bytes in hex pairs for `hex` ("01 02 ff").
    #[arg(long, value_name = "V", allow_hyphen_values = true)]
    pub value: String,
}

/// `hisrig canopen nmt`.
#[derive(Debug, Clone, Args)]
pub struct NmtArgs {
    #[command(flatten)]
    pub bus: BusArgs,
    /// The node to command (1..=127), or `all` for every node on the bus.
    #[arg(long, value_name = "N|all", value_parser = parse_target)]
    pub node: Target,
    /// The NMT command.
    #[arg(value_enum)]
    pub command: NmtChoice,
}

/// `hisrig canopen ...`.
#[derive(Debug, Subcommand)]
pub enum CanopenCommand {
    /// Find the nodes on a bus and print their identity: device type (with its
    /// CiA profile), vendor, product, revision, serial number and device name.
    ///
    /// Tries an SDO upload of 0x1000 from every node id in --nodes with a short
    /// timeout each (--node-timeout-s), then reads 0x1018 sub 1-4 and 0x1008 of
    /// each node that answered ("-" for what it does not have). Use it first on
    /// a new rig: to check the wiring, bit rate and node ids before writing the
    /// `[canopen]` table, and that the identity matches the EDS. Read-only: it
    /// runs beside a run (with a warning), but its SDO traffic adds to the bus
    /// load. Exits 0 even when no node answered.
    Scan(ScanArgs),
    /// Read one object of a node by SDO and print its value.
    ///
    /// Without --type: the bytes in hex and, for 1, 2 or 4 bytes, the unsigned
    /// and signed value. Use it to check a drive's settings before a run
    /// (0x6060 mode, 0x60C2 interpolation period, 0x1017 heartbeat, the PDO
    /// mapping 0x1600/0x1A00) or its error code (0x603F) after a fault.
    /// Read-only: it runs beside a run (with a warning). A server abort, a
    /// timeout or a protocol error exits 1, naming the node, the object and
    /// the abort code.
    SdoRead(SdoReadArgs),
    /// Write one object of a node by SDO (expedited up to 4 bytes, segmented
    /// beyond).
    ///
    /// For commissioning with no run active: it takes the interface's bus lock
    /// and refuses (exit 2) while a run (or another writing command) holds the
    /// bus, and when the value does not fit --type. Most drives take mapping
    /// and communication parameters only in PRE-OPERATIONAL (`hisrig canopen
    /// nmt ... pre-operational` first); a value is kept over a power cycle only
    /// after the node's store command (0x1010). A server abort exits 1 with
    /// the abort code and its meaning.
    SdoWrite(SdoWriteArgs),
    /// Send an NMT command to one node or all, then wait (--timeout-s) for the
    /// node's heartbeat or boot-up and print the state it reports.
    ///
    /// start: to OPERATIONAL (PDOs flow); stop: to STOPPED; pre-operational:
    /// SDO only, for configuring; reset-node: restart the application (the
    /// node boots up in PRE-OPERATIONAL with its stored parameters);
    /// reset-communication: restart the communication only. Takes the bus lock
    /// and refuses (exit 2) while a run holds the bus. Exits 1 when the node
    /// reports another state than commanded; hearing nothing is not a failure
    /// (the node's heartbeat 0x1017 may be off), it is said.
    Nmt(NmtArgs),
}

/// The NMT commands as the command line names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum NmtChoice {
    /// Start remote node: to OPERATIONAL.
    Start,
    /// Stop remote node: to STOPPED.
    Stop,
    /// Enter PRE-OPERATIONAL.
    PreOperational,
    /// Reset node (application and communication).
    ResetNode,
    /// Reset communication.
    ResetCommunication,
}

impl From<NmtChoice> for NmtCommand {
    fn from(c: NmtChoice) -> NmtCommand {
        match c {
            NmtChoice::Start => NmtCommand::Start,
            NmtChoice::Stop => NmtCommand::Stop,
            NmtChoice::PreOperational => NmtCommand::EnterPreOperational,
            NmtChoice::ResetNode => NmtCommand::ResetNode,
            NmtChoice::ResetCommunication => NmtCommand::ResetCommunication,
        }
    }
}

/// An NMT target: one node, or all (`None`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target(pub Option<NodeId>);

/// How a value is read or written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ValueType {
    /// UNSIGNED8.
    U8,
    /// UNSIGNED16.
    U16,
    /// UNSIGNED32.
    U32,
    /// INTEGER8.
    I8,
    /// INTEGER16.
    I16,
    /// INTEGER32.
    I32,
    /// VISIBLE_STRING.
    Str,
    /// Raw bytes (OCTET_STRING, DOMAIN, or any object as its bytes).
    Hex,
}

impl ValueType {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ValueType::U8 => "u8",
            ValueType::U16 => "u16",
            ValueType::U32 => "u32",
            ValueType::I8 => "i8",
            ValueType::I16 => "i16",
            ValueType::I32 => "i32",
            ValueType::Str => "str",
            ValueType::Hex => "hex",
        }
    }

    /// The integer range and byte count of an integer type.
    fn integer(self) -> Option<(i128, i128, usize)> {
        match self {
            ValueType::U8 => Some((0, u8::MAX as i128, 1)),
            ValueType::U16 => Some((0, u16::MAX as i128, 2)),
            ValueType::U32 => Some((0, u32::MAX as i128, 4)),
            ValueType::I8 => Some((i8::MIN as i128, i8::MAX as i128, 1)),
            ValueType::I16 => Some((i16::MIN as i128, i16::MAX as i128, 2)),
            ValueType::I32 => Some((i32::MIN as i128, i32::MAX as i128, 4)),
            ValueType::Str | ValueType::Hex => None,
        }
    }
}

/// A value to write: its bytes (little-endian) and how to show it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypedValue {
    /// The type it was given as.
    pub ty: ValueType,
    /// The bytes sent.
    pub bytes: Vec<u8>,
    /// The value as shown ("8", "\"text\"", "01 02").
    pub shown: String,
}

// ---------------------------------------------------------------- arguments

/// An integer in decimal or `0x` hex, with an optional sign.
fn parse_int(text: &str) -> Option<i128> {
    let t = text.trim().replace('_', "");
    let (neg, body) = match t.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, t.strip_prefix('+').unwrap_or(&t)),
    };
    if body.is_empty() || body.starts_with(['+', '-']) {
        return None;
    }
    let v = match body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
        Some(hex) => i128::from_str_radix(hex, 16).ok()?,
        None => body.parse::<i128>().ok()?,
    };
    Some(if neg { -v } else { v })
}

fn parse_node(text: &str) -> Result<NodeId, String> {
    parse_int(text)
        .and_then(|v| u8::try_from(v).ok())
        .and_then(NodeId::new)
        .ok_or_else(|| "must be a node id in [1, 127]".to_string())
}

fn parse_index(text: &str) -> Result<u16, String> {
    parse_int(text)
        .and_then(|v| u16::try_from(v).ok())
        .filter(|&v| v != 0)
        .ok_or_else(|| {
            "must be an object index in [0x0001, 0xFFFF] (hex with 0x, or decimal)".to_string()
        })
}

fn parse_sub(text: &str) -> Result<u8, String> {
    parse_int(text)
        .and_then(|v| u8::try_from(v).ok())
        .ok_or_else(|| "must be a sub-index in [0, 255] (decimal, or hex with 0x)".to_string())
}

fn parse_node_range(text: &str) -> Result<RangeInclusive<u8>, String> {
    let bad = || "must be node ids A-B (or one id) with 1 <= A <= B <= 127".to_string();
    let (a, b) = match text.split_once('-') {
        Some((a, b)) => (a, b),
        None => (text, text),
    };
    let a = parse_node(a).map_err(|_| bad())?.get();
    let b = parse_node(b).map_err(|_| bad())?.get();
    if a > b {
        return Err(bad());
    }
    Ok(a..=b)
}

fn parse_target(text: &str) -> Result<Target, String> {
    if text.eq_ignore_ascii_case("all") {
        return Ok(Target(None));
    }
    parse_node(text)
        .map(|n| Target(Some(n)))
        .map_err(|_| "must be a node id in [1, 127] or `all`".to_string())
}

fn parse_seconds(text: &str, lo: f64, hi: f64) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (lo..=hi).contains(&v) => Ok(v),
        _ => Err(format!("must be in [{lo}, {hi}] s")),
    }
}

fn parse_timeout_s(text: &str) -> Result<f64, String> {
    parse_seconds(text, 0.001, 60.0)
}

fn parse_node_timeout_s(text: &str) -> Result<f64, String> {
    parse_seconds(text, 0.001, 10.0)
}

/// Hex digits in pairs, optionally separated by spaces, `:`, `,` or `-`.
fn parse_hex_bytes(text: &str) -> Option<Vec<u8>> {
    let digits: String = text
        .chars()
        .filter(|c| !(c.is_whitespace() || matches!(c, ':' | ',' | '-')))
        .collect();
    if digits.is_empty() || !digits.len().is_multiple_of(2) || !digits.is_ascii() {
        return None;
    }
    (0..digits.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).ok())
        .collect()
}

/// `--value` as `ty`: refused (exit 2) naming the value and the range when it
/// does not fit.
pub fn parse_value(ty: ValueType, text: &str) -> Result<TypedValue, CommandError> {
    if let Some((lo, hi, n)) = ty.integer() {
        let range = if lo < 0 {
            format!("[{lo}, {hi}]")
        } else {
            format!("[0, {hi}] (0x{hi:X})")
        };
        let v = parse_int(text).ok_or_else(|| {
            CommandError::Usage(format!(
                "--value = {text}: not an integer; --type {} takes an integer in {range} (decimal or 0x hex)",
                ty.name()
            ))
        })?;
        if !(lo..=hi).contains(&v) {
            return Err(CommandError::Usage(format!(
                "--value = {text}: does not fit --type {}, must be in {range}",
                ty.name()
            )));
        }
        // Two's complement, little-endian, the type's width.
        let bytes = (v as i64).to_le_bytes()[..n].to_vec();
        return Ok(TypedValue {
            ty,
            bytes,
            shown: v.to_string(),
        });
    }
    match ty {
        ValueType::Str => Ok(TypedValue {
            ty,
            bytes: text.as_bytes().to_vec(),
            shown: format!("{text:?}"),
        }),
        _ => {
            let bytes = parse_hex_bytes(text).ok_or_else(|| {
                CommandError::Usage(format!(
                    "--value = {text}: --type hex takes one or more bytes as pairs of hex digits, e.g. \"01 02 ff\""
                ))
            })?;
            Ok(TypedValue {
                ty,
                shown: hex(&bytes),
                bytes,
            })
        }
    }
}

// ---------------------------------------------------------------- helpers

fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 3);
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push(' ');
        }
        let _ = write!(s, "{b:02x}");
    }
    s
}

fn object(index: u16, sub: u8) -> String {
    format!("0x{index:04X}:{sub:02X}")
}

fn sdo_failed(e: SdoError) -> CommandError {
    CommandError::Failed(anyhow::Error::new(e))
}

/// The CiA profile a device type (0x1000) names, from its low 16 bits.
pub fn profile(device_type: u32) -> String {
    match device_type & 0xFFFF {
        0 => "no profile".into(),
        401 => "CiA 401 generic I/O".into(),
        402 => "CiA 402 drive".into(),
        404 => "CiA 404 measuring device".into(),
        406 => "CiA 406 encoder".into(),
        408 => "CiA 408 hydraulic drive / valve".into(),
        p => format!("CiA {p}"),
    }
}

/// Drops what is already queued on the bus, so the answers that follow are to
/// what we send now.
fn drain<T: Transport + ?Sized>(bus: &mut T) -> Result<(), CommandError> {
    for _ in 0..100_000 {
        match bus.try_recv() {
            Ok(Some(_)) => {}
            Ok(None) => return Ok(()),
            Err(e) => {
                return Err(CommandError::Failed(anyhow::anyhow!(
                    "receiving failed: {e}"
                )))
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- scan

/// One node that answered a scan.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRow {
    /// The node.
    pub node: NodeId,
    /// Device type (0x1000), or `None` when the node aborted or garbled it.
    pub device_type: Option<u32>,
    /// 0x1018 sub 1: vendor id.
    pub vendor: Option<u32>,
    /// 0x1018 sub 2: product code.
    pub product: Option<u32>,
    /// 0x1018 sub 3: revision number.
    pub revision: Option<u32>,
    /// 0x1018 sub 4: serial number.
    pub serial: Option<u32>,
    /// 0x1008: manufacturer device name.
    pub name: Option<String>,
}

/// What a scan found.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanReport {
    /// The node ids tried.
    pub nodes: RangeInclusive<u8>,
    /// The time allowed for each node's first answer (s).
    pub node_timeout_s: f64,
    /// The nodes that answered, in id order.
    pub rows: Vec<ScanRow>,
}

/// Tries every node id of `nodes`: an SDO upload of 0x1000 waiting
/// `node_timeout` (no answer: absent); for each node that answers (even with
/// an abort), 0x1018 sub 1..=4 and 0x1008 waiting `timeout` each, "-" for what
/// it does not have. Only a failing bus ends the scan early (exit 1).
pub fn scan<T: Transport + ?Sized>(
    bus: &mut T,
    nodes: RangeInclusive<u8>,
    node_timeout: Duration,
    timeout: Duration,
) -> Result<ScanReport, CommandError> {
    drain(bus)?;
    let mut probe = SdoClient::new(node_timeout);
    let mut client = SdoClient::new(timeout).with_max_upload_bytes(4096);
    let mut rows = Vec::new();
    for id in nodes.clone() {
        let Some(node) = NodeId::new(id) else {
            continue;
        };
        let device_type = match probe.upload_u32(bus, node, 0x1000, 0) {
            Ok(v) => Some(v),
            Err(SdoError::Timeout { .. }) => continue,
            Err(e @ SdoError::Bus { .. }) => return Err(sdo_failed(e)),
            // It answered, with an abort or a malformed response.
            Err(_) => None,
        };
        let mut u32_or_none = |sub: u8| -> Result<Option<u32>, CommandError> {
            match client.upload_u32(bus, node, 0x1018, sub) {
                Ok(v) => Ok(Some(v)),
                Err(e @ SdoError::Bus { .. }) => Err(sdo_failed(e)),
                Err(_) => Ok(None),
            }
        };
        let vendor = u32_or_none(1)?;
        let product = u32_or_none(2)?;
        let revision = u32_or_none(3)?;
        let serial = u32_or_none(4)?;
        let name = match client.upload_string(bus, node, 0x1008, 0) {
            Ok(s) => Some(s),
            Err(e @ SdoError::Bus { .. }) => return Err(sdo_failed(e)),
            Err(_) => None,
        };
        rows.push(ScanRow {
            node,
            device_type,
            vendor,
            product,
            revision,
            serial,
            name,
        });
    }
    Ok(ScanReport {
        nodes,
        node_timeout_s: node_timeout.as_secs_f64(),
        rows,
    })
}

fn hex32(v: Option<u32>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("0x{v:08X}"))
}

impl fmt::Display for ScanReport {
    /// The table (node, device type and profile, vendor, product, revision,
    /// serial, name) and a line saying how many answered.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (a, b) = (*self.nodes.start(), *self.nodes.end());
        let tried = b as usize - a as usize + 1;
        if self.rows.is_empty() {
            return writeln!(
                f,
                "no node answered on node ids {a}-{b} ({} s per node): check the interface's bit rate \
                 against the nodes', the wiring and its termination, that the nodes are powered, and their ids",
                self.node_timeout_s
            );
        }
        let types: Vec<String> = self
            .rows
            .iter()
            .map(|r| match r.device_type {
                Some(t) => format!("0x{t:08X} ({})", profile(t)),
                None => "-".into(),
            })
            .collect();
        let tw = types.iter().map(String::len).max().unwrap_or(0).max(11);
        writeln!(
            f,
            "{:>4}  {:<tw$}  {:<10}  {:<10}  {:<10}  {:<10}  name",
            "node", "device type", "vendor", "product", "revision", "serial"
        )?;
        for (r, t) in self.rows.iter().zip(&types) {
            writeln!(
                f,
                "{:>4}  {:<tw$}  {:<10}  {:<10}  {:<10}  {:<10}  {}",
                r.node.get(),
                t,
                hex32(r.vendor),
                hex32(r.product),
                hex32(r.revision),
                hex32(r.serial),
                r.name.as_deref().unwrap_or("-")
            )?;
        }
        writeln!(
            f,
            "{} of {tried} node ids answered ({a}-{b})",
            self.rows.len()
        )
    }
}

// ---------------------------------------------------------------- sdo-read

/// Reads `index`/`sub` of `node` and formats it: as `ty`, or without it the
/// bytes in hex and (1, 2 or 4 bytes) the unsigned and signed value. Every SDO
/// failure (abort, timeout, protocol error, bus) exits 1 naming the node, the
/// object and the abort code.
pub fn sdo_read<T: Transport + ?Sized>(
    bus: &mut T,
    node: NodeId,
    index: u16,
    sub: u8,
    ty: Option<ValueType>,
    timeout: Duration,
) -> Result<String, CommandError> {
    let mut c = SdoClient::new(timeout);
    let at = format!("node {} {}", node.get(), object(index, sub));
    let e = sdo_failed;
    let text = match ty {
        None => {
            let data = c.upload(bus, node, index, sub).map_err(e)?;
            let mut s = format!("{at} = {} ({} bytes", hex(&data), data.len());
            let (u, i) = match *data.as_slice() {
                [a] => (Some(a as u64), Some(a as i8 as i64)),
                [a, b] => {
                    let v = u16::from_le_bytes([a, b]);
                    (Some(v as u64), Some(v as i16 as i64))
                }
                [a, b, c, d] => {
                    let v = u32::from_le_bytes([a, b, c, d]);
                    (Some(v as u64), Some(v as i32 as i64))
                }
                _ => (None, None),
            };
            if let (Some(u), Some(i)) = (u, i) {
                let w = data.len() * 2;
                let _ = write!(s, "; unsigned {u} = 0x{u:0w$X}, signed {i}");
            }
            s.push(')');
            s
        }
        Some(t) => {
            let shown = match t {
                ValueType::U8 => {
                    let v = c.upload_u8(bus, node, index, sub).map_err(e)?;
                    format!("{v} (0x{v:02X})")
                }
                ValueType::U16 => {
                    let v = c.upload_u16(bus, node, index, sub).map_err(e)?;
                    format!("{v} (0x{v:04X})")
                }
                ValueType::U32 => {
                    let v = c.upload_u32(bus, node, index, sub).map_err(e)?;
                    format!("{v} (0x{v:08X})")
                }
                ValueType::I8 => c.upload_i8(bus, node, index, sub).map_err(e)?.to_string(),
                ValueType::I16 => c.upload_i16(bus, node, index, sub).map_err(e)?.to_string(),
                ValueType::I32 => c.upload_i32(bus, node, index, sub).map_err(e)?.to_string(),
                ValueType::Str => {
                    format!("{:?}", c.upload_string(bus, node, index, sub).map_err(e)?)
                }
                ValueType::Hex => {
                    let data = c.upload(bus, node, index, sub).map_err(e)?;
                    format!("{} ({} bytes)", hex(&data), data.len())
                }
            };
            format!("{at} {} = {shown}", t.name())
        }
    };
    Ok(text)
}

// ---------------------------------------------------------------- sdo-write

/// Writes `value` to `index`/`sub` of `node`. Every SDO failure exits 1
/// naming the node, the object and the abort code.
pub fn sdo_write<T: Transport + ?Sized>(
    bus: &mut T,
    node: NodeId,
    index: u16,
    sub: u8,
    value: &TypedValue,
    timeout: Duration,
) -> Result<String, CommandError> {
    let mut c = SdoClient::new(timeout);
    c.download(bus, node, index, sub, &value.bytes)
        .map_err(sdo_failed)?;
    Ok(format!(
        "node {} {} {} := {} (bytes {}): written",
        node.get(),
        object(index, sub),
        value.ty.name(),
        value.shown,
        if value.bytes.is_empty() {
            "none".to_string()
        } else {
            hex(&value.bytes)
        }
    ))
}

// ---------------------------------------------------------------- nmt

/// Whether `state` is what `cmd` should lead to (after a reset: the boot-up,
/// then PRE-OPERATIONAL).
fn reached(cmd: NmtCommand, state: NmtState) -> bool {
    match cmd {
        NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
            matches!(state, NmtState::BootUp | NmtState::PreOperational)
        }
        _ => state == cmd.next_state(),
    }
}

/// What one node reported after the command.
#[derive(Debug, Clone, Copy)]
struct Heard {
    node: NodeId,
    first_ok_ms: Option<f64>,
    booted: bool,
    last: NmtState,
}

fn heard_line(cmd: NmtCommand, h: &Heard) -> String {
    let id = h.node.get();
    match h.first_ok_ms {
        Some(ms) if h.booted => format!("node {id}: boot-up after {ms:.0} ms, now PRE-OPERATIONAL"),
        Some(ms) => format!("node {id}: {} (after {ms:.0} ms)", cmd.next_state()),
        None => format!(
            "node {id}: {}, not {} as commanded",
            h.last,
            cmd.next_state()
        ),
    }
}

/// What `nmt` heard after its command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NmtOutcome {
    /// What to print: the command sent, each node's reported state (or that
    /// nothing was heard).
    pub text: String,
    /// Set when a node reported another state than commanded (exit 1).
    pub failure: Option<String>,
}

/// Sends `cmd` to `target` (`None`: all nodes), then listens up to `wait` for
/// heartbeats and boot-ups: for one node until it reports the commanded state,
/// for all nodes the whole time. A node that answered with another state is a
/// failure; hearing nothing is said, not a failure. Bus errors exit 1.
pub fn nmt<T: Transport + ?Sized>(
    bus: &mut T,
    target: Option<NodeId>,
    cmd: NmtCommand,
    wait: Duration,
) -> Result<NmtOutcome, CommandError> {
    drain(bus)?;
    let whom = target.map_or_else(|| "all nodes".to_string(), |n| format!("node {}", n.get()));
    let frame = cmd.frame(target);
    let started = Instant::now();
    loop {
        match bus.send(&frame) {
            Ok(()) => break,
            Err(SendError::QueueFull) if started.elapsed() < Duration::from_millis(200) => {
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => {
                return Err(CommandError::Failed(anyhow::anyhow!(
                    "sending NMT {} to {whom}: {e}",
                    cmd.name()
                )))
            }
        }
    }
    let sent_at = Instant::now();
    let deadline = sent_at + wait;
    let mut heard: Vec<Heard> = Vec::new();
    loop {
        let now = Instant::now();
        if now >= deadline {
            break;
        }
        let ev = bus.recv_timeout(deadline - now).map_err(|e| {
            CommandError::Failed(anyhow::anyhow!(
                "after NMT {} to {whom}: receiving failed: {e}",
                cmd.name()
            ))
        })?;
        let Some(BusEvent::Frame(r)) = ev else {
            continue;
        };
        let Some((node, state)) = decode_error_control(&r.frame) else {
            continue;
        };
        if target.is_some_and(|t| t != node) {
            continue;
        }
        let ms = sent_at.elapsed().as_secs_f64() * 1e3;
        let pos = match heard.iter().position(|h| h.node == node) {
            Some(p) => p,
            None => {
                heard.push(Heard {
                    node,
                    first_ok_ms: None,
                    booted: false,
                    last: state,
                });
                heard.len() - 1
            }
        };
        let h = &mut heard[pos];
        h.last = state;
        if reached(cmd, state) && h.first_ok_ms.is_none() {
            h.first_ok_ms = Some(ms);
            h.booted = state == NmtState::BootUp;
        }
        if target.is_some() && h.first_ok_ms.is_some() {
            break;
        }
    }
    heard.sort_by_key(|h| h.node);
    let mut text = format!("sent NMT {} to {whom}\n", cmd.name());
    if heard.is_empty() {
        let _ = writeln!(
            text,
            "heard no heartbeat or boot-up from {whom} within {:.3} s (its producer heartbeat 0x1017 may be 0, or it is not on the bus)",
            wait.as_secs_f64()
        );
        return Ok(NmtOutcome {
            text,
            failure: None,
        });
    }
    for h in &heard {
        let _ = writeln!(text, "{}", heard_line(cmd, h));
    }
    if target.is_none() {
        let _ = writeln!(
            text,
            "{} node(s) reported within {:.3} s",
            heard.len(),
            wait.as_secs_f64()
        );
    }
    let wrong: Vec<String> = heard
        .iter()
        .filter(|h| h.first_ok_ms.is_none())
        .map(|h| format!("node {} reports {}", h.node.get(), h.last))
        .collect();
    let failure = (!wrong.is_empty()).then(|| {
        format!(
            "after NMT {} to {whom}: {}, not {} as commanded",
            cmd.name(),
            wrong.join(", "),
            cmd.next_state()
        )
    });
    Ok(NmtOutcome { text, failure })
}

// ---------------------------------------------------------------- CLI

fn open(iface: &str) -> Result<SocketCanTransport, CommandError> {
    SocketCanTransport::open(iface).map_err(|e| CommandError::Failed(e.into()))
}

/// For read-only commands: a warning on stderr when a run holds the bus.
fn warn_if_held(iface: &str) {
    if let Some(holder) = BusLock::holder(iface) {
        eprintln!(
            "warning: CAN interface {iface} is in use by {holder}: reading is safe, but this SDO traffic adds to its bus load"
        );
    }
}

/// For commands that write: the bus lock, refused (exit 2) while held.
fn lock(iface: &str, what: &str) -> Result<BusLock, CommandError> {
    BusLock::acquire(iface).map_err(|e| match e {
        BusLockError::BusBusy { .. } | BusLockError::InvalidIface { .. } => {
            CommandError::Usage(format!("{what}: {e}"))
        }
        BusLockError::Io { .. } => CommandError::Failed(anyhow::Error::new(e)),
    })
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s)
}

/// Runs `hisrig canopen ...`.
pub fn command(cmd: &CanopenCommand) -> Result<(), CommandError> {
    match cmd {
        CanopenCommand::Scan(a) => {
            warn_if_held(&a.bus.can);
            let mut bus = open(&a.bus.can)?;
            let (lo, hi) = (*a.nodes.start(), *a.nodes.end());
            eprintln!(
                "scanning node ids {lo}-{hi} on {} (up to {:.1} s without answers)",
                a.bus.can,
                (hi - lo + 1) as f64 * a.node_timeout_s
            );
            let report = scan(
                &mut bus,
                a.nodes.clone(),
                secs(a.node_timeout_s),
                secs(a.bus.timeout_s),
            )?;
            print!("{report}");
            Ok(())
        }
        CanopenCommand::SdoRead(a) => {
            warn_if_held(&a.bus.can);
            let mut bus = open(&a.bus.can)?;
            let text = sdo_read(
                &mut bus,
                a.node,
                a.index,
                a.sub,
                a.ty,
                secs(a.bus.timeout_s),
            )?;
            println!("{text}");
            Ok(())
        }
        CanopenCommand::SdoWrite(a) => {
            let value = parse_value(a.ty, &a.value)?;
            let _lock = lock(&a.bus.can, "sdo-write")?;
            let mut bus = open(&a.bus.can)?;
            let text = sdo_write(
                &mut bus,
                a.node,
                a.index,
                a.sub,
                &value,
                secs(a.bus.timeout_s),
            )?;
            println!("{text}");
            Ok(())
        }
        CanopenCommand::Nmt(a) => {
            let _lock = lock(&a.bus.can, "nmt")?;
            let mut bus = open(&a.bus.can)?;
            let outcome = nmt(&mut bus, a.node.0, a.command.into(), secs(a.bus.timeout_s))?;
            print!("{}", outcome.text);
            match outcome.failure {
                Some(f) => Err(CommandError::Failed(anyhow::anyhow!(f))),
                None => Ok(()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::thread::JoinHandle;

    use hisrig_drivers::canopen::eds;
    use hisrig_drivers::canopen::master::config::builtin_file;
    use hisrig_drivers::canopen::nmt::{boot_up_frame, heartbeat_frame};
    use hisrig_drivers::canopen::od::{Access, DataType, Entry, ObjectDictionary, ObjectType};
    use hisrig_drivers::canopen::sdo::SdoServer;
    use hisrig_drivers::transport::memory::{pair, MemoryPort};

    use super::*;

    /// How a simulated node treats NMT commands.
    #[derive(Clone, Copy, PartialEq)]
    enum Nmt {
        /// Follows them and reports its state by heartbeat.
        Obeys,
        /// Answers with a heartbeat but stays PRE-OPERATIONAL.
        Ignores,
        /// Sends no heartbeat at all (0x1017 = 0).
        Silent,
    }

    struct SimNode {
        server: SdoServer,
        od: ObjectDictionary,
        state: NmtState,
        nmt: Nmt,
    }

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    /// A node with the object dictionary of a shipped EDS; its serial number is
    /// its id (as the simulated rig sets it).
    fn eds_node(id: u8, file: &str, nmt: Nmt) -> SimNode {
        let text = builtin_file(file).unwrap();
        let mut od = eds::parse(text, Some(n(id))).unwrap().od;
        od.set_value_unchecked(0x1018, 4, &(id as u32).to_le_bytes())
            .unwrap();
        SimNode {
            server: SdoServer::new(n(id)),
            od,
            state: NmtState::PreOperational,
            nmt,
        }
    }

    /// A minimal node: a device type and a vendor id, nothing else.
    fn bare_node(id: u8) -> SimNode {
        let mut od = ObjectDictionary::new();
        od.add_var(
            Entry::new(0x1000, 0, "Device type", DataType::Unsigned32, Access::Ro)
                .with_default(&0x0000_0191u32.to_le_bytes()),
        )
        .unwrap();
        od.add_object(0x1018, "Identity", ObjectType::Record)
            .unwrap();
        od.add_entry(
            Entry::new(0x1018, 0, "count", DataType::Unsigned8, Access::Ro).with_default(&[1]),
        )
        .unwrap();
        od.add_entry(
            Entry::new(0x1018, 1, "Vendor", DataType::Unsigned32, Access::Ro)
                .with_default(&0x1234_5678u32.to_le_bytes()),
        )
        .unwrap();
        SimNode {
            server: SdoServer::new(n(id)),
            od,
            state: NmtState::PreOperational,
            nmt: Nmt::Silent,
        }
    }

    /// Runs the nodes on a thread answering SDO requests and NMT commands
    /// until the returned end of the bus is dropped.
    fn spawn(mut nodes: Vec<SimNode>) -> (MemoryPort, JoinHandle<()>) {
        let (client, mut dev) = pair(1024);
        let thread = std::thread::spawn(move || loop {
            let frame = match dev.recv_timeout(Duration::from_millis(5)) {
                Err(_) => return,
                Ok(Some(BusEvent::Frame(r))) => r.frame,
                Ok(_) => continue,
            };
            if let Some((cmd, target)) = NmtCommand::decode(&frame) {
                for node in nodes
                    .iter_mut()
                    .filter(|x| target.is_none_or(|t| t == x.server.node()))
                {
                    let id = node.server.node();
                    match node.nmt {
                        Nmt::Silent => {}
                        Nmt::Ignores => {
                            let _ = dev.send(&heartbeat_frame(id, node.state));
                        }
                        Nmt::Obeys => {
                            if matches!(cmd, NmtCommand::ResetNode | NmtCommand::ResetCommunication)
                            {
                                node.server.reset();
                                let _ = dev.send(&boot_up_frame(id));
                            }
                            node.state = cmd.next_state();
                            let _ = dev.send(&heartbeat_frame(id, node.state));
                        }
                    }
                }
                continue;
            }
            for node in nodes.iter_mut() {
                if let Some(resp) = node.server.handle(&mut node.od, &frame) {
                    let _ = dev.send(&resp);
                }
            }
        });
        (client, thread)
    }

    /// Runs `f` against the nodes, then stops them.
    fn with_nodes<R>(nodes: Vec<SimNode>, f: impl FnOnce(&mut MemoryPort) -> R) -> R {
        let (mut bus, thread) = spawn(nodes);
        let r = f(&mut bus);
        drop(bus);
        thread.join().unwrap();
        r
    }

    fn axes() -> Vec<SimNode> {
        vec![
            eds_node(1, "hisrig-sim-axis.eds", Nmt::Obeys),
            eds_node(2, "hisrig-sim-axis.eds", Nmt::Obeys),
        ]
    }

    const T: Duration = Duration::from_millis(500);

    fn failed_text(r: Result<String, CommandError>) -> String {
        match r {
            Err(e @ CommandError::Failed(_)) => format!("{e:#}"),
            other => panic!("expected a failure (exit 1): {other:?}"),
        }
    }

    #[test]
    fn scan_lists_the_axes_the_force_node_and_a_bare_node() {
        let mut nodes = axes();
        nodes.push(eds_node(3, "hisrig-sim-forces.eds", Nmt::Obeys));
        nodes.push(bare_node(5));
        let report = with_nodes(nodes, |bus| {
            scan(bus, 1..=6, Duration::from_millis(30), T).unwrap()
        });
        let ids: Vec<u8> = report.rows.iter().map(|r| r.node.get()).collect();
        assert_eq!(ids, [1, 2, 3, 5]);
        let left = &report.rows[0];
        assert_eq!(left.device_type, Some(0x0002_0192));
        assert_eq!(left.vendor, Some(0x0048_4953));
        assert_eq!(left.product, Some(0x402));
        assert_eq!(left.revision, Some(0x0001_0000));
        assert_eq!(left.serial, Some(1));
        assert_eq!(left.name.as_deref(), Some("hisrig simulated axis"));
        assert_eq!(report.rows[1].serial, Some(2));
        let forces = &report.rows[2];
        assert_eq!(forces.device_type, Some(0x0002_0194));
        assert_eq!(forces.product, Some(0x404));
        assert_eq!(forces.name.as_deref(), Some("hisrig simulated load cells"));
        // What the bare node does not have is "-" (aborted), not a failure.
        let bare = &report.rows[3];
        assert_eq!(bare.vendor, Some(0x1234_5678));
        assert_eq!(
            (bare.product, bare.serial, bare.name.as_ref()),
            (None, None, None)
        );

        let text = report.to_string();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("node  device type"), "{text}");
        assert!(
            lines[1].contains("0x00020192 (CiA 402 drive)")
                && lines[1].contains("0x00484953")
                && lines[1].ends_with("hisrig simulated axis"),
            "{text}"
        );
        assert!(
            lines[3].contains("0x00020194 (CiA 404 measuring device)"),
            "{text}"
        );
        assert!(
            lines[4].contains("0x00000191 (CiA 401 generic I/O)") && lines[4].ends_with(" -"),
            "{text}"
        );
        assert_eq!(lines[5], "4 of 6 node ids answered (1-6)");
    }

    #[test]
    fn a_scan_that_hears_nobody_says_so() {
        let report = with_nodes(Vec::new(), |bus| {
            scan(bus, 10..=12, Duration::from_millis(5), T).unwrap()
        });
        assert!(report.rows.is_empty());
        let text = report.to_string();
        assert!(
            text.starts_with("no node answered on node ids 10-12 (0.005 s per node)"),
            "{text}"
        );
    }

    #[test]
    fn sdo_read_shows_bytes_and_both_interpretations_or_the_type_asked_for() {
        with_nodes(axes(), |bus| {
            let read = |bus: &mut MemoryPort, index, sub, ty| {
                sdo_read(bus, n(1), index, sub, ty, T).unwrap()
            };
            assert_eq!(
                read(bus, 0x1000, 0, None),
                "node 1 0x1000:00 = 92 01 02 00 (4 bytes; unsigned 131474 = 0x00020192, signed 131474)"
            );
            assert_eq!(
                read(bus, 0x607D, 1, None),
                "node 1 0x607D:01 = 10 b6 fd ff (4 bytes; unsigned 4294817296 = 0xFFFDB610, signed -150000)"
            );
            assert_eq!(
                read(bus, 0x605A, 0, None),
                "node 1 0x605A:00 = 02 00 (2 bytes; unsigned 2 = 0x0002, signed 2)"
            );
            assert_eq!(
                read(bus, 0x60C2, 2, None),
                "node 1 0x60C2:02 = fd (1 bytes; unsigned 253 = 0xFD, signed -3)"
            );
            assert_eq!(
                read(bus, 0x1000, 0, Some(ValueType::U32)),
                "node 1 0x1000:00 u32 = 131474 (0x00020192)"
            );
            assert_eq!(
                read(bus, 0x607D, 1, Some(ValueType::I32)),
                "node 1 0x607D:01 i32 = -150000"
            );
            assert_eq!(
                read(bus, 0x60C2, 2, Some(ValueType::I8)),
                "node 1 0x60C2:02 i8 = -3"
            );
            assert_eq!(
                read(bus, 0x1014, 0, Some(ValueType::U32)),
                "node 1 0x1014:00 u32 = 129 (0x00000081)"
            );
            // Segmented.
            assert_eq!(
                read(bus, 0x1008, 0, Some(ValueType::Str)),
                "node 1 0x1008:00 str = \"hisrig simulated axis\""
            );
            let long = read(bus, 0x1008, 0, None);
            assert!(long.starts_with("node 1 0x1008:00 = 68 69 73"), "{long}");
            assert!(long.ends_with("(21 bytes)"), "{long}");
            assert_eq!(
                read(bus, 0x1001, 0, Some(ValueType::Hex)),
                "node 1 0x1001:00 hex = 00 (1 bytes)"
            );
            // Node 2 is there too.
            assert_eq!(
                sdo_read(bus, n(2), 0x1014, 0, Some(ValueType::U32), T).unwrap(),
                "node 2 0x1014:00 u32 = 130 (0x00000082)"
            );
        });
    }

    #[test]
    fn sdo_read_failures_name_the_node_the_object_and_the_abort_code() {
        with_nodes(axes(), |bus| {
            let missing = failed_text(sdo_read(bus, n(1), 0x1234, 0, None, T));
            assert!(
                missing.contains("node 1")
                    && missing.contains("0x1234:00")
                    && missing.contains("0x06020000 (object does not exist)"),
                "{missing}"
            );
            let sub = failed_text(sdo_read(bus, n(2), 0x1018, 9, None, T));
            assert!(
                sub.contains("node 2") && sub.contains("0x1018:09") && sub.contains("0x06090011"),
                "{sub}"
            );
            // The wrong type for the object's length.
            let typed = failed_text(sdo_read(bus, n(1), 0x1000, 0, Some(ValueType::U8), T));
            assert!(
                typed.contains("0x1000:00") && typed.contains("UNSIGNED8"),
                "{typed}"
            );
            // Nobody at node 9: a timeout, with the abort the client sent.
            let absent = failed_text(sdo_read(
                bus,
                n(9),
                0x1000,
                0,
                None,
                Duration::from_millis(20),
            ));
            assert!(
                absent.contains("node 9")
                    && absent.contains("no response")
                    && absent.contains("0x05040000"),
                "{absent}"
            );
        });
    }

    #[test]
    fn sdo_write_writes_and_a_refusal_is_the_servers_abort() {
        with_nodes(axes(), |bus| {
            let v = parse_value(ValueType::I8, "8").unwrap();
            assert_eq!(
                sdo_write(bus, n(1), 0x6060, 0, &v, T).unwrap(),
                "node 1 0x6060:00 i8 := 8 (bytes 08): written"
            );
            assert_eq!(
                sdo_read(bus, n(1), 0x6060, 0, Some(ValueType::I8), T).unwrap(),
                "node 1 0x6060:00 i8 = 8"
            );
            // The other node is untouched.
            assert_eq!(
                sdo_read(bus, n(2), 0x6060, 0, Some(ValueType::I8), T).unwrap(),
                "node 2 0x6060:00 i8 = 0"
            );
            let v = parse_value(ValueType::I32, "-1000").unwrap();
            assert_eq!(
                sdo_write(bus, n(2), 0x607D, 1, &v, T).unwrap(),
                "node 2 0x607D:01 i32 := -1000 (bytes 18 fc ff ff): written"
            );
            assert_eq!(
                sdo_read(bus, n(2), 0x607D, 1, Some(ValueType::I32), T).unwrap(),
                "node 2 0x607D:01 i32 = -1000"
            );
            let v = parse_value(ValueType::U16, "0x64").unwrap();
            sdo_write(bus, n(1), 0x1017, 0, &v, T).unwrap();
            assert_eq!(
                sdo_read(bus, n(1), 0x1017, 0, Some(ValueType::U16), T).unwrap(),
                "node 1 0x1017:00 u16 = 100 (0x0064)"
            );
            // Read-only, and the wrong length for the object.
            let v = parse_value(ValueType::U32, "1").unwrap();
            let ro = failed_text(sdo_write(bus, n(1), 0x1000, 0, &v, T));
            assert!(
                ro.contains("node 1") && ro.contains("0x1000:00") && ro.contains("0x06010002"),
                "{ro}"
            );
            let v = parse_value(ValueType::U32, "1").unwrap();
            let len = failed_text(sdo_write(bus, n(1), 0x1017, 0, &v, T));
            assert!(
                len.contains("0x1017:00") && len.contains("0x0607001"),
                "{len}"
            );
            // A segmented write of a read-only string.
            let v = parse_value(ValueType::Str, "a new name").unwrap();
            let s = failed_text(sdo_write(bus, n(1), 0x1008, 0, &v, T));
            assert!(s.contains("0x1008:00") && s.contains("0x06010002"), "{s}");
        });
    }

    #[test]
    fn values_that_do_not_fit_their_type_are_refused_naming_the_range() {
        let usage = |ty, text| match parse_value(ty, text) {
            Err(CommandError::Usage(m)) => m,
            other => panic!("{other:?}"),
        };
        let m = usage(ValueType::U8, "300");
        assert!(m.contains("--value = 300") && m.contains("[0, 255]"), "{m}");
        let m = usage(ValueType::I8, "-129");
        assert!(m.contains("-129") && m.contains("[-128, 127]"), "{m}");
        let m = usage(ValueType::U32, "-1");
        assert!(m.contains("[0, 4294967295] (0xFFFFFFFF)"), "{m}");
        let m = usage(ValueType::I16, "12abc");
        assert!(
            m.contains("not an integer") && m.contains("[-32768, 32767]"),
            "{m}"
        );
        let m = usage(ValueType::Hex, "0g");
        assert!(m.contains("--value = 0g") && m.contains("hex"), "{m}");
        assert!(matches!(
            parse_value(ValueType::Hex, "123"),
            Err(CommandError::Usage(_))
        ));
        assert!(matches!(
            parse_value(ValueType::Hex, ""),
            Err(CommandError::Usage(_))
        ));

        let bytes = |ty, text| parse_value(ty, text).unwrap().bytes;
        assert_eq!(bytes(ValueType::U16, "0xFFFF"), [0xFF, 0xFF]);
        assert_eq!(bytes(ValueType::I16, "-1"), [0xFF, 0xFF]);
        assert_eq!(bytes(ValueType::I32, "-2147483648"), [0, 0, 0, 0x80]);
        assert_eq!(bytes(ValueType::U32, "0x60400010"), [0x10, 0, 0x40, 0x60]);
        assert_eq!(bytes(ValueType::U8, "255"), [255]);
        assert_eq!(bytes(ValueType::Hex, "01 02:ff"), [1, 2, 255]);
        assert_eq!(bytes(ValueType::Str, "ab"), *b"ab");
        assert_eq!(parse_value(ValueType::Str, "ab").unwrap().shown, "\"ab\"");
    }

    #[test]
    fn arguments_are_checked_with_their_range() {
        assert_eq!(parse_node("0x7F").unwrap().get(), 127);
        assert!(parse_node("0").unwrap_err().contains("[1, 127]"));
        assert!(parse_node("128").is_err() && parse_node("x").is_err());
        assert_eq!(parse_index("0x6040"), Ok(0x6040));
        assert_eq!(parse_index("4096"), Ok(0x1000));
        assert!(parse_index("0x10000").unwrap_err().contains("0xFFFF"));
        assert!(parse_index("0").is_err());
        assert_eq!(parse_sub("0x0A"), Ok(10));
        assert!(parse_sub("256").unwrap_err().contains("[0, 255]"));
        assert_eq!(parse_node_range("1-127"), Ok(1..=127));
        assert_eq!(parse_node_range("5"), Ok(5..=5));
        for bad in ["0-3", "10-2", "1-128", "a-b", "-"] {
            assert!(parse_node_range(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_target("all"), Ok(Target(None)));
        assert_eq!(parse_target("3"), Ok(Target(Some(n(3)))));
        assert!(parse_target("0").unwrap_err().contains("all"));
        assert_eq!(parse_timeout_s("0.5"), Ok(0.5));
        for bad in ["0", "-1", "61", "nan", "inf", "x"] {
            assert!(parse_timeout_s(bad).is_err(), "{bad}");
        }
        assert!(parse_node_timeout_s("11")
            .unwrap_err()
            .contains("[0.001, 10] s"));
        assert_eq!(profile(0x0002_0192), "CiA 402 drive");
        assert_eq!(profile(0x0000_0194), "CiA 404 measuring device");
        assert_eq!(profile(0x1234_0000), "no profile");
        assert_eq!(profile(0x0000_0131), "CiA 305");
    }

    #[test]
    fn nmt_commands_one_node_and_reports_the_state_it_heard() {
        let mut nodes = axes();
        nodes.push(eds_node(3, "hisrig-sim-forces.eds", Nmt::Ignores));
        nodes.push(bare_node(4));
        with_nodes(nodes, |bus| {
            let o = nmt(bus, Some(n(1)), NmtCommand::Start, Duration::from_secs(1)).unwrap();
            assert_eq!(o.failure, None);
            let lines: Vec<&str> = o.text.lines().collect();
            assert_eq!(lines[0], "sent NMT start to node 1");
            assert!(
                lines[1].starts_with("node 1: OPERATIONAL (after "),
                "{}",
                o.text
            );
            assert_eq!(lines.len(), 2, "{}", o.text);

            let o = nmt(
                bus,
                Some(n(2)),
                NmtCommand::ResetNode,
                Duration::from_secs(1),
            )
            .unwrap();
            assert_eq!(o.failure, None);
            assert!(o.text.contains("node 2: boot-up after"), "{}", o.text);
            assert!(o.text.contains("now PRE-OPERATIONAL"), "{}", o.text);

            // A node that stays PRE-OPERATIONAL: a failure naming it.
            let o = nmt(
                bus,
                Some(n(3)),
                NmtCommand::Start,
                Duration::from_millis(300),
            )
            .unwrap();
            assert!(
                o.text
                    .contains("node 3: PRE-OPERATIONAL, not OPERATIONAL as commanded"),
                "{}",
                o.text
            );
            let f = o.failure.unwrap();
            assert!(f.contains("node 3 reports PRE-OPERATIONAL"), "{f}");

            // A node without heartbeat: said, not a failure.
            let o = nmt(
                bus,
                Some(n(4)),
                NmtCommand::Stop,
                Duration::from_millis(100),
            )
            .unwrap();
            assert_eq!(o.failure, None);
            assert!(
                o.text
                    .contains("heard no heartbeat or boot-up from node 4 within 0.100 s"),
                "{}",
                o.text
            );
        });
    }

    #[test]
    fn nmt_to_all_nodes_lists_every_node_heard() {
        with_nodes(axes(), |bus| {
            let o = nmt(bus, None, NmtCommand::Stop, Duration::from_millis(200)).unwrap();
            assert_eq!(o.failure, None);
            let lines: Vec<&str> = o.text.lines().collect();
            assert_eq!(lines[0], "sent NMT stop to all nodes");
            assert!(lines[1].starts_with("node 1: STOPPED"), "{}", o.text);
            assert!(lines[2].starts_with("node 2: STOPPED"), "{}", o.text);
            assert_eq!(lines[3], "2 node(s) reported within 0.200 s");
            let o = nmt(
                bus,
                None,
                NmtCommand::ResetCommunication,
                Duration::from_millis(200),
            )
            .unwrap();
            assert_eq!(o.failure, None, "{}", o.text);
            assert_eq!(o.text.matches("boot-up after").count(), 2, "{}", o.text);
            // SDO still works after the reset.
            assert!(sdo_read(bus, n(2), 0x1000, 0, None, T).is_ok());
        });
    }
}
