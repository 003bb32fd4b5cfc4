use std::time::Duration;

use runtime::ipc::{node, Inbox, Outbox, TopicKind};
use shared_types::TwistCommand;

fn instance(tag: &str) -> String {
    format!("ipc-test-{tag}-{}", std::process::id())
}

#[test]
fn a_sender_created_after_the_receiver_is_heard() {
    let inst = instance("late-sender");
    let a = node("a", &inst).unwrap();
    let b = node("b", &inst).unwrap();
    let topic = format!("pushstack/{inst}/t");
    let inbox = Inbox::<TwistCommand>::open(&a, &topic, TopicKind::Cyclic).unwrap();
    let outbox = Outbox::<TwistCommand>::open(&b, &topic, TopicKind::Cyclic).unwrap();
    outbox
        .send(TwistCommand {
            seq: 7,
            ..Default::default()
        })
        .unwrap();
    assert!(inbox.wait(Duration::from_secs(1)).unwrap());
    assert_eq!(inbox.latest().unwrap().map(|c| c.seq), Some(7));
}

#[test]
fn ordered_topics_reach_a_late_receiver() {
    let inst = instance("late-receiver");
    let a = node("a", &inst).unwrap();
    let b = node("b", &inst).unwrap();
    let topic = format!("pushstack/{inst}/t");
    let outbox = Outbox::<TwistCommand>::open(&b, &topic, TopicKind::Ordered).unwrap();
    for seq in 1..=3 {
        outbox
            .send(TwistCommand {
                seq,
                ..Default::default()
            })
            .unwrap();
    }
    let inbox = Inbox::<TwistCommand>::open(&a, &topic, TopicKind::Ordered).unwrap();
    // The history is handed over when the sender next looks at its connections.
    outbox.refresh().unwrap();
    let got: Vec<u64> = std::iter::from_fn(|| inbox.next().unwrap())
        .map(|c| c.seq)
        .collect();
    assert_eq!(got, vec![1, 2, 3]);
}
