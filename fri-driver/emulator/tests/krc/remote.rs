//! A scripted remote and a cycle driver shared by the tests.

use fri_driver::codec::{Cmd, CmdFlags, Header, Msr, CMD_SIZE};
use krc_emulator::{KrcConfig, KrcEmulator, Request, Strategy};
use nalgebra::Isometry3;

/// Time between a measurement and its answer in the scripted runs, s.
pub const LATENCY_S: f64 = 0.0002;

/// A remote that follows the handshake and mirrors the setpoint unless told otherwise.
#[derive(Clone, Debug)]
pub struct ScriptedRemote {
    pub seq: u16,
    pub request: Request,
    pub flags: CmdFlags,
    /// Joint command; `None` mirrors `cmdJntPos + cmdJntPosFriOffset`.
    pub joints: Option<[f32; 7]>,
    /// Cartesian command; `None` mirrors `cmdCartPos`.
    pub frame: Option<Isometry3<f64>>,
}

impl ScriptedRemote {
    pub fn new(strategy: Strategy) -> Self {
        let flags = match strategy {
            Strategy::JointPosition => CmdFlags::JOINT_POSITION,
            Strategy::CartesianImpedance => CmdFlags::CARTESIAN_IMPEDANCE,
        };
        ScriptedRemote {
            seq: 0,
            request: Request {
                strategy: strategy.krl_number(),
                start: true,
            },
            flags,
            joints: None,
            frame: None,
        }
    }

    pub fn joint_position() -> Self {
        Self::new(Strategy::JointPosition)
    }

    pub fn answer(&mut self, msr: &Msr) -> Cmd {
        self.seq = self.seq.wrapping_add(1);
        let mut cmd = Cmd {
            header: Header {
                send_seq_count: self.seq,
                refl_seq_count: msr.header.send_seq_count,
            },
            cmd_flags: self.flags,
            jnt_pos: self.joints.unwrap_or_else(|| msr.joint_setpoint()),
            ..Cmd::default()
        };
        self.request.write(&mut cmd.krl);
        cmd.set_cart_frame(&self.frame.unwrap_or_else(|| msr.cmd_cart_frame()));
        cmd
    }

    pub fn answer_bytes(&mut self, msr: &Msr) -> [u8; CMD_SIZE] {
        self.answer(msr)
            .to_bytes()
            .expect("scripted command encodes")
    }
}

/// Time of the emulator's next cycle.
pub fn next_time(emu: &KrcEmulator) -> f64 {
    emu.cycle() as f64 * emu.config().cycle_time_s()
}

/// One cycle: a measurement at its cycle time, then (if `answer`) the remote's answer
/// `LATENCY_S` later.
pub fn cycle(emu: &mut KrcEmulator, remote: &mut ScriptedRemote, answer: bool) -> Msr {
    if answer {
        cycle_with(emu, remote, |_, _| {})
    } else {
        emu.make_measurement(next_time(emu))
    }
}

/// One answered cycle whose answer `edit` changes before it is sent.
pub fn cycle_with(
    emu: &mut KrcEmulator,
    remote: &mut ScriptedRemote,
    edit: impl FnOnce(&Msr, &mut Cmd),
) -> Msr {
    let t = next_time(emu);
    let msr = emu.make_measurement(t);
    let mut cmd = remote.answer(&msr);
    edit(&msr, &mut cmd);
    let bytes = cmd.to_bytes().expect("scripted command encodes");
    // Rejections are part of some scripts; the tests check the counters.
    let _ = emu.receive_command(&bytes, t + LATENCY_S);
    msr
}

/// `n` answered cycles; returns the last measurement.
pub fn run(emu: &mut KrcEmulator, remote: &mut ScriptedRemote, n: usize) -> Msr {
    let mut last = None;
    for _ in 0..n {
        last = Some(cycle(emu, remote, true));
    }
    last.expect("at least one cycle")
}

pub fn emulator(config: KrcConfig) -> KrcEmulator {
    KrcEmulator::new(config).expect("valid configuration")
}

/// Runs answered cycles until the emulator reports command mode.
pub fn enter_command_mode(emu: &mut KrcEmulator, remote: &mut ScriptedRemote) -> Msr {
    use fri_driver::codec::InterfaceState;
    for _ in 0..200 {
        let msr = cycle(emu, remote, true);
        if msr.intf.state == InterfaceState::Command {
            return msr;
        }
    }
    panic!(
        "no command mode after 200 cycles; last fallback: {:?}",
        emu.last_fallback()
    );
}
