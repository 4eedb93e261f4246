// Starts the wasm HMI (a file, not inline: the server's CSP allows no inline script).
import init from './pkg/web.js';
init().catch((e) => {
  document.body.dataset.hmi = 'failed';
  const n = document.getElementById('notice');
  n.hidden = false;
  n.textContent = 'The HMI failed to start: ' + e;
});
