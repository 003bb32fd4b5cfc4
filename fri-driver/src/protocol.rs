//! The KRL-side handshake of the emulated robot program.
//!
//! The KRC itself defines no handshake: the KRL program running on the robot decides when
//! to call `friStart` and `friStop`, and talks to the remote through the KRL user variables
//! carried in every datagram. This module fixes that agreement for this project.
//!
//! # Variables
//!
//! KRL indices are 1-based; the codec's arrays are 0-based (`$FRI_FRM_INT[1]` is
//! `krl.int[0]`, `$FRI_FRM_BOOL[1]` is bit 0 of `krl.bools`).
//!
//! | direction | KRL variable | meaning |
//! |---|---|---|
//! | remote -> KRC | `$FRI_FRM_INT[1]` | requested strategy: 10 joint position, 20 Cartesian impedance, 0 none |
//! | remote -> KRC | `$FRI_FRM_BOOL[1]` | TRUE: start (enter command mode); FALSE: stop, or acknowledge a fault |
//! | KRC -> remote | `$FRI_TO_INT[1]` | strategy granted, 0 while not in command mode |
//! | KRC -> remote | `$FRI_TO_BOOL[1]` | TRUE while command mode is granted |
//! | KRC -> remote | `$FRI_TO_INT[2]` | code of the pending fault ([`FallbackReason::code`]), 0 if none |
//!
//! # Sequence
//!
//! 1. In monitor mode the remote answers every measurement, mirroring the setpoint
//!    (`jntPos = cmdJntPos + cmdJntPosFriOffset`; for strategy 20 also `cartPos` = the
//!    current Cartesian frame), sending the `cmdFlags` it will command with, and setting
//!    `$FRI_FRM_INT[1]` and `$FRI_FRM_BOOL[1] = TRUE`.
//! 2. The KRL program waits until the quality has been OK or better for
//!    `good_cycles_to_command` consecutive cycles, selects the strategy and calls
//!    `friStart`. At that moment the start is checked: the strategy must be 10 or 20, the
//!    flags must fit it (10: `JNTPOS`; 20: `CARTPOS`, optionally `TCPFT`, `CARTSTIFF`,
//!    `CARTDAMP`, `JNTPOS`) and the setpoint must be mirrored. If all holds, the same
//!    measurement reports `intf.state = command`, `$FRI_TO_INT[1]` = the strategy and
//!    `$FRI_TO_BOOL[1] = TRUE`. Otherwise a fault is raised (step 4).
//! 3. To leave command mode the remote sets `$FRI_FRM_BOOL[1] = FALSE`; the KRL program
//!    calls `friStop` and clears its acknowledgement. The drives stay powered.
//! 4. On a fault the interface returns to monitor mode, the drives stop (`robot.power = 0`),
//!    `robot.error` and `$FRI_TO_INT[2]` carry the fault code, and the acknowledgement is
//!    cleared. The program then waits for `$FRI_FRM_BOOL[1] = FALSE`, which acknowledges
//!    the fault: the code is cleared, the drives are powered again, and a new start may be
//!    requested by setting the flag once more.
//!
//! The KRL program for a real controller is `krl/pushstack_fri.src` (with its `.dat`). In
//! outline:
//!
//! ```text
//! friOpen(cycle_ms)
//! LOOP
//!   WAIT FOR $FRI_FRM_BOOL[1] AND ($FRI_FRM_INT[1] == 10 OR $FRI_FRM_INT[1] == 20)
//!   wait until $FRI_QUAL >= #OK for good_cycles_to_command cycles in a row
//!   select $FRI_FRM_INT[1] as the stiffness strategy
//!   friStart(1.0)
//!   $FRI_TO_INT[1] = $FRI_FRM_INT[1]
//!   $FRI_TO_BOOL[1] = TRUE
//!   WAIT FOR NOT $FRI_FRM_BOOL[1] OR $FRI_STATE <> #CMD
//!   friStop()
//!   $FRI_TO_BOOL[1] = FALSE
//!   $FRI_TO_INT[1] = 0
//!   WAIT FOR NOT $FRI_FRM_BOOL[1]
//! ENDLOOP
//! ```
//!
//! [`FallbackReason::code`]: super::FallbackReason::code

use crate::codec::KrlData;

/// KRL index of the strategy request, `$FRI_FRM_INT[1]`.
pub const REQUEST_STRATEGY_INT: usize = 1;
/// KRL index of the start request, `$FRI_FRM_BOOL[1]`.
pub const REQUEST_START_BOOL: usize = 1;
/// KRL index of the granted strategy, `$FRI_TO_INT[1]`.
pub const GRANTED_STRATEGY_INT: usize = 1;
/// KRL index of the start acknowledgement, `$FRI_TO_BOOL[1]`.
pub const GRANTED_START_BOOL: usize = 1;
/// KRL index of the fault code, `$FRI_TO_INT[2]`.
pub const FAULT_CODE_INT: usize = 2;
/// Fault code the KRL program reports when command mode ended while granted and the
/// communication quality does not explain it: the KRC stopped FRI for a reason KRL cannot
/// read (a safety stop, an error on the teach pendant). The emulator never reports it; its
/// own reasons have codes 1 to 10 ([`FallbackReason::code`](super::FallbackReason::code)).
pub const FAULT_LEFT_COMMAND_MODE: u16 = 11;

// The indices above are constants within 1..=16, so these accesses cannot fail.
fn int(krl: &KrlData, n: usize) -> i32 {
    krl.int[n - 1]
}

fn set_int(krl: &mut KrlData, n: usize, v: i32) {
    krl.int[n - 1] = v;
}

fn bool_bit(n: usize) -> u16 {
    1 << (n - 1)
}

fn set_bool(krl: &mut KrlData, n: usize, v: bool) {
    if v {
        krl.bools |= bool_bit(n);
    } else {
        krl.bools &= !bool_bit(n);
    }
}

/// What the remote asks for, read from a command's `$FRI_FRM_*` variables.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Request {
    /// Requested strategy number (10, 20; 0 none).
    pub strategy: i32,
    /// Start (TRUE) or stop / acknowledge (FALSE).
    pub start: bool,
}

impl Request {
    /// Reads the request from a command's KRL data.
    pub fn read(krl: &KrlData) -> Self {
        Request {
            strategy: int(krl, REQUEST_STRATEGY_INT),
            start: krl.bools & bool_bit(REQUEST_START_BOOL) != 0,
        }
    }

    /// Writes the request into a command's KRL data, leaving the other variables alone.
    pub fn write(&self, krl: &mut KrlData) {
        set_int(krl, REQUEST_STRATEGY_INT, self.strategy);
        set_bool(krl, REQUEST_START_BOOL, self.start);
    }
}

/// What the KRL program reports, in a measurement's `$FRI_TO_*` variables.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Grant {
    /// Strategy granted (10, 20), 0 while not commanding.
    pub strategy: i32,
    /// Whether command mode is granted.
    pub started: bool,
    /// Pending fault code, 0 if none.
    pub fault_code: u16,
}

impl Grant {
    /// Reads the grant from a measurement's KRL data.
    pub fn read(krl: &KrlData) -> Self {
        Grant {
            strategy: int(krl, GRANTED_STRATEGY_INT),
            started: krl.bools & bool_bit(GRANTED_START_BOOL) != 0,
            // A code outside u16 cannot come from this emulator; report it as "some fault".
            fault_code: u16::try_from(int(krl, FAULT_CODE_INT)).unwrap_or(u16::MAX),
        }
    }

    /// Writes the grant into a measurement's KRL data, leaving the other variables alone.
    pub fn write(&self, krl: &mut KrlData) {
        set_int(krl, GRANTED_STRATEGY_INT, self.strategy);
        set_bool(krl, GRANTED_START_BOOL, self.started);
        set_int(krl, FAULT_CODE_INT, i32::from(self.fault_code));
    }
}
