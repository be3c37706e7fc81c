//! The registry of open rooms: creating one (within the limits, under a fresh random
//! code) starts its task; the rest find it by its code.

use super::*;

/// The open rooms, and the CPU budget their races share.
#[derive(Clone)]
pub struct Rooms {
    open: Arc<Mutex<BTreeMap<String, RoomHandle>>>,
    pub budget: Budget,
}

impl Default for Rooms {
    fn default() -> Self {
        Rooms::new(Budget::of_this_machine())
    }
}

impl Rooms {
    pub fn new(budget: Budget) -> Self {
        Rooms {
            open: Arc::default(),
            budget,
        }
    }

    /// Opens a room for `owner` and starts its task; the owner joins it next (as its host).
    pub fn create(
        &self,
        config: RoomConfig,
        limits: RoomLimits,
        owner: Owner,
    ) -> Result<RoomHandle, Refusal> {
        let mut open = self.open.lock().expect("the room registry");
        if open.len() >= limits.total {
            return Err(Refusal::TooManyRooms);
        }
        let mine = open
            .values()
            .filter(|h| h.owner.client == owner.client)
            .count();
        if mine >= limits.per_client {
            return Err(Refusal::Limit(format!(
                "you have {mine} rooms open, the most one player may have; \
                 a room closes when its last player has left"
            )));
        }
        let here = open.values().filter(|h| h.owner.ip == owner.ip).count();
        if here >= limits.per_address {
            return Err(Refusal::Limit(format!(
                "{here} rooms are open from your address, the most it may have"
            )));
        }
        let code = loop {
            let code = room_code(crate::sessions::random_u64());
            if !open.contains_key(&code) {
                break code;
            }
        };
        let summary = RoomSummary {
            code: code.clone(),
            track: config.track.name.clone(),
            laps: config.laps,
            players: 0,
            max_players: config.max_players,
            racing: false,
        };
        let (summary_tx, summary_rx) = watch::channel(summary.clone());
        let (tx, rx) = mpsc::channel(INBOX);
        let stats = Arc::new(Mutex::new(RaceStats::default()));
        let handle = RoomHandle {
            code: code.clone(),
            commands: tx,
            summary: summary_rx,
            owner,
            stats: stats.clone(),
        };
        open.insert(code.clone(), handle.clone());
        let room = Room {
            summary,
            summary_tx,
            members: Vec::new(),
            next_car: 0,
            rooms: self.clone(),
            config,
            race: None,
            bots: Vec::new(),
            seq: 0,
            stats,
            lobby_sent: None,
            lobby_due: false,
            empty_since: None,
            starting: false,
            removed: BTreeSet::new(),
            chat: VecDeque::new(),
        };
        tokio::spawn(room.run(rx));
        Ok(handle)
    }

    pub fn get(&self, code: &str) -> Option<RoomHandle> {
        self.open
            .lock()
            .expect("the room registry")
            .get(code)
            .cloned()
    }

    pub fn summaries(&self) -> Vec<RoomSummary> {
        let open = self.open.lock().expect("the room registry");
        open.values().map(|h| h.summary.borrow().clone()).collect()
    }

    /// Every open room's handle.
    pub fn handles(&self) -> Vec<RoomHandle> {
        let open = self.open.lock().expect("the room registry");
        open.values().cloned().collect()
    }

    pub fn count(&self) -> usize {
        self.open.lock().expect("the room registry").len()
    }

    pub(super) fn remove(&self, code: &str) {
        self.open.lock().expect("the room registry").remove(code);
    }
}

/// A room code from 64 random bits, written in [`ROOM_CODE_ALPHABET`] (31^5, 28.6
/// million codes; the registry draws again on a code in use).
fn room_code(random: u64) -> String {
    let mut z = random;
    let alphabet = ROOM_CODE_ALPHABET.as_bytes();
    (0..ROOM_CODE_LEN)
        .map(|_| {
            let c = alphabet[(z % alphabet.len() as u64) as usize] as char;
            z /= alphabet.len() as u64;
            c
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn room_codes_are_random_and_from_the_alphabet() {
        // 31^5 = 28.6 million codes: among 1000 random ones a repeat has a chance of about
        // 1.7 % (the registry draws again on a code in use): allow one.
        let codes: std::collections::BTreeSet<String> = (0..1000)
            .map(|_| room_code(crate::sessions::random_u64()))
            .collect();
        assert!(codes.len() >= 999);
        assert!(codes.iter().all(
            |c| c.len() == ROOM_CODE_LEN && c.chars().all(|ch| ROOM_CODE_ALPHABET.contains(ch))
        ));
    }
}
