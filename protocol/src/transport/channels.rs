//! The six iceoryx2 services between the coupler and one participant, their quality-of-service
//! settings, and the ports of either side.
//!
//! Lock-step exchange: at most one step sample and one state sample are ever in flight, a few
//! control messages at most. Every service is therefore created with exactly one publisher and
//! one subscriber, no history (a late subscriber must never see an old step), safe overflow off
//! (iceoryx2 would otherwise overwrite the oldest sample silently) and the publisher's
//! backpressure strategy `DiscardData`: a sample that does not fit is not delivered and `send`
//! reports zero receivers, which the link turns into an error instead of blocking on a hung peer.
//! Slices start small and grow by powers of two, so a 10⁶-particle exchange works without
//! preallocating its worst case for every run.

use super::error::LinkError;
use super::Ipc;
use crate::naming::{Channel, RunPrefix};
use crate::wire::{ControlHeader, StateHeader, StepHeader};
use crate::Role;
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

/// Buffered control messages per subscriber (a participant may send an error while the coupler
/// still waits for a state; nothing else queues).
const CONTROL_BUFFER: usize = 4;
/// Buffered step or state samples per subscriber (one in flight in lock-step, one spare).
const DATA_BUFFER: usize = 2;
/// Samples a subscriber holds at once (we hold one, copy it out and release it).
const BORROWED: usize = 2;
/// Samples a publisher loans at once.
const LOANED: usize = 1;
/// Nodes per service: the coupler's, the participant's, and one spare for a cleaner.
const MAX_NODES: usize = 4;
/// Initial slice capacities (grown by powers of two on demand).
pub(crate) const INITIAL_CONTROL_BYTES: usize = 4096;
pub(crate) const INITIAL_DATA_ELEMENTS: usize = 1024;

type PubSub<H, P> = publish_subscribe::PortFactory<Ipc, [P], H>;

/// The services of one participant role; the factories keep the services alive.
pub(crate) struct Services {
    pub ctl_down: PubSub<ControlHeader, u8>,
    pub ctl_up: PubSub<ControlHeader, u8>,
    pub step_down: PubSub<StepHeader, [f64; 3]>,
    pub state_up: PubSub<StateHeader, [f64; 3]>,
    pub ev_down: event::PortFactory<Ipc>,
    pub ev_up: event::PortFactory<Ipc>,
}

fn service_name(prefix: &RunPrefix, role: Role, channel: Channel) -> Result<ServiceName, String> {
    let name = prefix.service(role, channel);
    ServiceName::new(&name).map_err(|e| format!("invalid service name '{name}': {e:?}"))
}

macro_rules! pubsub_builder {
    ($node:expr, $name:expr, $payload:ty, $header:ty, $buffer:expr) => {
        $node
            .service_builder(&$name)
            .publish_subscribe::<[$payload]>()
            .user_header::<$header>()
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(MAX_NODES)
            .history_size(0)
            .subscriber_max_buffer_size($buffer)
            .subscriber_max_borrowed_samples(BORROWED)
            .enable_safe_overflow(false)
    };
}

macro_rules! event_builder {
    ($node:expr, $name:expr) => {
        $node
            .service_builder(&$name)
            .event()
            .max_notifiers(1)
            .max_listeners(1)
            .max_nodes(MAX_NODES)
    };
}

/// Why opening the services failed: not there yet (retry) or a real error.
pub(crate) enum OpenFailure {
    NotYet(String),
    Fatal(String),
}

impl Services {
    /// Creates all six services (coupler side).
    pub fn create(node: &Node<Ipc>, prefix: &RunPrefix, role: Role) -> Result<Services, LinkError> {
        let err = |what: Channel, detail: String| LinkError::Create {
            role,
            what: prefix.service(role, what),
            detail,
        };
        macro_rules! create_pubsub {
            ($ch:expr, $payload:ty, $header:ty, $buffer:expr) => {{
                let name = service_name(prefix, role, $ch).map_err(|e| err($ch, e))?;
                pubsub_builder!(node, name, $payload, $header, $buffer)
                    .create()
                    .map_err(|e| err($ch, format!("{e:?}")))?
            }};
        }
        macro_rules! create_event {
            ($ch:expr) => {{
                let name = service_name(prefix, role, $ch).map_err(|e| err($ch, e))?;
                event_builder!(node, name)
                    .create()
                    .map_err(|e| err($ch, format!("{e:?}")))?
            }};
        }
        Ok(Services {
            ctl_down: create_pubsub!(Channel::ControlDown, u8, ControlHeader, CONTROL_BUFFER),
            ctl_up: create_pubsub!(Channel::ControlUp, u8, ControlHeader, CONTROL_BUFFER),
            step_down: create_pubsub!(Channel::StepDown, [f64; 3], StepHeader, DATA_BUFFER),
            state_up: create_pubsub!(Channel::StateUp, [f64; 3], StateHeader, DATA_BUFFER),
            ev_down: create_event!(Channel::EventDown),
            ev_up: create_event!(Channel::EventUp),
        })
    }

    /// Opens all six services (participant side). `NotYet` while the coupler has not created
    /// them (all of them: the coupler creates the event services last).
    pub fn open(node: &Node<Ipc>, prefix: &RunPrefix, role: Role) -> Result<Services, OpenFailure> {
        macro_rules! open_pubsub {
            ($ch:expr, $payload:ty, $header:ty, $buffer:expr) => {{
                let name = service_name(prefix, role, $ch).map_err(OpenFailure::Fatal)?;
                match pubsub_builder!(node, name, $payload, $header, $buffer).open() {
                    Ok(s) => s,
                    Err(e) => {
                        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as E;
                        let text = format!("{}: {e:?}", prefix.service(role, $ch));
                        return Err(match e {
                            E::DoesNotExist
                            | E::HangsInCreation
                            | E::IsMarkedForDestruction
                            | E::InternalFailure
                            | E::ServiceInCorruptedState => OpenFailure::NotYet(text),
                            // The coupler built its services from other wire types: another
                            // protocol version (the Hello would have said so, but it travels
                            // on these very services).
                            E::IncompatibleTypes => OpenFailure::Fatal(format!(
                                "{text}: the coupler's messages have another layout than ours \
                                 (protocol version {}): it speaks another protocol version; \
                                 build this participant against the coupler's protocol crate",
                                crate::PROTOCOL_VERSION
                            )),
                            _ => OpenFailure::Fatal(text),
                        });
                    }
                }
            }};
        }
        macro_rules! open_event {
            ($ch:expr) => {{
                let name = service_name(prefix, role, $ch).map_err(OpenFailure::Fatal)?;
                match event_builder!(node, name).open() {
                    Ok(s) => s,
                    Err(e) => {
                        use iceoryx2::service::builder::event::EventOpenError as E;
                        let text = format!("{}: {e:?}", prefix.service(role, $ch));
                        return Err(match e {
                            E::DoesNotExist
                            | E::HangsInCreation
                            | E::IsMarkedForDestruction
                            | E::InternalFailure
                            | E::ServiceInCorruptedState => OpenFailure::NotYet(text),
                            _ => OpenFailure::Fatal(text),
                        });
                    }
                }
            }};
        }
        // Open the event services first: the coupler creates them last, so once they exist
        // every service does.
        let ev_down = open_event!(Channel::EventDown);
        let ev_up = open_event!(Channel::EventUp);
        Ok(Services {
            ctl_down: open_pubsub!(Channel::ControlDown, u8, ControlHeader, CONTROL_BUFFER),
            ctl_up: open_pubsub!(Channel::ControlUp, u8, ControlHeader, CONTROL_BUFFER),
            step_down: open_pubsub!(Channel::StepDown, [f64; 3], StepHeader, DATA_BUFFER),
            state_up: open_pubsub!(Channel::StateUp, [f64; 3], StateHeader, DATA_BUFFER),
            ev_down,
            ev_up,
        })
    }
}

/// The ports of one side. `OH`/`IH`: header of the outgoing/incoming data samples.
pub(crate) struct Ports<OH: std::fmt::Debug + ZeroCopySend, IH: std::fmt::Debug + ZeroCopySend> {
    pub ctl_out: Publisher<Ipc, [u8], ControlHeader>,
    pub ctl_in: Subscriber<Ipc, [u8], ControlHeader>,
    pub data_out: Publisher<Ipc, [[f64; 3]], OH>,
    pub data_in: Subscriber<Ipc, [[f64; 3]], IH>,
    pub notifier: Notifier<Ipc>,
    pub listener: Listener<Ipc>,
}

fn control_publisher(
    f: &PubSub<ControlHeader, u8>,
) -> Result<Publisher<Ipc, [u8], ControlHeader>, String> {
    f.publisher_builder()
        .initial_max_slice_len(INITIAL_CONTROL_BYTES)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(LOANED)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| format!("control publisher: {e:?}"))
}

fn data_publisher<H: std::fmt::Debug + ZeroCopySend + Default>(
    f: &PubSub<H, [f64; 3]>,
) -> Result<Publisher<Ipc, [[f64; 3]], H>, String> {
    f.publisher_builder()
        .initial_max_slice_len(INITIAL_DATA_ELEMENTS)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(LOANED)
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| format!("data publisher: {e:?}"))
}

fn control_subscriber(
    f: &PubSub<ControlHeader, u8>,
) -> Result<Subscriber<Ipc, [u8], ControlHeader>, String> {
    f.subscriber_builder()
        .buffer_size(CONTROL_BUFFER)
        .create()
        .map_err(|e| format!("control subscriber: {e:?}"))
}

fn data_subscriber<H: std::fmt::Debug + ZeroCopySend>(
    f: &PubSub<H, [f64; 3]>,
) -> Result<Subscriber<Ipc, [[f64; 3]], H>, String> {
    f.subscriber_builder()
        .buffer_size(DATA_BUFFER)
        .create()
        .map_err(|e| format!("data subscriber: {e:?}"))
}

impl Ports<StepHeader, StateHeader> {
    /// The coupler's ports: it publishes control-down and steps, subscribes to control-up and
    /// states.
    pub fn coupler(s: &Services) -> Result<Self, String> {
        Ok(Ports {
            ctl_out: control_publisher(&s.ctl_down)?,
            ctl_in: control_subscriber(&s.ctl_up)?,
            data_out: data_publisher(&s.step_down)?,
            data_in: data_subscriber(&s.state_up)?,
            notifier: s
                .ev_down
                .notifier_builder()
                .create()
                .map_err(|e| format!("notifier: {e:?}"))?,
            listener: s
                .ev_up
                .listener_builder()
                .create()
                .map_err(|e| format!("listener: {e:?}"))?,
        })
    }
}

impl Ports<StateHeader, StepHeader> {
    /// The participant's ports, mirror image of the coupler's. Subscribers and the listener are
    /// created before the publishers, so that everything the coupler sends after our Hello
    /// reaches us.
    pub fn participant(s: &Services) -> Result<Self, String> {
        let ctl_in = control_subscriber(&s.ctl_down)?;
        let data_in = data_subscriber(&s.step_down)?;
        let listener = s
            .ev_down
            .listener_builder()
            .create()
            .map_err(|e| format!("listener: {e:?}"))?;
        Ok(Ports {
            ctl_out: control_publisher(&s.ctl_up)?,
            ctl_in,
            data_out: data_publisher(&s.state_up)?,
            data_in,
            notifier: s
                .ev_up
                .notifier_builder()
                .create()
                .map_err(|e| format!("notifier: {e:?}"))?,
            listener,
        })
    }
}
