//! Headless Chromium for the browser tests: chromedriver on a free loopback port, a fantoccini
//! WebDriver client, helpers to wait on page state, press and hold, drag, and save screenshots.
//!
//! Data flow: a test starts the server ([`crate::sim_server`]), opens a [`Browser`] on its URL,
//! drives the page as a technician would (real pointer input through WebDriver actions), reads
//! what the page shows (DOM text and `data-*` status on `<body>`), and saves a PNG per step.

use fantoccini::actions::{InputSource, MOUSE_BUTTON_LEFT, MouseActions, PointerAction};
use fantoccini::{Client, ClientBuilder, Locator};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The built HMI bundle the server serves; the tests need it.
pub fn require_bundle() -> PathBuf {
    let static_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../static");
    let wasm = static_dir.join("pkg/web_bg.wasm");
    assert!(
        wasm.is_file(),
        "{} is missing: the browser tests need the HMI bundle. Run scripts/test.sh, or \
         `source scripts/tools.sh && build_web`, first.",
        wasm.display()
    );
    static_dir.canonicalize().unwrap_or(static_dir)
}

/// Screenshots taken so far by all browsers of this test binary.
static SHOT_COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Chromium's flags for WebGL2 in a headless container: software rendering through
/// SwiftShader. Never `--disable-software-rasterizer`: it turns WebGL2 off.
const CHROME_ARGS: &[&str] = &[
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--disable-crash-reporter",
];

/// A chromedriver process and one browser session; both end on drop.
pub struct Browser {
    /// The WebDriver client.
    pub client: Client,
    driver: Child,
    profile: PathBuf,
    shots: PathBuf,
    shot_count: usize,
    opened: Instant,
}

impl std::fmt::Debug for Browser {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Browser")
            .field("shots", &self.shots)
            .finish_non_exhaustive()
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

impl Browser {
    /// Starts chromedriver and a headless Chromium with a `width`×`height` window; screenshots
    /// go to `shots` (created), named by step.
    pub async fn open(width: u32, height: u32, shots: &Path) -> Browser {
        let chromium = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
            .into_iter()
            .find(|p| Path::new(p).exists())
            .expect("Chromium is missing: run scripts/test.sh (ensure_chromium) or apt-get install chromium chromium-driver");
        let port = free_port();
        // Its own process group, so that Drop ends Chromium too: killing chromedriver alone
        // leaves the browser running (reparented to init) and rendering the HMI for ever, and a
        // few such leftovers from failed runs load a 2-core machine enough to starve the next.
        let driver = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .process_group(0)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver is missing: run scripts/test.sh (ensure_chromium)");
        let profile =
            std::env::temp_dir().join(format!("featherlift-chrome-{}-{port}", std::process::id()));
        std::fs::create_dir_all(shots).expect("screenshot directory");
        let mut args: Vec<String> = CHROME_ARGS.iter().map(|s| s.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        args.push(format!("--window-size={width},{height}"));
        // Extra Chromium flags for investigations, space-separated.
        if let Ok(extra) = std::env::var("FEATHERLIFT_CHROME_ARGS") {
            args.extend(extra.split_whitespace().map(str::to_string));
        }
        let caps =
            serde_json::json!({ "goog:chromeOptions": { "binary": chromium, "args": args } });
        let serde_json::Value::Object(caps) = caps else {
            unreachable!()
        };
        let url = format!("http://127.0.0.1:{port}");
        let deadline = Instant::now() + Duration::from_secs(20);
        let client = loop {
            match ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
                .capabilities(caps.clone())
                .connect(&url)
                .await
            {
                Ok(c) => break c,
                Err(e) if Instant::now() < deadline => {
                    let _ = e;
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(e) => panic!("chromedriver at {url} did not start a session: {e}"),
            }
        };
        let browser = Browser {
            client,
            driver,
            profile,
            shots: shots.to_path_buf(),
            shot_count: 0,
            opened: Instant::now(),
        };
        browser.fit_viewport(width, height).await;
        browser
    }

    /// Resizes the window so that the page's viewport (`innerWidth` × `innerHeight`) is
    /// `width` × `height`: `--window-size` counts the window's frame too.
    async fn fit_viewport(&self, width: u32, height: u32) {
        let inner = self
            .js("return [window.innerWidth, window.innerHeight];")
            .await;
        // The window's frame on each axis is what the window has beyond its viewport.
        let with_frame = |i: usize, want: u32| {
            let got = inner[i]
                .as_u64()
                .and_then(|v| u32::try_from(v).ok())
                .unwrap_or(want);
            want + want.saturating_sub(got)
        };
        let (w, h) = (with_frame(0, width), with_frame(1, height));
        if (w, h) != (width, height) {
            self.client
                .set_window_size(w, h)
                .await
                .unwrap_or_else(|e| panic!("resize the window to {w}x{h}: {e}"));
        }
    }

    /// The viewport's size and the page's scroll width: `[innerWidth, innerHeight, scrollWidth]`.
    pub async fn viewport(&self) -> [f64; 3] {
        let v = self
            .js("return [window.innerWidth, window.innerHeight, document.documentElement.scrollWidth];")
            .await;
        let n = |i: usize| v[i].as_f64().unwrap_or(f64::NAN);
        [n(0), n(1), n(2)]
    }

    /// Saves a screenshot as `NN-name.png` and returns its path.
    pub async fn shot(&mut self, name: &str) -> PathBuf {
        // One numbering across every browser of the test run, so the files sort in step order.
        self.shot_count = SHOT_COUNT.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
        let path = self
            .shots
            .join(format!("{:02}-{name}.png", self.shot_count));
        let png = self.client.screenshot().await.expect("screenshot");
        std::fs::write(&path, png).expect("write screenshot");
        // The page's own health with each step: frame cost, heartbeat gaps, errors.
        let health = self
            .js("const d = document.body.dataset; return `frame ${d.frameCostMs} ms, heartbeat gap max ${d.hbMaxGapMs} ms, timer lag max ${d.lagMaxMs} ms, stalls ${JSON.stringify((window.hmiStalls || []).slice(-6))}, warm-up ${d.warmUpMs} ms, rtt max ${d.hbMaxRttMs} ms, errors ${(window.hmiErrors || []).length}`;")
            .await;
        eprintln!(
            "screenshot at {:.1} s: {} ({})",
            self.opened.elapsed().as_secs_f64(),
            path.display(),
            health.as_str().unwrap_or_default()
        );
        path
    }

    /// Runs `script` (a function body; `arguments` as usual) and returns its value.
    pub async fn js(&self, script: &str) -> serde_json::Value {
        self.client
            .execute(script, vec![])
            .await
            .unwrap_or_else(|e| panic!("script failed: {e}\n{script}"))
    }

    /// Waits until the JavaScript expression `condition` is truthy; panics after `timeout` with
    /// `what` and the page's notice and status bar, so a failure says what the page showed.
    pub async fn wait_for(&self, what: &str, condition: &str, timeout: Duration) {
        let script = format!("return !!({condition});");
        let deadline = Instant::now() + timeout;
        loop {
            if self.js(&script).await == serde_json::Value::Bool(true) {
                return;
            }
            if Instant::now() > deadline {
                let page = self.js("return document.getElementById('statusbar').innerText + ' | notice: ' + document.getElementById('notice').innerText + ' | next: ' + [...document.querySelectorAll('.next')].map(e => e.innerText).join(' / ') + ' | events: ' + [...document.querySelectorAll('#events-list li')].slice(0, 8).map(e => e.innerText).join(' / ') + ' | body: ' + JSON.stringify(document.body.dataset) + ' | errors: ' + JSON.stringify(window.hmiErrors || []);").await;
                if let Ok(png) = self.client.screenshot().await {
                    let path = self.shots.join("FAILED.png");
                    let _ = std::fs::write(&path, png);
                    eprintln!("screenshot of the failure: {}", path.display());
                }
                panic!(
                    "timed out after {timeout:?} waiting for {what} ({condition}); page: {page}"
                );
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }

    /// The visible text of the first element matching `css`.
    pub async fn text(&self, css: &str) -> String {
        let el = self.element(css).await;
        el.text().await.unwrap_or_default()
    }

    /// The first element matching `css`; panics naming it when there is none.
    async fn element(&self, css: &str) -> fantoccini::elements::Element {
        self.client
            .find(Locator::Css(css))
            .await
            .unwrap_or_else(|e| panic!("no {css}: {e}"))
    }

    /// Clicks the first element matching `css` (a real pointer click).
    pub async fn click(&self, css: &str) {
        let el = self.element(css).await;
        el.click()
            .await
            .unwrap_or_else(|e| panic!("click {css}: {e}"));
    }

    /// Types `text` into the input matching `css` (after clearing it).
    pub async fn type_into(&self, css: &str, text: &str) {
        let el = self.element(css).await;
        el.clear()
            .await
            .unwrap_or_else(|e| panic!("clear {css}: {e}"));
        el.send_keys(text)
            .await
            .unwrap_or_else(|e| panic!("type into {css}: {e}"));
    }

    /// Presses `keys` on the element `css` (focused by WebDriver first), e.g. a range input's
    /// Home, End and arrow keys from [`fantoccini::key::Key`].
    pub async fn press_keys(&self, css: &str, keys: &[fantoccini::key::Key]) {
        let el = self.element(css).await;
        let text: String = keys.iter().map(|&k| char::from(k)).collect();
        el.send_keys(&text)
            .await
            .unwrap_or_else(|e| panic!("keys on {css}: {e}"));
    }

    /// Moves the range input `css` to `value` with the keyboard, as a person does: Home (its
    /// minimum), then the right arrow one step at a time. Answers the value the input shows.
    pub async fn slide_to(&self, css: &str, value: f64) -> f64 {
        use fantoccini::key::Key;
        let range = self
            .js(&format!(
                "const e = document.querySelector('{css}'); return [Number(e.min), Number(e.max), Number(e.step || 1)];"
            ))
            .await;
        let n = |i: usize| range[i].as_f64().unwrap_or(f64::NAN);
        let (min, max, step) = (n(0), n(1), n(2));
        let steps = ((value.clamp(min, max) - min) / step).round() as usize;
        let mut keys = vec![Key::Home];
        keys.extend(std::iter::repeat_n(Key::Right, steps));
        self.press_keys(css, &keys).await;
        self.js(&format!(
            "return Number(document.querySelector('{css}').value);"
        ))
        .await
        .as_f64()
        .unwrap_or(f64::NAN)
    }

    /// Chooses the option `index` (0 = the first) of the `<select>` `css` by clicking it.
    pub async fn choose_option(&self, css: &str, index: usize) {
        let el = self.element(css).await;
        el.click()
            .await
            .unwrap_or_else(|e| panic!("open {css}: {e}"));
        el.select_by_index(index)
            .await
            .unwrap_or_else(|e| panic!("choose option {index} of {css}: {e}"));
    }

    /// Presses the left button on the element `css` (at `dx`, `dy` from its centre) and keeps
    /// it pressed until [`Browser::pointer_up`].
    pub async fn pointer_down(&self, css: &str, dx: f64, dy: f64) {
        let element = self.element(css).await;
        let actions = MouseActions::new("mouse".into())
            .then(PointerAction::MoveToElement {
                element,
                duration: None,
                x: dx,
                y: dy,
            })
            .then(PointerAction::Down {
                button: MOUSE_BUTTON_LEFT,
            });
        self.client
            .perform_actions(actions)
            .await
            .unwrap_or_else(|e| panic!("press {css}: {e}"));
    }

    /// Moves the pressed pointer by (`dx`, `dy`) pixels over `duration`.
    pub async fn pointer_move_by(&self, dx: f64, dy: f64, duration: Duration) {
        let actions = MouseActions::new("mouse".into()).then(PointerAction::MoveBy {
            duration: Some(duration),
            x: dx,
            y: dy,
        });
        self.client
            .perform_actions(actions)
            .await
            .unwrap_or_else(|e| panic!("move: {e}"));
    }

    /// Releases the left button.
    pub async fn pointer_up(&self) {
        let actions = MouseActions::new("mouse".into()).then(PointerAction::Up {
            button: MOUSE_BUTTON_LEFT,
        });
        self.client
            .perform_actions(actions)
            .await
            .unwrap_or_else(|e| panic!("release: {e}"));
    }

    /// Ends the session.
    pub async fn close(self) {
        let _ = self.client.clone().close().await;
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // The whole group: chromedriver and every Chromium process it started.
        let _ = Command::new("kill")
            .args(["-KILL", "--", &format!("-{}", self.driver.id())])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
        let _ = self.driver.kill();
        let _ = self.driver.wait();
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}
