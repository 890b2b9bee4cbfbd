//! A small W3C WebDriver client (blocking, over reqwest) for chromedriver: just what the browser
//! test needs. chromedriver runs on a free port and is killed on drop; so is the session.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine;
use reqwest::blocking::Client;
use serde_json::{Value, json};

const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

fn tool(path: &str) -> &str {
    assert!(
        Path::new(path).exists(),
        "{path} is missing: install the Debian packages `chromium chromium-driver` (scripts/test.sh does it)"
    );
    path
}

/// chromedriver on a free loopback port.
#[derive(Debug)]
pub struct ChromeDriver {
    child: Child,
    url: String,
    http: Client,
    profile: tempfile::TempDir,
}

impl Drop for ChromeDriver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl ChromeDriver {
    /// Starts chromedriver and waits until it is ready.
    pub fn start() -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let child = Command::new(tool("/usr/bin/chromedriver"))
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let http = Client::builder().timeout(Duration::from_secs(120)).build().unwrap();
        let url = format!("http://127.0.0.1:{port}");
        let d = ChromeDriver { child, url, http, profile: tempfile::tempdir().unwrap() };
        let t = Instant::now();
        loop {
            let ready = d.http.get(format!("{}/status", d.url)).send().ok().and_then(|r| r.json::<Value>().ok());
            if ready.is_some_and(|v| v["value"]["ready"] == true) {
                return d;
            }
            assert!(t.elapsed() < Duration::from_secs(20), "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A headless Chromium session with a `w` x `h` window and the browser log on.
    pub fn session(&self, w: u32, h: u32) -> Session {
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--hide-scrollbars",
            &format!("--window-size={w},{h}"),
            &format!("--user-data-dir={}", self.profile.path().display()),
        ];
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": tool("/usr/bin/chromium"), "args": args},
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let r: Value = self.http.post(format!("{}/session", self.url)).json(&caps).send().unwrap().json().unwrap();
        let id = r["value"]["sessionId"].as_str().unwrap_or_else(|| panic!("no session: {r}")).to_owned();
        let s = Session { http: self.http.clone(), url: format!("{}/session/{id}", self.url) };
        // The window size in --window-size is the outer size; make the viewport exactly w x h.
        s.set_window(w, h);
        s
    }
}

/// One browser session; closed on drop.
#[derive(Debug)]
pub struct Session {
    http: Client,
    url: String,
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = self.http.delete(&self.url).send();
    }
}

impl Session {
    fn cmd(&self, method: reqwest::Method, path: &str, body: Option<Value>) -> Result<Value, Value> {
        let mut req = self.http.request(method, format!("{}{path}", self.url));
        if let Some(b) = body {
            req = req.json(&b);
        }
        let r = req.send().map_err(|e| json!({"error": e.to_string()}))?;
        let ok = r.status().is_success();
        let v: Value = r.json().map_err(|e| json!({"error": e.to_string()}))?;
        if ok { Ok(v["value"].clone()) } else { Err(v["value"].clone()) }
    }

    fn post(&self, path: &str, body: Value) -> Value {
        self.cmd(reqwest::Method::POST, path, Some(body)).unwrap_or_else(|e| panic!("POST {path}: {e}"))
    }

    fn get(&self, path: &str) -> Value {
        self.cmd(reqwest::Method::GET, path, None).unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    /// Opens a URL.
    pub fn goto(&self, url: &str) {
        self.post("/url", json!({ "url": url }));
    }

    /// Sets the viewport to `w` x `h` CSS pixels.
    pub fn set_window(&self, w: u32, h: u32) {
        self.post("/window/rect", json!({"width": w, "height": h}));
        let inner = self.exec("return [window.innerWidth, window.innerHeight]", json!([]));
        let (iw, ih) = (inner[0].as_i64().unwrap(), inner[1].as_i64().unwrap());
        let (dw, dh) = (w as i64 - iw, h as i64 - ih);
        if dw != 0 || dh != 0 {
            self.post("/window/rect", json!({"width": w as i64 + dw, "height": h as i64 + dh}));
        }
    }

    /// The first element matching `css`, if any.
    pub fn try_find(&self, css: &str) -> Option<String> {
        self.cmd(reqwest::Method::POST, "/element", Some(json!({"using": "css selector", "value": css})))
            .ok()
            .and_then(|v| v[ELEMENT].as_str().map(str::to_owned))
    }

    /// The first element matching `css`; panics if there is none.
    pub fn find(&self, css: &str) -> String {
        self.try_find(css).unwrap_or_else(|| panic!("no element `{css}`"))
    }

    /// Every element matching `css`.
    pub fn find_all(&self, css: &str) -> Vec<String> {
        let v = self.post("/elements", json!({"using": "css selector", "value": css}));
        v.as_array().unwrap().iter().map(|e| e[ELEMENT].as_str().unwrap().to_owned()).collect()
    }

    /// Clicks an element.
    pub fn click(&self, el: &str) {
        self.post(&format!("/element/{el}/click"), json!({}));
    }

    /// Clears an input.
    pub fn clear(&self, el: &str) {
        self.post(&format!("/element/{el}/clear"), json!({}));
    }

    /// Types into an element.
    pub fn send_keys(&self, el: &str, text: &str) {
        self.post(&format!("/element/{el}/value"), json!({ "text": text }));
    }

    /// An element's rendered text.
    pub fn text(&self, el: &str) -> String {
        self.get(&format!("/element/{el}/text")).as_str().unwrap_or_default().to_owned()
    }

    /// Runs a script (`return ...` gives the value).
    pub fn exec(&self, script: &str, args: Value) -> Value {
        self.post("/execute/sync", json!({ "script": script, "args": args }))
    }

    /// Saves a PNG screenshot of the viewport.
    pub fn screenshot(&self, path: &Path) {
        let b64 = self.get("/screenshot");
        let png = base64::engine::general_purpose::STANDARD.decode(b64.as_str().unwrap()).unwrap();
        std::fs::write(path, png).unwrap();
    }

    /// Prints the current page to an A4 PDF (WebDriver's Print Page: Chromium's own print
    /// engine, backgrounds on) and saves it.
    pub fn print_pdf(&self, path: &Path) {
        let b64 = self.post("/print", json!({"page": {"width": 21.0, "height": 29.7}, "background": true, "shrinkToFit": true}));
        let pdf = base64::engine::general_purpose::STANDARD.decode(b64.as_str().unwrap()).unwrap();
        std::fs::write(path, pdf).unwrap();
    }

    /// The browser's console log since the last call (chromedriver's log endpoint).
    pub fn browser_log(&self) -> Vec<Value> {
        let v = self
            .cmd(reqwest::Method::POST, "/se/log", Some(json!({"type": "browser"})))
            .or_else(|_| self.cmd(reqwest::Method::POST, "/log", Some(json!({"type": "browser"}))));
        v.unwrap_or_else(|e| panic!("cannot read the browser log: {e}")).as_array().cloned().unwrap_or_default()
    }

    /// Polls `f` every 100 ms until it gives a value; panics after `timeout_s`.
    pub fn wait<T>(&self, what: &str, timeout_s: u64, mut f: impl FnMut() -> Option<T>) -> T {
        let t = Instant::now();
        loop {
            if let Some(v) = f() {
                return v;
            }
            if t.elapsed() > Duration::from_secs(timeout_s) {
                // Say what the page shows and what the browser logged: that is what explains it.
                let page = self.exec("const m = document.querySelector('main'); return m ? m.innerText.slice(0, 2000) : null", json!([]));
                panic!("timed out after {timeout_s} s waiting for {what}; the page shows: {page}; browser log: {:#?}", self.browser_log());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}
