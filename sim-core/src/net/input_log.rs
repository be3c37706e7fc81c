//! A race's record of the inputs people applied, coded compactly: per car, only the ticks
//! whose frame changed (or that carry a gear request, which counts on its own tick), each
//! as a head byte (the gap since the car's previous record and which fields changed) and a
//! byte per changed field. Replayed (each recorded frame on its tick, held in between) it
//! gives the same inputs to the physics, tick for tick, as the race it was taken from.
//!
//! A person's inputs change far less often than every tick: a client sending at the
//! snapshot rate changes at most every other tick, mostly by steering alone, which costs
//! two bytes. A 16-car race of 10 minutes keeps about 1 MiB here, where a list of every
//! (tick, car, frame) at 24 bytes each kept 26 MiB.

use crate::protocol::InputFrame;
use crate::tick::Tick;

/// The head byte's low bits: the gap to the previous record, less one, when it fits.
const GAP_BITS: u8 = 3;
/// The gap code that says "a varint with the gap, less this, follows the head".
const GAP_ESCAPE: u8 = (1 << GAP_BITS) - 1;
const STEERING: u8 = 1 << GAP_BITS;
const THROTTLE: u8 = STEERING << 1;
const BRAKE: u8 = STEERING << 2;
const HANDBRAKE: u8 = STEERING << 3;
const SHIFT: u8 = STEERING << 4;

/// One car's records.
#[derive(Clone, Debug, PartialEq)]
struct Track {
    car: u32,
    /// The earliest tick the next record may have.
    next: Tick,
    /// The frame in force: the last one recorded.
    held: InputFrame,
    records: usize,
    bytes: Vec<u8>,
}

/// Every person's applied inputs in a race, from tick `start` on.
#[derive(Clone, Debug, PartialEq)]
pub struct InputLog {
    start: Tick,
    cars: Vec<Track>,
}

impl InputLog {
    pub fn new(start: Tick) -> Self {
        InputLog {
            start,
            cars: Vec::new(),
        }
    }

    /// Notes that `frame` was applied to `car` on `tick`. A car's ticks must rise; a tick
    /// before its last record's, or a frame that changes nothing the physics sees (the
    /// held frame again without a gear request), is not recorded.
    pub fn push(&mut self, tick: Tick, car: u32, frame: InputFrame) {
        let start = self.start;
        let k = match self.cars.iter().position(|t| t.car == car) {
            Some(k) => k,
            None => {
                self.cars.push(Track {
                    car,
                    next: start,
                    held: InputFrame::default(),
                    records: 0,
                    bytes: Vec::new(),
                });
                self.cars.len() - 1
            }
        };
        let track = &mut self.cars[k];
        if tick < track.next || (frame == track.held && frame.shift == 0) {
            return;
        }
        let gap = tick - track.next;
        let was = track.held;
        let mut head = if gap < u64::from(GAP_ESCAPE) {
            gap as u8
        } else {
            GAP_ESCAPE
        };
        let changes = [
            (STEERING, frame.steering as u8, was.steering as u8),
            (THROTTLE, frame.throttle, was.throttle),
            (BRAKE, frame.brake, was.brake),
            (HANDBRAKE, frame.handbrake, was.handbrake),
            (SHIFT, frame.shift as u8, was.shift as u8),
        ];
        for &(bit, now, before) in &changes {
            if now != before {
                head |= bit;
            }
        }
        track.bytes.push(head);
        if head & GAP_ESCAPE == GAP_ESCAPE {
            write_varint(&mut track.bytes, gap - u64::from(GAP_ESCAPE));
        }
        for &(bit, now, _) in &changes {
            if head & bit != 0 {
                track.bytes.push(now);
            }
        }
        track.next = tick + 1;
        track.held = frame;
        track.records += 1;
    }

    /// The frame in force for `car`: the last one recorded (a default frame before any).
    pub fn held(&self, car: u32) -> InputFrame {
        self.cars
            .iter()
            .find(|t| t.car == car)
            .map_or_else(InputFrame::default, |t| t.held)
    }

    /// The frames recorded, ordered by tick and, within a tick, by the order the cars were
    /// first recorded: (tick, car, frame).
    pub fn frames(&self) -> Vec<(Tick, u32, InputFrame)> {
        let mut all: Vec<(Tick, usize, u32, InputFrame)> =
            Vec::with_capacity(self.cars.iter().map(|t| t.records).sum());
        for (k, track) in self.cars.iter().enumerate() {
            // The log wrote these bytes itself: they decode.
            let frames = decode(self.start, &track.bytes).unwrap_or_default();
            all.extend(frames.into_iter().map(|(t, f)| (t, k, track.car, f)));
        }
        all.sort_by_key(|&(tick, k, _, _)| (tick, k));
        all.into_iter()
            .map(|(tick, _, car, frame)| (tick, car, frame))
            .collect()
    }

    /// Frames recorded, all cars.
    pub fn len(&self) -> usize {
        self.cars.iter().map(|t| t.records).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of coded records, all cars (what the log costs beyond a few words a car).
    pub fn coded_bytes(&self) -> usize {
        self.cars.iter().map(|t| t.bytes.len()).sum()
    }

    /// The first tick a record may have.
    pub fn start(&self) -> Tick {
        self.start
    }

    /// Each car's coded records, in the order the cars were first recorded: what a replay
    /// file keeps.
    pub fn coded(&self) -> impl Iterator<Item = (u32, &[u8])> {
        self.cars.iter().map(|t| (t.car, t.bytes.as_slice()))
    }

    /// The log whose [`InputLog::coded`] records are `cars`, from tick `start` (read back
    /// from a file). Bytes that do not decode whole (a record cut short, a tick past the
    /// clock's range) or a car twice are an error naming the car.
    pub fn from_coded(start: Tick, cars: &[(u32, Vec<u8>)]) -> Result<InputLog, String> {
        let mut log = InputLog::new(start);
        for (car, bytes) in cars {
            if log.cars.iter().any(|t| t.car == *car) {
                return Err(format!("car {car}'s inputs appear twice"));
            }
            let frames = decode(start, bytes).map_err(|e| format!("car {car}'s inputs: {e}"))?;
            let (next, held) = frames
                .last()
                .map_or((start, InputFrame::default()), |&(t, f)| (t + 1, f));
            log.cars.push(Track {
                car: *car,
                next,
                held,
                records: frames.len(),
                bytes: bytes.clone(),
            });
        }
        Ok(log)
    }
}

/// One car's coded records as (tick, frame), the first tick a record may have being `start`.
fn decode(start: Tick, coded: &[u8]) -> Result<Vec<(Tick, InputFrame)>, String> {
    let mut out = Vec::new();
    let mut next = start;
    let mut held = InputFrame::default();
    let mut bytes = coded.iter().copied();
    let cut = |n: usize| format!("record {} is cut short", n + 1);
    while let Some(head) = bytes.next() {
        let mut gap = u64::from(head & GAP_ESCAPE);
        if gap == u64::from(GAP_ESCAPE) {
            gap = read_varint(&mut bytes)
                .ok_or_else(|| cut(out.len()))?
                .saturating_add(gap);
        }
        let mut field = |bit: u8, value: &mut u8| {
            if head & bit != 0 {
                *value = bytes.next().ok_or_else(|| cut(out.len()))?;
            }
            Ok::<(), String>(())
        };
        let mut steering = held.steering as u8;
        let mut shift = held.shift as u8;
        field(STEERING, &mut steering)?;
        field(THROTTLE, &mut held.throttle)?;
        field(BRAKE, &mut held.brake)?;
        field(HANDBRAKE, &mut held.handbrake)?;
        field(SHIFT, &mut shift)?;
        held.steering = steering as i8;
        held.shift = shift as i8;
        let tick = next
            .checked_add(gap)
            .filter(|t| *t < Tick::MAX)
            .ok_or_else(|| format!("record {} is past the clock's range", out.len() + 1))?;
        out.push((tick, held));
        next = tick + 1;
    }
    Ok(out)
}

fn write_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push(v as u8 | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// None when the bytes end first; a value past 64 bits saturates.
fn read_varint(bytes: &mut impl Iterator<Item = u8>) -> Option<u64> {
    let mut v = 0u64;
    let mut shift = 0u32;
    loop {
        let b = bytes.next()?;
        let bits = u64::from(b & 0x7f);
        if shift >= 64 || (shift > 57 && bits >> (64 - shift) != 0) {
            v = u64::MAX;
        } else {
            v |= bits << shift;
        }
        if b & 0x80 == 0 {
            return Some(v);
        }
        shift = shift.saturating_add(7);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steer(steering: i8) -> InputFrame {
        InputFrame {
            steering,
            throttle: 255,
            ..Default::default()
        }
    }

    #[test]
    fn recorded_frames_come_back_in_tick_order() {
        let mut log = InputLog::new(10);
        log.push(10, 4, steer(1));
        log.push(10, 2, steer(-1));
        log.push(11, 2, steer(-2));
        // 300 ticks later: the gap needs the varint.
        log.push(311, 4, steer(-128));
        log.push(312, 4, steer(127));
        assert_eq!(
            log.frames(),
            [
                (10, 4, steer(1)),
                (10, 2, steer(-1)),
                (11, 2, steer(-2)),
                (311, 4, steer(-128)),
                (312, 4, steer(127)),
            ]
        );
        assert_eq!(log.len(), 5);
    }

    #[test]
    fn a_held_frame_is_not_recorded_again_but_a_gear_request_is() {
        let mut log = InputLog::new(0);
        let up = InputFrame {
            shift: 1,
            ..steer(5)
        };
        log.push(0, 1, steer(5));
        log.push(1, 1, steer(5));
        log.push(2, 1, up);
        // The same request on the next tick is a second shift: it is recorded.
        log.push(3, 1, up);
        log.push(4, 1, steer(5));
        log.push(5, 1, steer(5));
        let ticks: Vec<Tick> = log.frames().iter().map(|f| f.0).collect();
        assert_eq!(ticks, [0, 2, 3, 4]);
        assert_eq!(log.frames()[3].2, steer(5));
    }

    #[test]
    fn a_steering_change_every_other_tick_costs_two_bytes() {
        // A client at the snapshot rate (60 Hz) steering through a corner for a minute.
        let mut log = InputLog::new(0);
        for t in 0..120 * 60u64 {
            log.push(t, 0, steer(((t / 2) % 50) as i8 - 25));
        }
        assert_eq!(log.len(), 60 * 60);
        // Every record but the first (which also sets the throttle) is a head and a byte.
        assert_eq!(log.coded_bytes(), 2 * 60 * 60 + 1);
    }

    #[test]
    fn a_log_read_back_from_its_coded_records_is_the_same_log() {
        let mut log = InputLog::new(3);
        log.push(3, 9, steer(1));
        log.push(400, 9, steer(-7));
        log.push(5, 2, steer(4));
        let coded: Vec<(u32, Vec<u8>)> = log.coded().map(|(c, b)| (c, b.to_vec())).collect();
        let back = InputLog::from_coded(3, &coded).unwrap();
        assert_eq!(back, log);
        // A record cut short, or a gap past the clock, is refused and the car named.
        let mut cut = coded.clone();
        cut[0].1.pop();
        assert_eq!(
            InputLog::from_coded(3, &cut).unwrap_err(),
            "car 9's inputs: record 2 is cut short"
        );
        let far = vec![(
            1,
            vec![
                GAP_ESCAPE, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01,
            ],
        )];
        assert_eq!(
            InputLog::from_coded(0, &far).unwrap_err(),
            "car 1's inputs: record 1 is past the clock's range"
        );
        let twice = vec![(1, vec![]), (1, vec![])];
        assert!(InputLog::from_coded(0, &twice).is_err());
    }

    #[test]
    fn a_tick_before_the_cars_last_record_is_ignored() {
        let mut log = InputLog::new(0);
        log.push(5, 0, steer(3));
        log.push(5, 0, steer(4));
        log.push(2, 0, steer(6));
        assert_eq!(log.frames(), [(5, 0, steer(3))]);
    }
}
