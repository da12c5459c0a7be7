//! The receiver agents' side: a subscriber to one front end's blocks, which also watches
//! whether the front end's process is alive.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use num_complex::Complex;

use crate::block::{IqBlockHeader, IqSample};
use crate::publisher::{node_name, open_service};
use crate::{FrontendError, ServiceConfig};

/// Whether a live front end is publishing on the service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrontEndState {
    /// A publisher whose process is alive is connected.
    Alive,
    /// No live publisher: none has connected yet, or its process died (crash, `kill -9`) or
    /// left. Blocks it sent before are still delivered first.
    Lost,
}

/// One received block, borrowed from shared memory until dropped.
pub struct ReceivedBlock {
    sample: Sample<ipc::Service, [IqSample], IqBlockHeader>,
}

impl std::fmt::Debug for ReceivedBlock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReceivedBlock")
            .field("header", self.header())
            .finish()
    }
}

impl ReceivedBlock {
    /// The block's header.
    pub fn header(&self) -> &IqBlockHeader {
        self.sample.user_header()
    }

    /// The samples, in place in shared memory.
    pub fn samples(&self) -> &[IqSample] {
        self.sample.payload()
    }

    /// The samples as `Complex<f32>`, in place in shared memory (no copy: [`IqSample`] and
    /// `Complex<f32>` have the same layout, checked by `bytemuck`).
    pub fn complex_samples(&self) -> &[Complex<f32>] {
        bytemuck::cast_slice(self.samples())
    }

    /// Appends the samples to `out` as `Complex<f32>`.
    pub fn copy_into(&self, out: &mut Vec<Complex<f32>>) {
        out.extend(self.samples().iter().map(|s| Complex::new(s.re, s.im)));
    }
}

/// What [`IqSubscriber::poll`] found.
#[derive(Debug)]
pub enum SubscriberEvent {
    /// The next block.
    Block(ReceivedBlock),
    /// The front end's state changed.
    State(FrontEndState),
}

/// Receives one front end's blocks; any number of receivers may subscribe to one front end.
pub struct IqSubscriber {
    node: Node<ipc::Service>,
    service: PubSubFactory<ipc::Service, [IqSample], IqBlockHeader>,
    subscriber: Subscriber<ipc::Service, [IqSample], IqBlockHeader>,
    state: FrontEndState,
    liveness_interval: Duration,
    last_check: Option<Instant>,
    last: Option<(u64, u64)>,
    missed_blocks: u64,
    /// A block held back while its front end's `Alive` is reported first.
    pending: Option<ReceivedBlock>,
}

impl std::fmt::Debug for IqSubscriber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IqSubscriber")
            .field("service", self.service.name())
            .field("state", &self.state)
            .field("missed_blocks", &self.missed_blocks)
            .finish()
    }
}

impl IqSubscriber {
    /// Subscribes (creating the service if no front end has yet). The front end's liveness is
    /// checked at most every `liveness_interval` by [`Self::poll`].
    pub fn new(config: &ServiceConfig, liveness_interval: Duration) -> Result<Self, FrontendError> {
        let node = NodeBuilder::new()
            .name(&node_name("receiver", &config.service)?)
            .create::<ipc::Service>()
            .map_err(|e| FrontendError::ipc("creating the iceoryx2 node", e))?;
        let service = open_service(&node, config)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(config.subscriber_buffer_blocks)
            .create()
            .map_err(|e| FrontendError::ipc("creating the iceoryx2 subscriber", e))?;
        Ok(Self {
            node,
            service,
            subscriber,
            state: FrontEndState::Lost,
            liveness_interval,
            last_check: None,
            last: None,
            missed_blocks: 0,
            pending: None,
        })
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The front end's state at the last check.
    pub fn state(&self) -> FrontEndState {
        self.state
    }

    /// Blocks missing from the sequence so far (the subscriber fell behind a lossy front end).
    pub fn missed_blocks(&self) -> u64 {
        self.missed_blocks
    }

    /// Checks now whether a publisher with a live process is connected.
    pub fn check_front_end(&mut self) -> Result<FrontEndState, FrontendError> {
        let mut publisher_nodes = HashSet::new();
        self.service.dynamic_config().list_publishers(|p| {
            publisher_nodes.insert(p.node_id);
            CallbackProgression::Continue
        });
        let mut alive = false;
        if !publisher_nodes.is_empty() {
            self.service
                .nodes(|state| {
                    if let NodeState::Alive(view) = &state
                        && publisher_nodes.contains(view.id())
                    {
                        alive = true;
                        return CallbackProgression::Stop;
                    }
                    CallbackProgression::Continue
                })
                .map_err(|e| FrontendError::ipc("listing the service's nodes", e))?;
        }
        self.last_check = Some(Instant::now());
        Ok(if alive {
            FrontEndState::Alive
        } else {
            FrontEndState::Lost
        })
    }

    /// The next block if one is waiting; otherwise, at most every liveness interval, a change
    /// of the front end's state; otherwise `None`.
    pub fn poll(&mut self) -> Result<Option<SubscriberEvent>, FrontendError> {
        if let Some(block) = self.pending.take() {
            return Ok(Some(SubscriberEvent::Block(block)));
        }
        let received = self
            .subscriber
            .receive()
            .map_err(|e| FrontendError::ipc("receiving a block", e))?;
        if let Some(sample) = received {
            let h = sample.user_header();
            if let Some((stream, seq)) = self.last
                && stream == h.stream_id
                && h.sequence > seq + 1
            {
                self.missed_blocks += h.sequence - seq - 1;
            }
            self.last = Some((h.stream_id, h.sequence));
            if self.state == FrontEndState::Lost {
                // A block from a (new) front end: report it alive before the block.
                self.state = FrontEndState::Alive;
                self.pending = Some(ReceivedBlock { sample });
                return Ok(Some(SubscriberEvent::State(FrontEndState::Alive)));
            }
            return Ok(Some(SubscriberEvent::Block(ReceivedBlock { sample })));
        }
        let due = self
            .last_check
            .is_none_or(|t| t.elapsed() >= self.liveness_interval);
        if due {
            let now = self.check_front_end()?;
            if now != self.state {
                self.state = now;
                return Ok(Some(SubscriberEvent::State(now)));
            }
        }
        Ok(None)
    }

    /// Polls until `accept` takes an event or `timeout` passes, sleeping `idle` between empty
    /// polls. Returns the accepted event, or `None` at the timeout.
    pub fn wait_for(
        &mut self,
        timeout: Duration,
        idle: Duration,
        mut accept: impl FnMut(&SubscriberEvent) -> bool,
    ) -> Result<Option<SubscriberEvent>, FrontendError> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            match self.poll()? {
                Some(ev) if accept(&ev) => return Ok(Some(ev)),
                Some(_) => {}
                None => std::thread::sleep(idle),
            }
        }
        Ok(None)
    }
}
