//! A room's race: starting it from the lobby, its clock (the budget's share of real time),
//! the snapshots each member gets against the baseline it acknowledged, catching up a
//! member who joins mid-race, and storing the results when it ends.

use super::*;

/// The lobby name of the `k`th autopilot driver.
pub(super) fn bot_name(k: usize) -> String {
    format!("Autopilot {}", k + 1)
}

impl Room {
    /// Steps the race up to where the room's clock says it should be; true when it is over.
    pub(super) fn advance(&mut self) -> bool {
        let Some(running) = self.race.as_mut() else {
            return false;
        };
        let now = Instant::now();
        let rate = TICK_HZ as f64 * self.config.time_scale;
        let share = self
            .rooms
            .budget
            .ask(&self.summary.code, running.pace.asks(rate));
        let (due, deferred) = running.pace.advance(now, rate, share);
        self.config.metrics.ticks_deferred.inc_by(deferred);
        let mut messages = Vec::new();
        let mut durations = Vec::new();
        while running.session.tick() < due
            && durations.len() < MAX_CATCH_UP
            && !running.session.is_over()
        {
            let t0 = Instant::now();
            messages.extend(running.session.step());
            let d = t0.elapsed().as_secs_f64();
            running.pace.stepped(d);
            durations.push(d);
        }
        let period = 1.0 / rate;
        let slowest = durations.iter().copied().fold(0.0, f64::max);
        if (slowest > period || share < 1.0) && running.pace.may_warn(now) {
            let cars = running.grid.len();
            let code = &self.summary.code;
            if share < 1.0 {
                eprintln!(
                    "warning: room {code}: {cars} cars ask for {:.2} CPU-s a second, more than \
                     their share of the {:.2} budget: running at {:.0} % speed",
                    running.pace.asks(rate),
                    self.rooms.budget.capacity(),
                    share * 100.0
                );
            } else {
                eprintln!(
                    "warning: room {code}: a tick of {cars} cars took {:.1} ms, over its {:.1} ms \
                     period",
                    slowest * 1e3,
                    period * 1e3
                );
            }
        }
        let over = running.session.is_over();
        for message in messages {
            for m in &self.members {
                m.outbox.send(message.clone());
            }
        }
        let due = Instant::now() >= running.next_snapshot;
        if !durations.is_empty() && due && !over {
            let t0 = Instant::now();
            // On a fixed schedule, not a period after the last one: the room wakes once a
            // tick, and waiting a whole period from a late wake-up would send at 40 Hz.
            running.next_snapshot += SNAPSHOT_PERIOD;
            if running.next_snapshot <= t0 {
                running.next_snapshot = t0 + SNAPSHOT_PERIOD;
            }
            self.seq = self.seq.wrapping_add(1);
            running.send_snapshot(self.seq, &self.members);
            // The snapshot belongs to the tick it follows.
            if let Some(last) = durations.last_mut() {
                *last += t0.elapsed().as_secs_f64();
            }
        }
        self.record_ticks(&durations, period);
        over
    }

    /// Ticks that took `durations` (s), each `period` long at most to keep up: into the
    /// metrics and the room's stats.
    fn record_ticks(&self, durations: &[f64], period: f64) {
        let mut stats = self.stats.lock().expect("the room's race stats");
        if let Some(running) = &self.race {
            stats.input_log_bytes = running.session.input_log().coded_bytes();
        }
        for &d in durations {
            self.config.metrics.tick(d);
            stats.ticks.record(d);
            if d > period {
                stats.ticks.overruns += 1;
                self.config.metrics.tick_overruns.inc();
            }
        }
    }

    /// Writes the race's replay into the archive, off the room's thread (the race may be
    /// over, or left unfinished when its room closes).
    pub(super) fn save_replay(&self) {
        let Some(running) = self.race.as_ref() else {
            return;
        };
        let archive = self.config.archive.clone();
        if !archive.is_kept() {
            return;
        }
        let replay = running.session.replay();
        let room = self.summary.code.clone();
        let metrics = self.config.metrics.clone();
        tokio::task::spawn_blocking(move || {
            if let Err(e) = archive.save(&replay, &room, crate::replays::SERVER) {
                metrics.store_failures.inc();
                eprintln!("warning: the replay of room {room}'s race not kept: {e:#}");
            }
        });
    }

    /// Stores the race (one transaction, off the room's thread) and its replay, and goes
    /// back to the lobby, where nobody is ready for the next race yet.
    pub(super) fn finish_race(&mut self) {
        self.save_replay();
        if let Some(running) = self.race.take() {
            let record = RaceRecord {
                room: self.summary.code.clone(),
                track: self.config.track.name.clone(),
                laps: u32::from(self.config.laps),
                ended_at: crate::unix_now() as i64,
                results: running
                    .session
                    .results()
                    .into_iter()
                    .map(|r| {
                        let (name, blueprint) =
                            running.grid.get(&r.car).cloned().unwrap_or_default();
                        ResultRecord::of(r, name, blueprint)
                    })
                    .collect(),
            };
            let store = self.config.store.clone();
            let metrics = self.config.metrics.clone();
            tokio::task::spawn_blocking(move || {
                if let Err(e) = store.record(&record) {
                    metrics.store_failures.inc();
                    eprintln!("warning: race in room {} not stored: {e}", record.room);
                }
            });
        }
        self.rooms.budget.leave(&self.summary.code);
        self.summary.racing = false;
        for m in &mut self.members {
            m.ready = false;
        }
        // Who joined during the race drives in the next one, as far as the seats go.
        let mut players = self.players();
        for m in &mut self.members {
            if m.waiting.is_some() && players < self.summary.max_players as usize {
                let car = m.waiting.take().expect("just checked");
                m.car = Some((self.next_car, car));
                self.next_car += 1;
                m.membership.seat(true);
                players += 1;
            }
        }
        self.summary.players = self.players() as u8;
        self.summary_tx.send_replace(self.summary.clone());
    }

    pub(super) fn start_race(&mut self) -> Result<(), Refusal> {
        let entries: Vec<Entry> = self
            .members
            .iter()
            .filter_map(|m| {
                m.car.as_ref().map(|(id, car)| Entry {
                    car: *id,
                    blueprint: car.clone(),
                    person: Some(m.client),
                    name: m.name.clone(),
                    aids: m.aids,
                })
            })
            .chain(self.bots.iter().enumerate().map(|(k, (id, car))| Entry {
                car: *id,
                blueprint: car.clone(),
                person: None,
                name: bot_name(k),
                aids: None,
            }))
            .collect();
        let file = TrackRef {
            name: self.config.track.name.clone(),
            digest: self.config.track.digest,
        };
        let session = Session::new(
            &self.config.track.track,
            file,
            u32::from(self.config.laps),
            &entries,
        )
        .map_err(Refusal::Protocol)?;
        // Everyone knows the grid's names before the countdown names its cars.
        if self.lobby_due {
            self.send_lobby();
        }
        let countdown = ServerMessage::Countdown {
            now: session.tick(),
            go: session.go(),
            grid: session.grid(),
        };
        for m in &self.members {
            m.outbox.send(countdown.clone());
        }
        let grid = entries
            .into_iter()
            .map(|e| (e.car, (e.name, e.blueprint)))
            .collect();
        *self.stats.lock().expect("the room's race stats") = RaceStats::default();
        self.race = Some(Running {
            pace: Pace::new(session.tick(), Instant::now()),
            session,
            grid,
            next_snapshot: Instant::now(),
            marks: BTreeMap::new(),
            history: SnapshotHistory::new(SERVER_HISTORY),
        });
        for m in &mut self.members {
            m.acked = None;
        }
        self.summary.racing = true;
        self.summary_tx.send_replace(self.summary.clone());
        Ok(())
    }

    /// A member joining a running race (a reload, a reconnection, a spectator) hears what
    /// the others heard since the start: the countdown with the grid, every lap and every
    /// finish so far, so its HUD and results start right.
    pub(super) fn catch_up(&mut self, client: u32) {
        let Some(running) = self.race.as_ref() else {
            return;
        };
        let mut messages = vec![ServerMessage::Countdown {
            now: running.session.tick(),
            go: running.session.go(),
            grid: running.session.grid(),
        }];
        for entry in running.session.results() {
            let mut best: Option<Tick> = None;
            for (k, &time) in entry.lap_times.iter().enumerate() {
                messages.push(ServerMessage::Lap {
                    id: entry.car,
                    lap: k as u32 + 1,
                    time,
                    best: best.is_none_or(|b| time < b),
                });
                best = Some(best.map_or(time, |b| b.min(time)));
            }
            if let (true, Some(total)) = (entry.finished, entry.total) {
                messages.push(ServerMessage::Finished {
                    id: entry.car,
                    place: entry.place,
                    total,
                });
            }
        }
        for m in messages {
            self.send_to(client, m);
        }
    }
}

impl Running {
    /// Snapshot `seq` of the cars to every member, each delta-coded against the newest
    /// snapshot it acknowledged that is still in the history (absolute without one).
    fn send_snapshot(&mut self, seq: u32, members: &[Member]) {
        let (reference, cars) = self.session.cars();
        // One encoding per baseline in use: on a LAN every client acknowledged the same.
        let mut packed: Vec<(Option<u32>, Vec<u8>)> = Vec::new();
        for m in members {
            let baseline = m.acked.filter(|&b| self.history.get(b).is_some());
            let bytes = match packed.iter().find(|(b, _)| *b == baseline) {
                Some((_, bytes)) => bytes.clone(),
                None => {
                    let bytes = cars.encode(reference, baseline.and_then(|b| self.history.get(b)));
                    packed.push((baseline, bytes.clone()));
                    bytes
                }
            };
            m.outbox.send(ServerMessage::Snapshot {
                seq,
                tick: self.session.tick(),
                baseline,
                reference: reference.to_array(),
                last_input: self.session.last_input(m.client),
                cars: bytes,
            });
        }
        self.history.push(seq, cars);
    }
}
