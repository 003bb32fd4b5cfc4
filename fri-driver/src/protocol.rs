//! The FRI contract between this project's remote and the robot: the KRL program's
//! start/stop handshake, its control strategies, its fault codes, and the port it talks to.
//!
//! This module is the one definition. The driver ([`crate::driver`]) speaks it, the KRC
//! emulator (the `krc-emulator` crate) plays the robot's side of it, and the KRL program for
//! a real controller, `krl/pushstack_fri.src` with its `.dat`, implements it; the tests at
//! the end of this file check that program's numbers against the constants here.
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
//! | remote -> KRC | `$FRI_FRM_INT[1]` | requested strategy ([`Strategy`]): 10 joint position, 20 Cartesian impedance, 0 none |
//! | remote -> KRC | `$FRI_FRM_BOOL[1]` | TRUE: start (enter command mode); FALSE: stop, or acknowledge a fault |
//! | KRC -> remote | `$FRI_TO_INT[1]` | strategy granted, 0 while not in command mode |
//! | KRC -> remote | `$FRI_TO_BOOL[1]` | TRUE while command mode is granted |
//! | KRC -> remote | `$FRI_TO_INT[2]` | code of the pending fault ([`fault`]), 0 if none |
//!
//! # Sequence
//!
//! 1. In monitor mode the remote answers every measurement, mirroring the setpoint
//!    (`jntPos = cmdJntPos + cmdJntPosFriOffset`; for strategy 20 also `cartPos` = the
//!    current Cartesian frame), sending the `cmdFlags` it will command with, and setting
//!    `$FRI_FRM_INT[1]` and `$FRI_FRM_BOOL[1] = TRUE`.
//! 2. The KRL program waits until the quality has been OK or better for a while (the
//!    emulator: `good_cycles_to_command` consecutive cycles), selects the strategy and calls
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
//! In outline, the KRL program:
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

use crate::codec::{CmdFlags, ControlMode, KrlData, Quality};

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

/// KUKA's default FRI port on the remote PC: where the KRC sends its measurements.
pub const DEFAULT_REMOTE_PORT: u16 = shared_types::robot::DEFAULT_KRC_PORT;

/// The fault codes of `$FRI_TO_INT[2]`. The emulator reports the same code in
/// `robot.error`. The codes are this project's own; KUKA's message numbers are not public.
pub mod fault {
    /// No fault pending.
    pub const NONE: u16 = 0;
    /// Communication quality fell below BAD while commanding.
    pub const QUALITY_TOO_LOW: u16 = 1;
    /// The setpoint violated a joint position limit.
    pub const JOINT_LIMIT: u16 = 2;
    /// The setpoint violated a joint speed cap.
    pub const JOINT_SPEED: u16 = 3;
    /// `cmdFlags` changed in command mode.
    pub const CMD_FLAGS_CHANGED: u16 = 4;
    /// The control strategy changed in command mode.
    pub const STRATEGY_CHANGED: u16 = 5;
    /// On entry, `jntPos` did not mirror the setpoint.
    pub const UNMIRRORED_JOINT_SETPOINT: u16 = 6;
    /// On entry, `cartPos` did not mirror the current frame.
    pub const UNMIRRORED_CARTESIAN_FRAME: u16 = 7;
    /// The requested control strategy is not available.
    pub const UNSUPPORTED_STRATEGY: u16 = 8;
    /// `cmdFlags` do not fit the requested strategy.
    pub const UNSUITABLE_CMD_FLAGS: u16 = 9;
    /// The Cartesian setpoint cannot be reached.
    pub const INVERSE_KINEMATICS: u16 = 10;
    /// Command mode ended while granted and the communication quality does not explain it:
    /// the KRC stopped FRI for a reason KRL cannot read (a safety stop, an error on the teach
    /// pendant). Only the KRL program reports it; the emulator knows its reasons (1 to 10).
    pub const LEFT_COMMAND_MODE: u16 = 11;
}

/// What a fault code reported in `$FRI_TO_INT[2]` (and `robot.error`) means, for a remote
/// that sees only the number (see [`fault`]).
pub fn describe_fault_code(code: u16) -> &'static str {
    match code {
        fault::NONE => "no fault",
        fault::QUALITY_TOO_LOW => "communication quality fell below BAD",
        fault::JOINT_LIMIT => "the setpoint violated a joint position limit",
        fault::JOINT_SPEED => "the setpoint violated a joint speed cap",
        fault::CMD_FLAGS_CHANGED => "cmdFlags changed in command mode",
        fault::STRATEGY_CHANGED => "the control strategy changed in command mode",
        fault::UNMIRRORED_JOINT_SETPOINT => {
            "interpolation error: jntPos did not mirror the setpoint"
        }
        fault::UNMIRRORED_CARTESIAN_FRAME => {
            "interpolation error: cartPos did not mirror the current frame"
        }
        fault::UNSUPPORTED_STRATEGY => "the requested control strategy is not available",
        fault::UNSUITABLE_CMD_FLAGS => "cmdFlags do not fit the requested strategy",
        fault::INVERSE_KINEMATICS => "the Cartesian setpoint cannot be reached",
        fault::LEFT_COMMAND_MODE => {
            "command mode ended for a reason the KRL program cannot see (check the KRC's messages)"
        }
        _ => "unknown fault code",
    }
}

/// Upper-case quality level names, as the KRC displays them.
pub fn quality_name(q: Quality) -> &'static str {
    match q {
        Quality::Unacceptable => "UNACCEPTABLE",
        Quality::Bad => "BAD",
        Quality::Ok => "OK",
        Quality::Perfect => "PERFECT",
    }
}

/// Control strategy of the KRL program, requested in `$FRI_FRM_INT[1]`.
///
/// Joint impedance (KRL 30) exists on the real controller but is not offered: neither the
/// driver nor the emulator implements it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Strategy {
    /// Joint position control, KRL strategy 10.
    #[default]
    JointPosition,
    /// Cartesian impedance control, KRL strategy 20. `JNTPOS` may be set (and is then
    /// checked for mirroring at the start).
    CartesianImpedance,
}

impl Strategy {
    /// The strategy number KRL programs use (10 or 20).
    pub const fn krl_number(self) -> i32 {
        match self {
            Strategy::JointPosition => 10,
            Strategy::CartesianImpedance => 20,
        }
    }

    /// The strategy for a KRL strategy number, `None` if not offered.
    pub const fn from_krl_number(n: i32) -> Option<Self> {
        match n {
            10 => Some(Strategy::JointPosition),
            20 => Some(Strategy::CartesianImpedance),
            _ => None,
        }
    }

    /// The value reported in `robot.control`.
    pub const fn control_mode(self) -> ControlMode {
        match self {
            Strategy::JointPosition => ControlMode::JointPosition,
            Strategy::CartesianImpedance => ControlMode::CartesianImpedance,
        }
    }

    /// The command field the strategy cannot do without.
    pub const fn required_flag(self) -> CmdFlags {
        match self {
            Strategy::JointPosition => CmdFlags::JNTPOS,
            Strategy::CartesianImpedance => CmdFlags::CARTPOS,
        }
    }

    /// A name for messages, with the KRL number.
    pub const fn name(self) -> &'static str {
        match self {
            Strategy::JointPosition => "joint position (10)",
            Strategy::CartesianImpedance => "Cartesian impedance (20)",
        }
    }
}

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
    /// Requested strategy number ([`Strategy::krl_number`]; 0 none).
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
            // A code outside u16 is none of ours; report it as "some fault".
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The KRL program for a real controller: it cannot import this module, so its numbers
    /// are checked here.
    const KRL_SRC: &str = include_str!("../krl/pushstack_fri.src");
    const KRL_DAT: &str = include_str!("../krl/pushstack_fri.dat");

    /// The value of `DECL INT name = value` in the program's data list.
    fn dat_int(name: &str) -> Option<i64> {
        let prefix = format!("DECL INT {name} =");
        KRL_DAT
            .lines()
            .find_map(|line| line.trim().strip_prefix(&prefix))
            .and_then(|value| value.trim().parse().ok())
    }

    fn assert_in_program(needle: &str) {
        assert!(
            KRL_SRC.contains(needle),
            "krl/pushstack_fri.src does not contain `{needle}`"
        );
    }

    #[test]
    fn the_krl_program_reports_the_protocols_fault_codes() {
        assert_eq!(
            dat_int("FAULT_QUALITY"),
            Some(i64::from(fault::QUALITY_TOO_LOW))
        );
        assert_eq!(
            dat_int("FAULT_LEFT_COMMAND_MODE"),
            Some(i64::from(fault::LEFT_COMMAND_MODE))
        );
        assert_in_program(&format!("$FRI_TO_INT[{FAULT_CODE_INT}] = FAULT_QUALITY"));
        assert_in_program(&format!(
            "$FRI_TO_INT[{FAULT_CODE_INT}] = FAULT_LEFT_COMMAND_MODE"
        ));
        assert_in_program(&format!("$FRI_TO_INT[{FAULT_CODE_INT}] = 0"));
    }

    #[test]
    fn the_krl_program_offers_the_protocols_strategies_through_its_variables() {
        for strategy in [Strategy::JointPosition, Strategy::CartesianImpedance] {
            assert_in_program(&format!(
                "$FRI_FRM_INT[{REQUEST_STRATEGY_INT}] == {})",
                strategy.krl_number()
            ));
        }
        assert_in_program(&format!("STRATEGY = $FRI_FRM_INT[{REQUEST_STRATEGY_INT}]"));
        assert_in_program(&format!("WHILE $FRI_FRM_BOOL[{REQUEST_START_BOOL}]"));
        assert_in_program(&format!("$FRI_TO_INT[{GRANTED_STRATEGY_INT}] = STRATEGY"));
        assert_in_program(&format!("$FRI_TO_BOOL[{GRANTED_START_BOOL}] = TRUE"));
        assert_in_program(&format!("$FRI_TO_BOOL[{GRANTED_START_BOOL}] = FALSE"));
    }

    #[test]
    fn every_fault_code_of_the_protocol_is_described() {
        for code in fault::NONE..=fault::LEFT_COMMAND_MODE {
            assert_ne!(describe_fault_code(code), "unknown fault code", "{code}");
        }
        assert_eq!(
            describe_fault_code(fault::LEFT_COMMAND_MODE + 1),
            "unknown fault code"
        );
    }

    #[test]
    fn request_and_grant_travel_in_their_own_variables() {
        let mut krl = KrlData::default();
        krl.int[5] = 77;
        krl.bools = 1 << 7;
        let request = Request {
            strategy: Strategy::CartesianImpedance.krl_number(),
            start: true,
        };
        request.write(&mut krl);
        assert_eq!(Request::read(&krl), request);
        assert_eq!((krl.int[0], krl.bools & 1), (20, 1));
        let grant = Grant {
            strategy: 10,
            started: true,
            fault_code: fault::JOINT_SPEED,
        };
        grant.write(&mut krl);
        assert_eq!(Grant::read(&krl), grant);
        assert_eq!((krl.int[0], krl.int[1]), (10, 3));
        // The other variables are left alone.
        assert_eq!((krl.int[5], krl.bools & (1 << 7)), (77, 1 << 7));
        krl.int[FAULT_CODE_INT - 1] = -4;
        assert_eq!(Grant::read(&krl).fault_code, u16::MAX);
        for n in [10, 20] {
            assert_eq!(
                Strategy::from_krl_number(n).map(Strategy::krl_number),
                Some(n)
            );
        }
        assert_eq!(Strategy::from_krl_number(30), None);
    }
}
