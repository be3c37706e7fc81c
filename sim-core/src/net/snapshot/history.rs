//! The cars of one snapshot, and the snapshots each end keeps to code and decode deltas.

use super::bits::{BitReader, BitWriter};
use super::car::{CarSnapshot, read_car, write_car};
use crate::tick::Tick;
use glam::IVec3;
use std::collections::VecDeque;

/// The cars of one snapshot as both ends keep them: after tick `tick`, each car's id and
/// state in grid order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SnapshotCars {
    pub tick: Tick,
    pub cars: Vec<(u32, CarSnapshot)>,
}

impl SnapshotCars {
    pub fn get(&self, id: u32) -> Option<&CarSnapshot> {
        self.cars.iter().find(|(c, _)| *c == id).map(|(_, s)| s)
    }

    /// Packs the cars, each against itself in `baseline` where it is there.
    pub fn encode(&self, reference: IVec3, baseline: Option<&SnapshotCars>) -> Vec<u8> {
        let mut w = BitWriter::default();
        for (id, car) in &self.cars {
            let base = baseline.and_then(|b| Some((b.get(*id)?, self.tick.checked_sub(b.tick)?)));
            write_car(&mut w, reference, base, car);
        }
        w.into_bytes()
    }

    /// Unpacks what [`SnapshotCars::encode`] packed for cars `ids` (the grid the client
    /// knows); `None` for bytes that do not decode.
    pub fn decode(
        bytes: &[u8],
        reference: IVec3,
        baseline: Option<&SnapshotCars>,
        tick: Tick,
        ids: &[u32],
    ) -> Option<SnapshotCars> {
        let mut r = BitReader::new(bytes);
        let mut cars = Vec::with_capacity(ids.len());
        for &id in ids {
            let base = baseline.and_then(|b| Some((b.get(id)?, tick.checked_sub(b.tick)?)));
            cars.push((id, read_car(&mut r, reference, base)?));
        }
        Some(SnapshotCars { tick, cars })
    }
}

/// Snapshots kept for delta coding, by sequence number: the server keeps what it sent, a
/// client what it received.
#[derive(Clone, Debug)]
pub struct SnapshotHistory {
    capacity: usize,
    entries: VecDeque<(u32, SnapshotCars)>,
}

impl SnapshotHistory {
    pub fn new(capacity: usize) -> Self {
        SnapshotHistory {
            capacity: capacity.max(1),
            entries: VecDeque::new(),
        }
    }

    pub fn push(&mut self, seq: u32, cars: SnapshotCars) {
        if self.entries.len() == self.capacity {
            self.entries.pop_front();
        }
        self.entries.push_back((seq, cars));
    }

    pub fn get(&self, seq: u32) -> Option<&SnapshotCars> {
        self.entries
            .iter()
            .rev()
            .find(|(s, _)| *s == seq)
            .map(|(_, c)| c)
    }

    pub fn newest(&self) -> Option<(u32, &SnapshotCars)> {
        self.entries.back().map(|(s, c)| (*s, c))
    }

    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// A client's side: decodes snapshot `seq` of tick `tick` against the baseline it names
    /// (which must be here), keeps it and returns it. `None` when the baseline is gone or
    /// the bytes do not decode; the client then acknowledges nothing, and the server falls
    /// back to an older baseline or to absolute cars.
    pub fn receive(
        &mut self,
        seq: u32,
        tick: Tick,
        baseline: Option<u32>,
        reference: IVec3,
        bytes: &[u8],
        ids: &[u32],
    ) -> Option<&SnapshotCars> {
        let base = match baseline {
            Some(b) => Some(self.get(b)?),
            None => None,
        };
        let cars = SnapshotCars::decode(bytes, reference, base, tick, ids)?;
        self.push(seq, cars);
        self.entries.back().map(|(_, c)| c)
    }
}
