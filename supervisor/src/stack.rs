//! One stack as the supervisor drives it: the task file the services read, the supervisor's
//! ports, the launched services, and the action sequence fed by the controller's reports.
//! `supervisor run` and `supervisor bench` both drive their stacks through it.

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::node::Node;
use runtime::ipc::{Inbox, Outbox, TopicKind};
use runtime::ClockMode;
use shared_types::robot::RobotFile;
use shared_types::schema::ResolvedTask;
use shared_types::{
    ActionCommand, ActionOrder, ActionStatus, OperatorRequest, RequestKind, Topics, UnknownCode,
};

use crate::children::{Child, StackSpec};
use crate::health::{Limits, Watch};
use crate::launch::Services;
use crate::sequencer::{Sequencer, Step, Then, Verdict};

/// How long the supervisor sleeps for a report between its checks.
const REPORT_WAIT: Duration = Duration::from_millis(5);

/// The supervisor's ports on an instance: actions out, action reports in, and the health
/// watch on every cyclic topic.
fn supervisor_ports(
    node: &Node<runtime::ipc::Service>,
    instance: &str,
    clock: ClockMode,
) -> Result<(Outbox<ActionCommand>, Inbox<ActionStatus>, Watch)> {
    let topics = Topics::new(instance);
    let actions =
        Outbox::<ActionCommand>::open(node, &topics.action_command(), TopicKind::Ordered)?;
    let reports = Inbox::<ActionStatus>::open(node, &topics.action_status(), TopicKind::Ordered)?;
    let watch = Watch::new(
        Inbox::open(node, &topics.robot_state(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.twist_command(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.object_poses(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.link_diagnostics(), TopicKind::Cyclic)?,
        instance,
        Limits::for_clock(clock),
    );
    Ok((actions, reports, watch))
}

/// A stack under the supervisor.
pub struct Stack<'t> {
    task: &'t ResolvedTask,
    spec: StackSpec,
    actions: Outbox<ActionCommand>,
    reports: Inbox<ActionStatus>,
    requests: Inbox<OperatorRequest>,
    /// The health watch, with the newest state and ground truth.
    pub watch: Watch,
    /// The launched services.
    pub services: Services,
    /// The action sequence.
    pub sequencer: Sequencer,
    // Declared last: the ports above go before their node.
    _node: Node<runtime::ipc::Service>,
}

impl<'t> Stack<'t> {
    /// Write the task and the robot file into `dir` (created if need be) for the services to read, and open the
    /// supervisor's ports on `instance`.
    pub fn open(
        task: &'t ResolvedTask,
        robot: &RobotFile,
        instance: &str,
        dir: &Path,
        clock: ClockMode,
    ) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let task_file = dir.join("task.toml");
        // The robot file is resolved already: the services read the one written here.
        let mut resolved = task.task.clone();
        resolved.robot_file = None;
        let text = toml::to_string(&resolved).context("cannot serialise the task")?;
        std::fs::write(&task_file, text)
            .with_context(|| format!("cannot write {}", task_file.display()))?;
        let robot_file = dir.join("robot.toml");
        let text = toml::to_string(robot).context("cannot serialise the robot file")?;
        std::fs::write(&robot_file, text)
            .with_context(|| format!("cannot write {}", robot_file.display()))?;
        let node = runtime::ipc::node("supervisor", instance)?;
        let (actions, reports, watch) = supervisor_ports(&node, instance, clock)?;
        let requests = Inbox::open(
            &node,
            &Topics::new(instance).operator_request(),
            TopicKind::Ordered,
        )?;
        Ok(Self {
            task,
            spec: StackSpec {
                instance: instance.to_string(),
                task_file,
                robot_file,
                robot: robot.clone(),
                clock,
            },
            actions,
            reports,
            requests,
            watch,
            services: Services::default(),
            sequencer: Sequencer::for_task(task),
            _node: node,
        })
    }

    /// What every service of this stack is started with.
    pub fn spec(&self) -> &StackSpec {
        &self.spec
    }

    /// The resolved task file.
    pub fn task_file(&self) -> &Path {
        &self.spec.task_file
    }

    /// Start a child of this stack.
    pub fn launch<C: Child>(&mut self, exe: &Path, child: &C) -> Result<()> {
        self.services.launch(exe, child)
    }

    /// Send the first action. `Some` verdict if there is nothing to send.
    pub fn start(&mut self) -> Result<Option<Verdict>> {
        let then = self.sequencer.start();
        self.follow(&then)
    }

    /// Take the next pending action report, if any, through the sequencer, and send the
    /// action it calls for. The step (or why the report was malformed) comes back with the
    /// report.
    pub fn next_report(&mut self) -> Result<Option<(Result<Step, UnknownCode>, ActionStatus)>> {
        let Some(report) = self.reports.next()? else {
            return Ok(None);
        };
        let step = self.sequencer.on_report(&report);
        if let Ok(Step::Ended { then, .. }) = &step {
            self.follow(then)?;
        }
        Ok(Some((step, report)))
    }

    fn follow(&self, then: &Then) -> Result<Option<Verdict>> {
        match then {
            Then::Send(index) => self
                .actions
                .send(self.task.task.command(*index))
                .map(|_| None),
            Then::Wait => Ok(None),
            Then::Verdict(verdict) => Ok(Some(verdict.clone())),
        }
    }

    /// The next request from outside the stack (a bridge), if one came. Requests of unknown
    /// kinds are refused with a warning.
    pub fn next_request(&mut self) -> Result<Option<(RequestKind, OperatorRequest)>> {
        while let Some(request) = self.requests.next()? {
            match RequestKind::try_from(request.kind) {
                Ok(kind) => return Ok(Some((kind, request))),
                Err(e) => tracing::warn!(
                    "ignoring an operator request from {}: {e}",
                    request.source()
                ),
            }
        }
        Ok(None)
    }

    /// Tell the controller to hold still: an idle action after the sequence.
    pub fn hold(&self) -> Result<()> {
        self.actions
            .send(ActionOrder::idle(self.sequencer.len() as u64 + 1).command())
    }

    /// Wait up to `within` until the plant has applied the controller's hold (after
    /// [`Stack::hold`]): a zero twist, or the plant's own hold, in the states after the call.
    /// Whether it did.
    pub fn confirm_held(&mut self, within: Duration) -> Result<bool> {
        let until = std::time::Instant::now() + within;
        let asked_at = self.watch.last_state.map_or(0, |s| s.seq);
        loop {
            self.watch.poll()?;
            let held_command = self.watch.last_command.filter(|c| {
                let still = c.twist == shared_types::Twist::default()
                    || c.flags & shared_types::command_flags::HOLD != 0;
                still && c.answers_state > asked_at
            });
            if let (Some(command), Some(state)) = (held_command, self.watch.last_state) {
                let applied = state.applied_command_seq != u64::MAX
                    && state.applied_command_seq >= command.seq;
                if applied || state.status & shared_types::status::HOLDING != 0 {
                    return Ok(true);
                }
            }
            if std::time::Instant::now() >= until {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Wait a little for the next report, then let late subscribers see the actions sent.
    pub fn pause(&self) -> Result<()> {
        self.reports.wait(REPORT_WAIT)?;
        self.actions.refresh()
    }
}
