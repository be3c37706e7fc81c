// The online game's WebSocket: the server's frames go to the page's network client and
// its frames back. A dropped socket is opened again on its own; a close with a reason (the
// server's word: a refusal, too slow a client) is final.
import { banner } from './ui.js';

// A dropped socket is opened again after 0.5 s, 1 s, 2 s, 4 s, then every 5 s, this many
// times before the page gives up.
const RECONNECT_TRIES = 6;
const reconnectDelay = (k) => Math.min(5000, 500 * 2 ** k);

// Connects `page` to this server; `gone(message)` hears the connection end for good.
// Returns `flush` (sends what the page has queued), `drop` (closes the socket as a
// network would, for tests) and `close`.
export function connect(page, gone) {
  let ws = null;
  let tries = 0;
  let over = false;
  const flush = () => {
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    for (const frame of page.take_outgoing()) ws.send(frame);
  };
  const open = () => {
    ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws`);
    ws.binaryType = 'arraybuffer';
    ws.onopen = () => {
      if (tries > 0) page.reconnected();
      tries = 0;
      banner('net-status', '');
      flush();
    };
    ws.onmessage = (e) => { page.receive(new Uint8Array(e.data), performance.now()); flush(); };
    ws.onclose = (e) => {
      if (over) return;
      if (e.reason || tries >= RECONNECT_TRIES) {
        over = true;
        page.closed(e.reason || '');
        banner('net-status', '');
        gone(e.reason ? `The server closed the connection: ${e.reason}` : 'The server went away.');
        return;
      }
      page.disconnected();
      tries += 1;
      banner('net-status', `Connection lost: reconnecting (try ${tries} of ${RECONNECT_TRIES})…`);
      setTimeout(open, reconnectDelay(tries - 1));
    };
  };
  open();
  return {
    flush,
    drop: () => ws?.close(),
    close: () => { over = true; ws?.close(); },
    get over() { return over; },
  };
}
