//! The accept loop under the router: every TCP connection is counted against the server's
//! and its address's caps ([`crate::Limits`]), refused with a `503` and a reason past them,
//! given [`crate::Limits::header_timeout`] to send a request's headers and closed after
//! twice [`crate::Limits::idle_timeout`] without a byte from the client (a WebSocket is
//! closed with the reason after one). Each request carries its
//! peer's address (`ConnectInfo<SocketAddr>`), which the WebSocket handshake needs for the
//! per-address limits.

use crate::AppState;
use axum::extract::ConnectInfo;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::collections::HashMap;
use std::future::Future;
use std::net::IpAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt, ReadBuf};
use tokio::net::TcpListener;
use tower::ServiceExt;

/// Open connections, in all and by address.
#[derive(Clone, Debug, Default)]
pub struct Gate {
    open: Arc<Mutex<(usize, HashMap<IpAddr, usize>)>>,
}

/// One admitted connection; dropping it frees its place.
#[derive(Debug)]
pub struct Pass {
    gate: Gate,
    ip: IpAddr,
}

impl Gate {
    /// A place for a connection from `ip`, or why there is none.
    pub fn admit(&self, ip: IpAddr, total: usize, per_address: usize) -> Result<Pass, String> {
        let mut open = self.open.lock().expect("the connection gate");
        if open.0 >= total {
            return Err(format!("the server has {total} connections open, its most"));
        }
        let here = open.1.entry(ip).or_default();
        if *here >= per_address {
            return Err(format!(
                "{per_address} connections are open from your address, the most it may have"
            ));
        }
        *here += 1;
        open.0 += 1;
        Ok(Pass {
            gate: self.clone(),
            ip,
        })
    }

    /// Connections open now.
    pub fn open(&self) -> usize {
        self.open.lock().expect("the connection gate").0
    }
}

impl Drop for Pass {
    fn drop(&mut self) {
        let mut open = self.gate.open.lock().expect("the connection gate");
        open.0 -= 1;
        if let Some(n) = open.1.get_mut(&self.ip) {
            *n -= 1;
            if *n == 0 {
                open.1.remove(&self.ip);
            }
        }
    }
}

/// Serves `state`'s app on `listener` until `shutdown` resolves.
pub async fn serve(
    listener: TcpListener,
    state: AppState,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let limits = state.limits;
    let gate = state.gate.clone();
    let metrics = state.metrics.clone();
    let router = crate::app(state);
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(pair) => pair,
                // Out of file descriptors or the like: the connections open go on; try again
                // in a moment rather than spin.
                Err(e) => {
                    eprintln!("warning: accept: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => return Ok(()),
        };
        let _ = stream.set_nodelay(true);
        let pass = gate.admit(
            peer.ip(),
            limits.max_connections,
            limits.connections_per_address,
        );
        let router = router.clone();
        let metrics = metrics.clone();
        tokio::spawn(async move {
            let pass = match pass {
                Ok(pass) => pass,
                Err(why) => {
                    metrics.refused_connections.inc();
                    refuse(stream, &why).await;
                    return;
                }
            };
            let service = router.map_request(move |mut request: axum::extract::Request<_>| {
                request.extensions_mut().insert(ConnectInfo(peer));
                request
            });
            // Twice the idle timeout: a WebSocket falls silent first where it can say why.
            let io = TokioIo::new(Watched::new(stream, limits.idle_timeout * 2));
            let connection = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(limits.header_timeout)
                .serve_connection(io, hyper_util::service::TowerToHyperService::new(service))
                .with_upgrades();
            // A client that went away or timed out is no error of the server's.
            let _ = connection.await;
            drop(pass);
        });
    }
}

/// Answers a connection the caps leave no place for: a plain `503` with the reason, then
/// closed (a browser shows the text; a WebSocket client fails its handshake with it).
async fn refuse(mut stream: tokio::net::TcpStream, why: &str) {
    let body = format!("Hempster is busy: {why}.\n");
    let response = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain; charset=utf-8\r\n\
         content-length: {}\r\nretry-after: 5\r\nconnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(2), async {
        stream.write_all(response.as_bytes()).await?;
        stream.shutdown().await
    })
    .await;
}

/// A stream that fails its reads with `TimedOut` once its peer has sent nothing for
/// `idle`: a connection nobody speaks on is closed, whatever protocol it speaks.
pub struct Watched<T> {
    io: T,
    idle: Duration,
    deadline: Pin<Box<tokio::time::Sleep>>,
}

impl<T> Watched<T> {
    pub fn new(io: T, idle: Duration) -> Self {
        Watched {
            io,
            idle,
            deadline: Box::pin(tokio::time::sleep(idle)),
        }
    }
}

impl<T: AsyncRead + Unpin> AsyncRead for Watched<T> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        let before = buf.filled().len();
        let this = &mut *self;
        match Pin::new(&mut this.io).poll_read(cx, buf) {
            Poll::Ready(Ok(())) => {
                if buf.filled().len() > before {
                    let next = tokio::time::Instant::now() + this.idle;
                    this.deadline.as_mut().reset(next);
                }
                Poll::Ready(Ok(()))
            }
            Poll::Pending => match this.deadline.as_mut().poll(cx) {
                Poll::Ready(()) => Poll::Ready(Err(std::io::Error::new(
                    std::io::ErrorKind::TimedOut,
                    "the client sent nothing for too long",
                ))),
                Poll::Pending => Poll::Pending,
            },
            other => other,
        }
    }
}

impl<T: AsyncWrite + Unpin> AsyncWrite for Watched<T> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.io).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.io).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.io).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gate_caps_connections_in_all_and_by_address_and_frees_them() {
        let gate = Gate::default();
        let a: IpAddr = [10, 0, 0, 1].into();
        let b: IpAddr = [10, 0, 0, 2].into();
        let first = gate.admit(a, 3, 2).unwrap();
        let _second = gate.admit(a, 3, 2).unwrap();
        assert!(gate.admit(a, 3, 2).unwrap_err().contains("your address"));
        let _third = gate.admit(b, 3, 2).unwrap();
        assert!(
            gate.admit(b, 3, 2)
                .unwrap_err()
                .contains("the server has 3")
        );
        drop(first);
        assert_eq!(gate.open(), 2);
        assert!(gate.admit(a, 3, 2).is_ok());
    }
}
