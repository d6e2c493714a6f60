//! Discrete events: NetCons, the priority queue, threshold detection and self-events
//! (docs/neuron-semantics.md §2.2: events due by t + dt/2 are delivered at the start of a step).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// A mechanism instance: index into `Simulation`'s mechanism list and the instance number in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Target {
    pub mech: u32,
    pub instance: u32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    /// Insertion number: events due at the same time are delivered in the order they were sent.
    pub seq: u64,
    pub target: Target,
    /// 0 for NetCon events; the net_send flag for self-events.
    pub flag: f64,
    /// The NetCon whose weights NET_RECEIVE sees (a self-event keeps the one it was sent under).
    pub netcon: Option<u32>,
    pub self_event: bool,
}

impl Eq for Event {}
impl PartialOrd for Event {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Event {
    /// Reversed, so that `BinaryHeap` pops the earliest event first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.t.total_cmp(&self.t).then(other.seq.cmp(&self.seq))
    }
}

#[derive(Debug, Default)]
pub struct EventQueue {
    heap: BinaryHeap<Event>,
    next_seq: u64,
}

impl EventQueue {
    pub fn clear(&mut self) {
        self.heap.clear();
        self.next_seq = 0;
    }

    pub fn push(
        &mut self,
        t: f64,
        target: Target,
        flag: f64,
        netcon: Option<u32>,
        self_event: bool,
    ) {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.heap.push(Event {
            t,
            seq,
            target,
            flag,
            netcon,
            self_event,
        });
    }

    /// Whether an event is due at or before `until`.
    #[inline]
    pub fn has_due(&self, until: f64) -> bool {
        self.heap.peek().is_some_and(|e| e.t <= until)
    }

    /// The earliest event if it is due at or before `until`.
    pub fn pop_due(&mut self, until: f64) -> Option<Event> {
        if self.heap.peek().is_some_and(|e| e.t <= until) {
            self.heap.pop()
        } else {
            None
        }
    }

    /// `net_move`: the pending self-event of `target` moves to `t` (nothing when there is none).
    pub fn move_self_event(&mut self, target: Target, t: f64) {
        let mut events = std::mem::take(&mut self.heap).into_vec();
        if let Some(e) = events
            .iter_mut()
            .filter(|e| e.self_event && e.target == target)
            .min_by_key(|e| e.seq)
        {
            e.t = t;
        }
        self.heap = events.into();
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

/// Where spikes come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Source {
    /// Upward crossings of `threshold` by the voltage of a node.
    Voltage { node: u32, threshold: f64 },
    /// A point process or artificial cell that calls net_event.
    Cell(Target),
}

#[derive(Clone, Debug)]
pub struct NetCon {
    pub source: Source,
    pub target: Option<Target>,
    pub delay: f64,
    /// The NET_RECEIVE arguments (weights, then per-connection state).
    pub args: Vec<f64>,
    /// The weights given in the model file, restored at finitialize.
    pub initial_args: Vec<f64>,
    /// Index of the threshold detector for a voltage source.
    pub detector: Option<u32>,
}

/// A voltage threshold detector (NEURON's PreSyn): fires once per upward crossing.
#[derive(Clone, Debug)]
pub struct Detector {
    pub node: u32,
    pub threshold: f64,
    pub above: bool,
}

impl Detector {
    /// Whether `v` is a new crossing (v > threshold after having been at or below it).
    pub fn check(&mut self, v: f64) -> bool {
        let above = v > self.threshold;
        let fired = above && !self.above;
        self.above = above;
        fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queue_orders_by_time_then_sending_order() {
        let mut q = EventQueue::default();
        let a = Target {
            mech: 0,
            instance: 0,
        };
        q.push(2.0, a, 1.0, None, true);
        q.push(1.0, a, 2.0, None, false);
        q.push(1.0, a, 3.0, None, false);
        assert_eq!(q.pop_due(0.5), None);
        assert_eq!(q.pop_due(1.0).map(|e| e.flag), Some(2.0));
        assert_eq!(q.pop_due(1.0).map(|e| e.flag), Some(3.0));
        assert_eq!(q.pop_due(1.9), None);
        q.move_self_event(a, 1.5);
        assert_eq!(q.pop_due(1.9).map(|e| e.t), Some(1.5));
    }

    #[test]
    fn detector_fires_once_per_crossing() {
        let mut d = Detector {
            node: 0,
            threshold: 0.0,
            above: false,
        };
        let fired: Vec<bool> = [-1.0, 0.0, 1.0, 2.0, -1.0, 3.0]
            .iter()
            .map(|&v| d.check(v))
            .collect();
        assert_eq!(fired, vec![false, false, true, false, false, true]);
    }
}
