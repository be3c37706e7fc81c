//! A connection's outbox and the closer beside it: what rooms (and the socket itself)
//! queue for one client, and why the server closes it.

use super::*;

/// A connection's outbox: what rooms (and the socket itself) queue for that client.
/// Sending never waits: a client whose outbox is full is not reading (a slow consumer) and
/// is closed, so it can never stall a room.
#[derive(Clone, Debug)]
pub struct Outbox {
    tx: mpsc::Sender<ServerMessage>,
    closer: Arc<Closer>,
}

/// How anyone holding an outbox closes its connection, with a reason.
#[derive(Debug, Default)]
pub struct Closer {
    notify: Notify,
    reason: Mutex<Option<String>>,
}

impl Closer {
    /// Resolves once someone asked to close; then [`Closer::reason`] says why.
    pub async fn asked(&self) {
        self.notify.notified().await
    }

    pub fn reason(&self) -> Option<String> {
        self.reason.lock().expect("the close reason").clone()
    }
}

/// How long a connection's own reply may wait for room in its outbox: a client that sends
/// requests and does not read the answers is closed after it.
const REPLY_WAIT: Duration = Duration::from_secs(5);

impl Outbox {
    /// An outbox holding up to `capacity` messages, and the writer's end of it.
    pub fn new(capacity: usize) -> (Outbox, mpsc::Receiver<ServerMessage>, Arc<Closer>) {
        let (tx, rx) = mpsc::channel(capacity);
        let closer = Arc::new(Closer::default());
        (
            Outbox {
                tx,
                closer: closer.clone(),
            },
            rx,
            closer,
        )
    }

    /// Queues `message`; false (and the client closed) when the outbox is full, false when
    /// the connection is gone.
    pub fn send(&self, message: ServerMessage) -> bool {
        match self.tx.try_send(message) {
            Ok(()) => true,
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.close("too slow: outbox full");
                false
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        }
    }

    /// Queues the connection's own reply, waiting for room: a burst of requests is answered
    /// at the pace the client reads, and one that does not read is closed.
    pub async fn reply(&self, message: ServerMessage) {
        match tokio::time::timeout(REPLY_WAIT, self.tx.send(message)).await {
            Ok(_) => {}
            Err(_) => self.close("too slow: not reading the replies"),
        }
    }

    /// Closes the connection with `reason` (the first reason given stands).
    pub fn close(&self, reason: &str) {
        let mut r = self.closer.reason.lock().expect("the close reason");
        if r.is_none() {
            *r = Some(reason.to_string());
        }
        drop(r);
        self.closer.notify.notify_one();
    }

    pub fn is_closed(&self) -> bool {
        self.tx.is_closed()
    }

    /// Whether `other` is this very outbox (the same connection), not just the same client.
    pub fn same(&self, other: &Outbox) -> bool {
        self.tx.same_channel(&other.tx)
    }
}
