//! `ehas-hil scope` against a real plant process: a headless Chromium loads the page (driven
//! over the DevTools protocol) and the test reads the DOM: the traces advance, the counters
//! are the status service's, a fault applied from the page shows in the plant's next status,
//! and the page survives the plant being killed and started again. `/metrics` is parsed by
//! Prometheus' own Python parser (`prometheus_client`, in a virtualenv under target/ from
//! tools/requirements-scope.txt) and its values are the status service's.
//!
//! Chromium is Debian's `chromium` package (`.ci/run` installs it when missing).

mod common;

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use common::{Proc, TestRig};
use ehas_hil::ipc::iox::StatusWatcher;
use ehas_hil::wire::Status;
use serde_json::{json, Value};

const T: Duration = Duration::from_secs(60);

/// Polls `f` until it gives a value, at most `timeout`; panics naming `what`.
fn wait_until<R>(timeout: Duration, what: &str, mut f: impl FnMut() -> Option<R>) -> R {
    let start = Instant::now();
    loop {
        if let Some(r) = f() {
            return r;
        }
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The tests of this file run one at a time (two plants and two browsers at once on a
/// 2-core machine make the plants miss ticks; nothing here depends on it, but it is slow).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts the scope on a free loopback port; its address once it printed it.
fn spawn_scope(rig: &TestRig) -> (Proc, String) {
    let p = rig.spawn_plant_cmd("scope", "scope", &["--listen", "127.0.0.1:0"]);
    let addr = wait_until(T, "the scope's address", || {
        let out = p.stdout_text();
        let rest = out.split("scope: http://").nth(1)?;
        Some(rest.split('/').next()?.to_string())
    });
    (p, addr)
}

/// A plain HTTP/1.1 GET; the body (read to its Content-Length: Chromium's DevTools server
/// keeps the connection open).
fn http_get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).expect("connect");
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .expect("request");
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    let (head_len, body_len) = loop {
        let n = s.read(&mut chunk).expect("response");
        assert!(n > 0, "connection closed before the headers");
        buf.extend_from_slice(&chunk[..n]);
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&buf[..i]).to_string();
            assert!(head.starts_with("HTTP/1.1 200"), "{head}");
            let len = head
                .lines()
                .find_map(|l| {
                    let (k, v) = l.split_once(':')?;
                    k.eq_ignore_ascii_case("content-length")
                        .then(|| v.trim().parse::<usize>().ok())?
                })
                .expect("a Content-Length");
            break (i + 4, len);
        }
    };
    while buf.len() < head_len + body_len {
        let n = s.read(&mut chunk).expect("body");
        assert!(n > 0, "connection closed inside the body");
        buf.extend_from_slice(&chunk[..n]);
    }
    String::from_utf8(buf[head_len..head_len + body_len].to_vec()).expect("utf-8 body")
}

/// Status samples seen by the test, by tick count.
struct Statuses {
    watch: StatusWatcher,
    seen: HashMap<u64, Status>,
}

impl Statuses {
    fn new(rig: &TestRig) -> Statuses {
        let watch = StatusWatcher::connect(&rig.config(&[]), "scope-test-status", T)
            .expect("status service");
        Statuses {
            watch,
            seen: HashMap::new(),
        }
    }

    fn poll(&mut self) {
        while let Ok(Some(s)) = self.watch.newest() {
            self.seen.insert(s.ticks, s);
        }
    }
}

/// Headless Chromium with one page, driven over the DevTools protocol.
struct Browser {
    child: Child,
    ws: tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>,
    next_id: u64,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Browser {
    fn open(url: &str, dir: &Path) -> Browser {
        let err = dir.join("chromium.stderr");
        let child = Command::new("chromium")
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--remote-debugging-port=0",
                "--window-size=1400,1100",
            ])
            .arg(format!("--user-data-dir={}", dir.join("profile").display()))
            .arg(url)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&err).expect("stderr file"))
            .spawn()
            .expect("chromium (Debian package `chromium`; .ci/run installs it)");
        let port = wait_until(T, "chromium's DevTools port", || {
            let text = std::fs::read_to_string(&err).ok()?;
            let rest = text.split("DevTools listening on ws://127.0.0.1:").nth(1)?;
            Some(rest.split('/').next()?.to_string())
        });
        let list: Value =
            serde_json::from_str(&http_get(&format!("127.0.0.1:{port}"), "/json/list"))
                .expect("json list");
        let ws_url = list
            .as_array()
            .and_then(|a| {
                a.iter().find(|t| {
                    t["type"] == "page" && t["url"].as_str().is_some_and(|u| u.starts_with(url))
                })
            })
            .and_then(|t| t["webSocketDebuggerUrl"].as_str())
            .expect("a page target")
            .to_string();
        let (ws, _) = tungstenite::connect(ws_url.as_str()).expect("devtools websocket");
        let mut b = Browser {
            child,
            ws,
            next_id: 1,
        };
        wait_until(T, "the page loaded", || {
            let v = b.eval("document.readyState === 'complete' && !!window.scopeState");
            (v == Value::Bool(true)).then_some(())
        });
        b
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let msg = json!({"id": id, "method": method, "params": params}).to_string();
        self.ws
            .send(tungstenite::Message::text(msg))
            .expect("devtools send");
        loop {
            let m = self.ws.read().expect("devtools read");
            let Ok(text) = m.to_text() else { continue };
            let v: Value = serde_json::from_str(text).expect("devtools json");
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
        }
    }

    /// Evaluates `expr` in the page; its value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    fn screenshot(&mut self, path: &Path) {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        let png = base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().expect("png data"))
            .expect("base64");
        std::fs::write(path, png).expect("write screenshot");
    }
}

/// The page's link badge: (connected, text).
fn link(b: &mut Browser) -> (bool, String) {
    let v = b.eval(
        "({up: document.getElementById('link').className === 'up', \
           text: document.getElementById('link').textContent})",
    );
    (
        v["up"].as_bool().unwrap_or(false),
        v["text"].as_str().unwrap_or("").to_string(),
    )
}

/// The trace of the first actuator as the page holds it: (last tick, points, positions).
fn trace(b: &mut Browser) -> (u64, u64, Vec<f64>) {
    let v = b.eval(
        "(() => { const a = scopeState.actuators[0]; \
           return {tick: Number(document.getElementById('last-tick').textContent) || 0, \
                   points: a ? a.data.t.length : 0, pos: a ? a.data.pos : []}; })()",
    );
    let pos = v["pos"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default();
    (
        v["tick"].as_u64().unwrap_or(0),
        v["points"].as_u64().unwrap_or(0),
        pos,
    )
}

const COUNTERS: [&str; 10] = [
    "ticks",
    "commands_received",
    "commands_rejected",
    "misses_late_wakeup",
    "misses_compute_overrun",
    "misses_late_response",
    "watchdog_trips",
    "records_dropped",
    "fault_changes_applied",
    "fault_changes_rejected",
];

fn counter(s: &Status, name: &str) -> u64 {
    match name {
        "ticks" => s.ticks,
        "commands_received" => s.commands_received,
        "commands_rejected" => s.commands_rejected,
        "misses_late_wakeup" => s.misses_late_wakeup,
        "misses_compute_overrun" => s.misses_compute_overrun,
        "misses_late_response" => s.misses_late_response,
        "watchdog_trips" => s.watchdog_trips,
        "records_dropped" => s.records_dropped,
        "fault_changes_applied" => s.fault_changes_applied,
        "fault_changes_rejected" => s.fault_changes_rejected,
        other => panic!("no counter {other}"),
    }
}

/// The status table and latency cells from the DOM, compared with the status sample of the
/// same tick count as the test saw it on the status service.
fn counters_match_status(b: &mut Browser, st: &mut Statuses) {
    let expr = "(() => { const o = {}; \
        for (const td of document.querySelectorAll('[id^=\"st-\"],[id^=\"lat-\"]')) \
          o[td.id] = Number(td.textContent); return o; })()";
    let (dom, s) = wait_until(T, "a status on the page that the test saw too", || {
        st.poll();
        let dom = b.eval(expr);
        let ticks = dom["st-ticks"].as_u64()?;
        st.seen.get(&ticks).map(|s| (dom.clone(), *s))
    });
    assert!(s.ticks > 0);
    for name in COUNTERS {
        assert_eq!(
            dom[format!("st-{name}")].as_u64(),
            Some(counter(&s, name)),
            "{name}: page {dom} status {s:?}"
        );
    }
    for (key, ns) in [
        ("lat-wakeup-p99", s.wakeup_p99_ns),
        ("lat-wakeup-max", s.wakeup_max_ns),
        ("lat-compute-p99", s.compute_p99_ns),
        ("lat-compute-max", s.compute_max_ns),
        ("lat-response-p99", s.response_p99_ns),
        ("lat-response-max", s.response_max_ns),
    ] {
        let us = dom[key].as_f64().expect(key);
        assert!(
            (us - ns as f64 / 1000.0).abs() <= 0.051,
            "{key}: page {us} us, status {ns} ns"
        );
    }
}

/// Applies the page's default schedule (internal leakage) with its own button; the plant's
/// next status counts the change, and the page lists the fault.
fn fault_from_the_page(b: &mut Browser, st: &mut Statuses) {
    b.eval("document.getElementById('fault-apply').click()");
    let msg = wait_until(T, "the page's fault answer", || {
        let v = b.eval("document.getElementById('fault-result').textContent");
        let t = v.as_str()?.to_string();
        (t.contains("from tick") || t.contains("rejected") || t.contains("error")).then_some(t)
    });
    let from: u64 = msg
        .rsplit(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("not applied: {msg}"));
    let next = wait_until(T, "a status after the change", || {
        st.poll();
        st.seen
            .values()
            .filter(|s| s.ticks > from)
            .min_by_key(|s| s.ticks)
            .copied()
    });
    assert_eq!(
        next.fault_changes_applied, 1,
        "the plant's next status after tick {from}: {next:?}"
    );
    wait_until(T, "the fault listed on the page", || {
        let v = b.eval("document.getElementById('faults-0').textContent");
        v.as_str()?.contains("internal_leakage").then_some(())
    });
}

fn screenshot_path() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scope");
    std::fs::create_dir_all(&dir).expect("screenshot dir");
    dir.join("scope-page.png")
}

/// The page, from a scope started before the plant, through the plant's start, a fault from
/// the page, and the plant killed and started again.
#[test]
fn the_page_follows_the_plant_applies_faults_and_survives_a_restart() {
    let _serial = one_at_a_time();
    let rig = TestRig::new("scope-page");
    let (_scope, addr) = spawn_scope(&rig);
    let mut b = Browser::open(&format!("http://{addr}/"), &rig.dir);
    // no plant yet: the page says so
    wait_until(T, "the page saying there is no plant", || {
        let (up, text) = link(&mut b);
        (!up && text.contains("not running")).then_some(())
    });
    let mut plant = rig.spawn_plant("plant", &[], &[]);
    let _ctl = rig.spawn_controller("ctl", &["--repeat"]);
    let mut st = Statuses::new(&rig);
    wait_until(T, "the page connected", || link(&mut b).0.then_some(()));

    // the traces advance, and the position moves. The span is over the whole trace the page
    // keeps (60 s). The first step (to 40 mm) is often over before the page's first point, and
    // each repeat of closed-step then dips by about 3.2 mm, so the test asks for 1 mm: a frozen
    // or constant trace gives 0.
    let (t1, n1, _) = wait_until(T, "a first trace", || {
        let t = trace(&mut b);
        (t.1 > 10).then_some(t)
    });
    let (t2, n2, pos) = wait_until(T, "the trace advancing and moving", || {
        let t = trace(&mut b);
        let span = t.2.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - t.2.iter().cloned().fold(f64::INFINITY, f64::min);
        (t.0 > t1 + 1000 && span > 1.0).then_some(t)
    });
    assert!(n2 > n1, "points {n1} -> {n2}");
    assert!(t2 > t1);
    assert!(pos.iter().all(|p| (0.0..=60.0).contains(p)), "{pos:?}");

    counters_match_status(&mut b, &mut st);
    fault_from_the_page(&mut b, &mut st);
    // let the charts draw the latest batch before the picture
    b.eval("new Promise(r => setTimeout(r, 500))");
    b.screenshot(&screenshot_path());

    // the plant killed: the page says so; a new plant: the page follows it
    plant.signal(libc::SIGKILL);
    assert_eq!(plant.wait(T), None);
    wait_until(T, "the page saying the plant has gone", || {
        let (up, text) = link(&mut b);
        (!up && !text.is_empty()).then_some(())
    });
    let _plant2 = rig.spawn_plant("plant2", &[], &[]);
    wait_until(T, "the page following the new plant", || {
        let v = b.eval("Number(document.getElementById('connections').textContent)");
        let (up, _) = link(&mut b);
        let (tick, _, _) = trace(&mut b);
        (up && v.as_u64() == Some(2) && tick > 0 && tick < t2).then_some(())
    });
}

/// The virtualenv's interpreter, provisioned once per test process (before any plant starts,
/// so a slow `pip install` does not eat into a test's waiting time).
fn python() -> PathBuf {
    static PY: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PY.get_or_init(provision_python).clone()
}

fn provision_python() -> PathBuf {
    common::python_venv(
        "py-prom-venv",
        "tools/requirements-scope.txt",
        "import prometheus_client.parser",
    )
}

/// `/metrics` through prometheus_client's parser: every sample by name and labels, and the
/// type of every family.
fn parse_metrics(text: &str) -> Value {
    const SCRIPT: &str = r#"
import json, sys
from prometheus_client.parser import text_string_to_metric_families
samples, types = {}, {}
for fam in text_string_to_metric_families(sys.stdin.read()):
    types[fam.name] = fam.type
    for s in fam.samples:
        labels = ",".join(f'{k}="{v}"' for k, v in sorted(s.labels.items()))
        samples[s.name + ("{" + labels + "}" if labels else "")] = s.value
print(json.dumps({"samples": samples, "types": types}))
"#;
    let mut child = Command::new(python())
        .args(["-c", SCRIPT])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(text.as_bytes())
        .expect("write");
    let out = child.wait_with_output().expect("parser");
    assert!(
        out.status.success(),
        "the parser refused /metrics: {}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("parser json")
}

#[test]
fn metrics_parse_as_prometheus_text_and_equal_the_status_service() {
    let _serial = one_at_a_time();
    python();
    let rig = TestRig::new("scope-metrics");
    let mut plant = rig.spawn_plant("plant", &[], &[]);
    let _ctl = rig.spawn_controller("ctl", &["--repeat"]);
    let (_scope, addr) = spawn_scope(&rig);
    let mut st = Statuses::new(&rig);
    // the plant's first status: its set-up, fault control included, is done
    wait_until(T, "the plant's first status", || {
        st.poll();
        (!st.seen.is_empty()).then_some(())
    });
    let leak = ehas_hil::wire::FaultControl::new(
        ehas_hil::wire::FAULT_OP_REPLACE,
        "[[fault]]\nkind = \"internal_leakage\"\nat_s = 0.0\nduration_s = 3600.0\nmagnitude = 5.0e-12\n",
    )
    .expect("fits");
    let ack =
        ehas_hil::ipc::iox::send_fault_control(&rig.config(&[]), &leak, T).expect("fault change");
    assert_eq!(ack.result, ehas_hil::wire::FAULT_ACK_APPLIED);
    let (m, s) = wait_until(
        T,
        "metrics of a status the test saw, with the fault",
        || {
            st.poll();
            let m = parse_metrics(&http_get(&addr, "/metrics"));
            let sm = &m["samples"];
            let mask = sm["ehas_hil_fault_mask{actuator=\"gt-fuel\"}"].as_f64()?;
            let ticks = sm["ehas_hil_ticks_total"].as_f64()? as u64;
            let s = *st.seen.get(&ticks)?;
            (mask != 0.0 && s.fault_changes_applied == 1).then_some((m, s))
        },
    );
    let sm = &m["samples"];
    let get = |k: &str| sm[k].as_f64().unwrap_or_else(|| panic!("no {k} in {sm}"));
    for (k, v) in [
        ("ehas_hil_ticks_total", s.ticks),
        ("ehas_hil_commands_applied_total", s.commands_received),
        ("ehas_hil_commands_rejected_total", s.commands_rejected),
        ("ehas_hil_watchdog_trips_total", s.watchdog_trips),
        ("ehas_hil_records_dropped_total", s.records_dropped),
        (
            "ehas_hil_fault_changes_applied_total",
            s.fault_changes_applied,
        ),
        (
            "ehas_hil_deadline_misses_total{cause=\"late_wakeup\"}",
            s.misses_late_wakeup,
        ),
        (
            "ehas_hil_deadline_misses_total{cause=\"compute_overrun\"}",
            s.misses_compute_overrun,
        ),
        (
            "ehas_hil_deadline_misses_total{cause=\"late_response\"}",
            s.misses_late_response,
        ),
    ] {
        assert_eq!(get(k), v as f64, "{k}");
    }
    for (metric, stat, ns) in [
        ("wakeup", "p99", s.wakeup_p99_ns),
        ("wakeup", "max", s.wakeup_max_ns),
        ("compute", "p99", s.compute_p99_ns),
        ("compute", "max", s.compute_max_ns),
        ("response", "p99", s.response_p99_ns),
        ("response", "max", s.response_max_ns),
    ] {
        let k = format!("ehas_hil_latency_seconds{{metric=\"{metric}\",stat=\"{stat}\"}}");
        assert_eq!(get(&k), ns as f64 / 1e9, "{k}");
    }
    assert_eq!(
        get("ehas_hil_fault_mask{actuator=\"gt-fuel\"}"),
        ehas_hil::faults::FAULT_INTERNAL_LEAKAGE as f64
    );
    assert_eq!(get("ehas_hil_plant_up"), 1.0);
    assert_eq!(m["types"]["ehas_hil_ticks"], "counter");
    assert_eq!(m["types"]["ehas_hil_latency_seconds"], "gauge");

    // a stopped plant: down, and its last counters no longer exported as if live
    plant.signal(libc::SIGINT);
    assert_eq!(plant.wait(T), Some(0), "{}", plant.stderr_text());
    wait_until(T, "the metrics saying the plant is down", || {
        let m = parse_metrics(&http_get(&addr, "/metrics"));
        let sm = &m["samples"];
        (sm["ehas_hil_plant_up"].as_f64() == Some(0.0) && sm.get("ehas_hil_ticks_total").is_none())
            .then_some(())
    });
}

#[test]
fn a_non_loopback_address_needs_allow_remote() {
    let rig = TestRig::new("scope-remote");
    let mut p = rig.spawn_plant_cmd("scope", "scope", &["--listen", "0.0.0.0:0"]);
    assert_eq!(p.wait(T), Some(2), "{}", p.stdout_text());
    assert!(
        p.stderr_text().contains("--allow-remote"),
        "{}",
        p.stderr_text()
    );
}
