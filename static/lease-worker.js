// The control lease's heartbeat, on its own thread (a dedicated worker).
//
// Why a worker: the page's main thread also draws the 3D view, and on a software rasteriser under
// load one WebGL frame or shader compile can block it for seconds. Timers and fetch answers on the
// main thread then wait, heartbeats stop, and the server ends the lease (2 s). A worker's timers
// and fetches do not wait for the main thread.
//
// The enabling (hold-to-run) must still stop when the page stops: the main thread confirms the
// hold every 100 ms ({kind: 'enabling', held: true, validMs}); the worker sends enabling: true
// only while the last confirmation is younger than validMs. A frozen page therefore lets the
// enabling lapse (and the arm stand still) within validMs, while the lease itself is kept.
//
// The press is an edge (HG-2): the first heartbeat after held goes false -> true carries
// press: true, the only kind that may take the server's enabling; later ones only keep it. A
// lapsed enabling (a frozen page) is therefore never taken again until the technician releases
// and presses again: the server answers enabling_lapsed and the page says so. The press is used
// up by any answer to the beat that carried it (a refused press needs a new one) and sent again
// when that beat got no answer (web/src/hold.rs EnablingEdge keeps the same rule).
//
// Messages in:  {kind: 'lease', token, leaseId}  (leaseId null: stop beating)
//               {kind: 'enabling', held, validMs}
// Messages out: {kind: 'beat', ok, code, message, reason, enabling, press, rttMs}
'use strict';

const PERIOD_MS = 100;
const TIMEOUT_MS = 1500;
let lease = null;
let timer = null;
let inFlight = false;
let held = false;
let presses = 0; // presses so far
let pressesAnswered = 0; // the last press a heartbeat's answer used up
let enablingUntil = 0;

self.onmessage = (e) => {
  const m = e.data || {};
  if (m.kind === 'lease') {
    lease = m.leaseId ? { token: m.token || null, leaseId: m.leaseId } : null;
    if (lease && timer === null) {
      timer = setInterval(beat, PERIOD_MS);
      beat();
    } else if (!lease && timer !== null) {
      clearInterval(timer);
      timer = null;
      held = false;
      pressesAnswered = presses;
      enablingUntil = 0;
    }
  } else if (m.kind === 'enabling') {
    const changed = Boolean(m.held) !== held;
    held = Boolean(m.held);
    if (changed && held) presses += 1;
    if (!held) pressesAnswered = presses;
    enablingUntil = held ? performance.now() + Number(m.validMs || 0) : 0;
    if (changed) beat();
  }
};

async function beat() {
  if (!lease || inFlight) return;
  inFlight = true;
  const enabling = performance.now() < enablingUntil;
  const press = enabling && presses !== pressesAnswered;
  const pressSent = presses;
  const started = performance.now();
  const headers = {
    'accept': 'application/json',
    'content-type': 'application/json',
    'x-featherlift-lease': lease.leaseId,
  };
  if (lease.token) headers.authorization = 'Bearer ' + lease.token;
  let ok = false;
  let code = null;
  let message = null;
  let reason = null;
  try {
    const r = await fetch('/api/lease/heartbeat', {
      method: 'POST',
      headers,
      credentials: 'same-origin',
      body: JSON.stringify({ enabling, press }),
      signal: AbortSignal.timeout(TIMEOUT_MS),
    });
    ok = r.ok;
    if (press) pressesAnswered = pressSent;
    if (!ok) {
      try {
        const error = (await r.json()).error;
        code = error.code;
        message = error.message;
        reason = error.reason || null;
      } catch (_) {
        code = 'http_' + r.status;
      }
    }
  } catch (_) {
    code = 'network';
  } finally {
    inFlight = false;
  }
  self.postMessage({
    kind: 'beat', ok, code, message, reason, enabling, press, rttMs: performance.now() - started,
  });
}
