//! What the device's link (bus, transport) has seen: counters since the device was
//! opened and the bus state, reported by every device in the same terms.

/// The state of the bus as the device's transport sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum BusState {
    /// Error-active: all well.
    #[default]
    Active = 0,
    /// A controller error counter passed the warning level (96).
    Warning = 1,
    /// Error-passive: the controller may no longer signal errors actively (127).
    Passive = 2,
    /// Bus-off: the controller left the bus.
    BusOff = 3,
    /// The interface is down or gone (unplugged, `ip link set down`).
    Down = 4,
}

impl BusState {
    /// Every state, in code order.
    pub const ALL: [BusState; 5] = [
        BusState::Active,
        BusState::Warning,
        BusState::Passive,
        BusState::BusOff,
        BusState::Down,
    ];

    /// The state's name in recordings and reports.
    pub fn name(self) -> &'static str {
        match self {
            BusState::Active => "active",
            BusState::Warning => "warning",
            BusState::Passive => "passive",
            BusState::BusOff => "bus-off",
            BusState::Down => "down",
        }
    }
}

/// The link's counters (totals since the device was opened) and its state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkDiagnostics {
    /// Frames decoded and used.
    pub rx_accepted: u64,
    /// Frames refused for their content (CRC, length, range, identifier,
    /// repetition, direction).
    pub rx_refused: u64,
    /// Of those, frames with a bad CRC.
    pub rx_bad_crc: u64,
    /// Frames repeated or missing (alive-counter errors).
    pub rx_sequence_errors: u64,
    /// Frames missing between two received ones (alive-counter gaps).
    pub rx_lost: u64,
    /// Error frames the bus controller reported.
    pub error_frames: u64,
    /// Frames outside the protocol (extended ids, remote, FD).
    pub foreign_frames: u64,
    /// Receive calls that failed (the bus down, an I/O error).
    pub rx_errors: u64,
    /// Sends refused because the transmit queue was full (the frame dropped).
    pub tx_queue_full: u64,
    /// Sends that failed otherwise (the bus down, an I/O error).
    pub tx_errors: u64,
    /// The bus state now.
    pub bus: BusState,
}
