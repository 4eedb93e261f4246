// Loaded first, from <head> (a file, not inline: the server's CSP allows no inline script).
// Any script error or panic of the HMI is kept (window.hmiErrors), counted on <body> and shown
// across the top, so that neither a technician nor a test can miss that the page is broken.
window.hmiErrors = [];
(function () {
  const keep = (text) => {
    window.hmiErrors.push(String(text).slice(0, 2000));
    if (document.body) {
      document.body.dataset.hmiErrors = String(window.hmiErrors.length);
      const n = document.getElementById('notice');
      if (n) { n.hidden = false; n.textContent = 'HMI error (reload the page): ' + String(text).split('\n')[0]; }
    }
  };
  const error = console.error.bind(console);
  console.error = (...args) => { keep(args.join(' ')); error(...args); };
  // wasm-bindgen's init() warns when it cannot compile the wasm while it streams in (a wrong
  // Content-Type) and falls back to a slower start: a fault of the server, kept like an error.
  const warn = console.warn.bind(console);
  console.warn = (...args) => { if (String(args[0]).includes('instantiateStreaming')) keep(args.join(' ')); warn(...args); };
  window.addEventListener('error', (e) => keep(e.message || e));
  // Main-thread responsiveness: how late a 100 ms timer ran, at worst (body[data-lag-max-ms]).
  let last = performance.now(), lagMax = 0;
  window.hmiStalls = []; // [start ms, length ms] of every stall over 250 ms
  setInterval(() => {
    const now = performance.now(), lag = now - last - 100;
    last = now;
    if (lag > 250) { window.hmiStalls.push([Math.round(now - lag), Math.round(lag)]); }
    if (lag > lagMax && document.body) { lagMax = lag; document.body.dataset.lagMaxMs = String(Math.round(lag)); }
  }, 100);
  window.addEventListener('unhandledrejection', (e) => {
    const r = String(e.reason);
    if (!r.includes("Using exceptions for control flow")) keep('unhandled rejection: ' + r);
  });
})();
