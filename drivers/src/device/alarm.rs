//! Conditions of the nodes of a multi-node device (CANopen drives and measuring
//! nodes), in device-neutral terms: the runtime hands them to the safety layer,
//! which latches each as a fault cause of its own.

/// The most node alarms [`Measurements`](super::Measurements) carries.
pub const MAX_NODE_ALARMS: usize = 8;

/// A condition of one node, present while it lasts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeAlarm {
    /// The node id.
    pub node: u8,
    /// What the node is on the rig ("left axis", "forces").
    pub role: &'static str,
    /// The condition.
    pub condition: NodeCondition,
}

/// What is wrong with a node (see the safety layer's `NodeCondition` for how
/// each is handled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeCondition {
    /// Heartbeat older than the consumer time (infinite: never heard).
    HeartbeatLost {
        /// Age on the transport's receive timestamps (s).
        age_s: f64,
        /// Limit (s).
        limit_s: f64,
    },
    /// Cyclic process data older than the limit.
    PdoStale {
        /// Age (s).
        age_s: f64,
        /// Limit (s).
        limit_s: f64,
    },
    /// An emergency message not yet cleared by an error reset.
    Emergency {
        /// Emergency error code.
        code: u16,
        /// Error register sent with it.
        register: u8,
        /// What the code means.
        text: &'static str,
    },
    /// The drive state machine is in Fault or Fault reaction active.
    DriveFault {
        /// Statusword.
        statusword: u16,
    },
    /// The drive reports a following error.
    FollowingError {
        /// Statusword.
        statusword: u16,
    },
    /// The drive sets its statusword's warning bit (recorded, not a fault).
    Warning {
        /// Statusword.
        statusword: u16,
    },
    /// The node left NMT OPERATIONAL.
    LeftOperational {
        /// The NMT state it reports now.
        state: &'static str,
    },
}

/// The node alarms of one read: up to [`MAX_NODE_ALARMS`] inline, and how many
/// did not fit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeAlarms {
    items: [Option<NodeAlarm>; MAX_NODE_ALARMS],
    len: usize,
    /// Alarms that did not fit since the last clear.
    pub dropped: u32,
}

impl NodeAlarms {
    /// Adds `alarm`; counts it in `dropped` when full.
    pub fn push(&mut self, alarm: NodeAlarm) {
        match self.items.get_mut(self.len) {
            Some(slot) => {
                *slot = Some(alarm);
                self.len += 1;
            }
            None => self.dropped = self.dropped.saturating_add(1),
        }
    }

    /// Removes every alarm.
    pub fn clear(&mut self) {
        *self = NodeAlarms::default();
    }

    /// The alarms, in push order.
    pub fn iter(&self) -> impl Iterator<Item = &NodeAlarm> + '_ {
        self.items[..self.len].iter().flatten()
    }

    /// True when there is none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}
