//! What a recording and the live view carry: one channel per stack topic (JSON with its JSON
//! Schema, derived from the message's description) and the 3D view in Foxglove's well-known
//! schemas; and the messages each received sample gives them, with their log times. The MCAP
//! file and the live server take the very same channels and messages from here.
//!
//! Topic names are stable (`/pushstack/robot_state`), so that a saved Foxglove layout fits
//! every run; the instance a run had is in the recording's metadata.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use foxglove::{Encode, Schema};
use shared_types::schema::ResolvedTask;
use shared_types::Topics;

use crate::channel::{Channel, Sample};
use crate::clock::{unix_now_ns, PlantClock};
use crate::json;
use crate::scene::View;
use crate::schema::{schema, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// The prefix of every topic a recording or the live view carries.
pub const TOPIC_PREFIX: &str = "/pushstack/";

/// One outgoing channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Out {
    /// A stack topic, as JSON.
    Topic(Channel),
    /// The 3D scene: table, goal, tool, objects and the measured force (`foxglove.SceneUpdate`).
    Scene,
    /// The TCP's and the objects' frames (`foxglove.FrameTransforms`).
    Transforms,
}

impl Out {
    /// Every outgoing channel, in the order they are declared.
    pub fn all() -> impl Iterator<Item = Out> {
        Channel::ALL
            .into_iter()
            .map(Out::Topic)
            .chain([Out::Scene, Out::Transforms])
    }

    /// The channel's stable topic name.
    pub fn topic(self) -> String {
        let leaf = match self {
            Out::Topic(channel) => channel.leaf(),
            Out::Scene => "scene",
            Out::Transforms => "transforms",
        };
        format!("{TOPIC_PREFIX}{leaf}")
    }
}

/// How one outgoing channel is declared.
#[derive(Debug, Clone)]
pub struct Declaration {
    /// Its topic name.
    pub topic: String,
    /// Its schema.
    pub schema: Schema,
    /// How its messages are encoded (`json`, `protobuf`).
    pub message_encoding: String,
    /// What else a reader may want to know of it.
    pub metadata: BTreeMap<String, String>,
}

/// The declaration of every outgoing channel of a recording of `instance`, in [`Out::all`]
/// order.
pub fn declarations(instance: &str) -> Result<Vec<(Out, Declaration)>> {
    let topics = Topics::new(instance);
    let mut all = Vec::new();
    for out in Out::all() {
        let declaration = match out {
            Out::Topic(channel) => Declaration {
                topic: out.topic(),
                schema: Schema::new(
                    channel.schema_name(),
                    SCHEMA_ENCODING,
                    serde_json::to_vec(&schema(channel))?,
                ),
                message_encoding: MESSAGE_ENCODING.to_string(),
                metadata: BTreeMap::from([
                    ("leaf".to_string(), channel.leaf().to_string()),
                    ("iceoryx2_service".to_string(), channel.topic(&topics)),
                ]),
            },
            Out::Scene => well_known::<foxglove::messages::SceneUpdate>(out)?,
            Out::Transforms => well_known::<foxglove::messages::FrameTransforms>(out)?,
        };
        all.push((out, declaration));
    }
    Ok(all)
}

fn well_known<T: Encode>(out: Out) -> Result<Declaration> {
    Ok(Declaration {
        topic: out.topic(),
        schema: T::get_schema().with_context(|| format!("no schema for {}", out.topic()))?,
        message_encoding: T::get_message_encoding(),
        metadata: BTreeMap::new(),
    })
}

/// One outgoing message's place in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Stamp {
    /// Wall clock, UNIX epoch ns (see [`crate::clock`]).
    pub log_time: u64,
    /// A number that counts up on its channel (viewers use it to spot gaps).
    pub sequence: u32,
}

/// The JSON form of one sample, as recorded and served.
pub(crate) fn encode(sample: &Sample) -> Vec<u8> {
    // Serialising these plain values into memory cannot fail: every map key is a string and
    // no number written is non-finite (see `json`).
    json::to_json(sample.message()).unwrap_or_default()
}

/// What the messages received so far amount to.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tally {
    pub counts: BTreeMap<Channel, u64>,
    pub views: u64,
    pub states_lost: u64,
    pub plant_time_ns: Option<(u64, u64)>,
}

/// Turns each received sample into its outgoing messages.
pub(crate) struct Deriver {
    clock: PlantClock,
    view: View,
    tally: Tally,
    last_state_seq: Option<u64>,
    buffer: Vec<u8>,
}

/// Where the messages go: one call per message, with its channel, time and bytes.
pub(crate) type Emit<'a> = dyn FnMut(Out, Stamp, &[u8]) -> Result<()> + 'a;

impl Deriver {
    /// For a run of `task` (the 3D view shows its scene).
    pub(crate) fn new(task: Option<ResolvedTask>) -> Self {
        Self {
            clock: PlantClock::default(),
            view: View::new(task),
            tally: Tally {
                counts: Channel::ALL.into_iter().map(|c| (c, 0)).collect(),
                ..Default::default()
            },
            last_state_seq: None,
            buffer: Vec::new(),
        }
    }

    /// What the samples so far amount to.
    pub(crate) fn tally(&self) -> &Tally {
        &self.tally
    }

    /// Hand `sample` and the views it brings up to date to `emit`.
    pub(crate) fn derive(&mut self, sample: &Sample, emit: &mut Emit<'_>) -> Result<()> {
        let now = unix_now_ns();
        let (stamp_ns, sequence) = self.plant_time_of(sample, now);
        let log_time = self.clock.log_time(stamp_ns, now);
        let channel = sample.channel();
        let data = encode(sample);
        emit(
            Out::Topic(channel),
            Stamp {
                log_time,
                // MCAP sequence numbers are 32-bit; they only help viewers spot gaps.
                sequence: sequence as u32,
            },
            &data,
        )?;
        *self.tally.counts.entry(channel).or_insert(0) += 1;
        match sample {
            Sample::State(state) => {
                if let Some((scene, frames)) = self.view.on_state(state, log_time) {
                    self.emit_view(Out::Scene, &scene, log_time, emit)?;
                    self.emit_view(Out::Transforms, &frames, log_time, emit)?;
                }
            }
            Sample::Objects(poses) => {
                if let Some(frames) = self.view.on_objects(poses, log_time) {
                    self.emit_view(Out::Transforms, &frames, log_time, emit)?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn emit_view(
        &mut self,
        out: Out,
        message: &impl Encode,
        log_time: u64,
        emit: &mut Emit<'_>,
    ) -> Result<()> {
        self.buffer.clear();
        message
            .encode(&mut self.buffer)
            .map_err(|e| anyhow::anyhow!("cannot encode {}: {e}", out.topic()))?;
        self.tally.views += 1;
        let stamp = Stamp {
            log_time,
            sequence: self.tally.views as u32,
        };
        emit(out, stamp, &self.buffer)
    }

    /// The plant time and the sequence number of `sample`. Stamped messages carry plant
    /// time; a command or a report takes the stamp of the state it refers to, an action the
    /// newest state's.
    fn plant_time_of(&mut self, sample: &Sample, now: u64) -> (u64, u64) {
        match sample {
            Sample::State(s) => {
                self.observe_state(s.seq, s.stamp_ns, now);
                (s.stamp_ns, s.seq)
            }
            Sample::Objects(o) => (o.stamp_ns, o.seq),
            Sample::Link(l) => (l.stamp_ns, l.seq),
            Sample::Joints(j) => (j.stamp_ns, j.seq),
            Sample::Command(c) => (self.clock.stamp_of(c.answers_state), c.seq),
            Sample::Action(a) => (self.clock.latest(), a.seq),
            Sample::Status(s) => (
                self.clock.stamp_of(s.state_seq),
                self.tally.counts[&Channel::ActionStatus],
            ),
        }
    }

    fn observe_state(&mut self, seq: u64, stamp_ns: u64, now: u64) {
        self.clock.observe(seq, stamp_ns, now);
        if let Some(last) = self.last_state_seq {
            if seq > last + 1 {
                self.tally.states_lost += seq - last - 1;
            }
        }
        self.last_state_seq = Some(seq);
        self.tally.plant_time_ns = Some(match self.tally.plant_time_ns {
            Some((first, _)) => (first, stamp_ns),
            None => (stamp_ns, stamp_ns),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::RobotState;

    #[test]
    fn topics_are_stable_and_every_channel_is_declared_once() {
        let a = declarations("one").unwrap();
        let b = declarations("two").unwrap();
        let topics: Vec<&str> = a.iter().map(|(_, d)| d.topic.as_str()).collect();
        assert_eq!(
            topics,
            b.iter().map(|(_, d)| d.topic.as_str()).collect::<Vec<_>>()
        );
        assert!(topics.contains(&"/pushstack/robot_state"));
        let mut unique = topics.clone();
        unique.dedup();
        assert_eq!(unique.len(), topics.len());
        let scene = &a.iter().find(|(o, _)| *o == Out::Scene).unwrap().1;
        assert_eq!(scene.schema.name, "foxglove.SceneUpdate");
        assert_eq!(scene.message_encoding, "protobuf");
        let state = &a[0].1;
        assert_eq!(
            state.metadata["iceoryx2_service"],
            "pushstack/one/robot_state"
        );
    }

    #[test]
    fn a_state_gives_its_json_and_the_view_at_the_same_log_time() {
        let mut deriver = Deriver::new(None);
        let mut sent = Vec::new();
        let before = unix_now_ns();
        let state = RobotState {
            seq: 0,
            stamp_ns: 0,
            ..Default::default()
        };
        deriver
            .derive(&Sample::State(state), &mut |out, stamp, data| {
                sent.push((out, stamp.log_time, data.len()));
                Ok(())
            })
            .unwrap();
        let outs: Vec<Out> = sent.iter().map(|s| s.0).collect();
        assert_eq!(
            outs,
            [Out::Topic(Channel::RobotState), Out::Scene, Out::Transforms]
        );
        assert!(sent.iter().all(|s| s.1 >= before && s.1 == sent[0].1));
        assert!(sent.iter().all(|s| s.2 > 0));
        assert_eq!(deriver.tally().counts[&Channel::RobotState], 1);
    }
}
