//! Teleoperation through the live view (the server's side): the server
//! advertises `clientPublish` with the JSON encoding, takes a client's `geometry_msgs/Twist` on
//! `/cmd_vel` as the latest velocity command (clamped to its limits; non-finite or malformed
//! messages refused, the command unchanged), and warns (rate limited) about everything else.
//! Hostile clients — malformed requests, oversized frames, unknown opcodes and channel ids,
//! floods of commands, many clients, clients that stop reading — neither stall nor crash the
//! run, and a good viewer keeps its rate.
#![forbid(unsafe_code)]

mod common;

use std::net::{SocketAddr, TcpStream};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use sim::log::live::LiveView;
use sim::log::teleop::{TeleopCommand, TeleopHandle, WARNING_PERIOD};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

type Ws = WebSocket<TcpStream>;

/// A Foxglove WebSocket client of `addr`, after the handshake (nothing read yet).
fn open(addr: SocketAddr) -> Ws {
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    tungstenite::client(request, stream).unwrap().0
}

fn send_json(ws: &mut Ws, value: Value) {
    ws.send(Message::Text(value.to_string().into())).unwrap();
}

/// Client message data: opcode 1, channel id (u32 LE), the payload.
fn client_data(channel: u32, payload: &[u8]) -> Message {
    let mut frame = vec![1];
    frame.extend_from_slice(&channel.to_le_bytes());
    frame.extend_from_slice(payload);
    Message::Binary(frame.into())
}

fn twist(vx: f64, vy: f64, wz: f64) -> Vec<u8> {
    json!({ "linear": { "x": vx, "y": vy, "z": 0.0 }, "angular": { "x": 0.0, "y": 0.0, "z": wz } })
        .to_string()
        .into_bytes()
}

fn advertise_twist(ws: &mut Ws, channel: u32) {
    send_json(
        ws,
        json!({ "op": "advertise", "channels": [{
            "id": channel, "topic": "/cmd_vel", "encoding": "json",
            "schemaName": "geometry_msgs/Twist",
        }]}),
    );
}

/// Polls `handle` until a command with number `seq` or later arrives (at most 5 s).
fn command_after(handle: &TeleopHandle, seq: u64) -> TeleopCommand {
    let start = Instant::now();
    loop {
        if let Some(c) = handle.latest_command().filter(|c| c.seq >= seq) {
            return c;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "no command {seq}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Reads until a `status` message arrives (at most 5 s); returns its text.
fn next_status(ws: &mut Ws) -> String {
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    loop {
        if let Message::Text(text) = ws.read().expect("a status message") {
            let msg: Value = serde_json::from_str(&text).unwrap();
            if msg["op"] == "status" {
                assert_eq!(msg["level"], 1, "a warning");
                return msg["message"].as_str().unwrap().to_owned();
            }
        }
    }
}

#[test]
fn a_twist_on_cmd_vel_is_the_latest_command_within_its_limits() {
    let live = LiveView::start("127.0.0.1:0".parse().unwrap(), 1.0).unwrap();
    let handle = live.teleop();
    assert_eq!(handle.latest_command(), None);
    let mut ws = open(live.addr());
    let Message::Text(text) = ws.read().unwrap() else {
        panic!("serverInfo first")
    };
    let info: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["capabilities"], json!(["clientPublish", "time"]));
    assert_eq!(info["supportedEncodings"], json!(["json"]));

    advertise_twist(&mut ws, 7);
    let sent = Instant::now();
    ws.send(client_data(7, &twist(0.2, -0.05, 0.1))).unwrap();
    let c = command_after(&handle, 0);
    assert_eq!((c.vx, c.vy, c.yaw_rate, c.seq), (0.2, -0.05, 0.1, 0));
    assert!(c.received >= sent && c.received.elapsed() < Duration::from_secs(5));

    // Out of range: clamped, with a warning.
    ws.send(client_data(7, &twist(2.0, 0.5, -1.0))).unwrap();
    let c = command_after(&handle, 1);
    assert_eq!((c.vx, c.vy, c.yaw_rate), (0.375, 0.1, -0.35));
    let warning = next_status(&mut ws);
    assert!(
        warning.contains("linear.x 2 clamped to 0.375")
            && warning.contains("linear.y 0.5 clamped to 0.1")
            && warning.contains("angular.z -1 clamped to -0.35"),
        "{warning}"
    );

    // Not finite, not a Twist, too large: refused, the command stays; one warning, then the
    // others of the period are counted.
    let nan = br#"{"linear":{"x":NaN,"y":0,"z":0},"angular":{"x":0,"y":0,"z":0}}"#;
    let huge = br#"{"linear":{"x":1e999,"y":0,"z":0},"angular":{"x":0,"y":0,"z":0}}"#;
    let large = [b' '; 5000];
    for bad in [&nan[..], &huge[..], b"{", b"[]", &large[..]] {
        ws.send(client_data(7, bad)).unwrap();
    }
    let warning = next_status(&mut ws);
    assert!(
        warning.contains("message refused, the command is unchanged"),
        "{warning}"
    );
    ws.send(client_data(7, &twist(-0.05, 0.0, 0.2))).unwrap();
    let c = command_after(&handle, 2);
    assert_eq!(
        (c.vx, c.yaw_rate, c.seq),
        (-0.05, 0.2, 2),
        "the refused ones are no commands"
    );

    // Anything else is ignored, with a warning: another topic, an unknown channel id or
    // opcode, a request that is not JSON or has an unknown op.
    send_json(
        &mut ws,
        json!({ "op": "advertise", "channels": [{
            "id": 8, "topic": "/other", "encoding": "json", "schemaName": "geometry_msgs/Twist",
        }]}),
    );
    ws.send(client_data(8, &twist(0.3, 0.0, 0.0))).unwrap();
    assert!(next_status(&mut ws).contains("client channel 8 was ignored"));
    std::thread::sleep(WARNING_PERIOD);
    ws.send(client_data(99, &twist(0.3, 0.0, 0.0))).unwrap();
    assert!(next_status(&mut ws).contains("client channel 99, which was not advertised"));
    std::thread::sleep(WARNING_PERIOD);
    ws.send(Message::Binary(vec![0x05, 1, 2].into())).unwrap();
    assert!(next_status(&mut ws).contains("opcode 0x05"));
    std::thread::sleep(WARNING_PERIOD);
    send_json(
        &mut ws,
        json!({ "op": "getParameters", "parameterNames": [] }),
    );
    ws.send(Message::Text("not json".into())).unwrap();
    assert!(next_status(&mut ws).contains("\"getParameters\""));
    // An unadvertised channel is no longer taken.
    send_json(&mut ws, json!({ "op": "unadvertise", "channelIds": [7] }));
    ws.send(client_data(7, &twist(0.3, 0.0, 0.0))).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(handle.latest_command().unwrap().seq, 2);
    drop(ws);
    drop(live);
}

fn sim(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = common::sim(args);
    cmd.current_dir(dir);
    cmd
}

/// The channel id of each topic, read from the server's advertisements.
fn channel_ids(ws: &mut Ws) -> std::collections::BTreeMap<String, u64> {
    let mut ids = std::collections::BTreeMap::new();
    while ids.len() < 7 {
        let Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let msg: Value = serde_json::from_str(&text).unwrap();
        if msg["op"] == "advertise" {
            for c in msg["channels"].as_array().unwrap() {
                ids.insert(
                    c["topic"].as_str().unwrap().to_owned(),
                    c["id"].as_u64().unwrap(),
                );
            }
        }
    }
    ids
}

/// Runs `body` on a thread until `stop`, counting what it sent in `sent`.
fn hostile(
    stop: &Arc<AtomicBool>,
    sent: &Arc<AtomicUsize>,
    body: impl Fn(&AtomicBool, &AtomicUsize) + Send + 'static,
) -> std::thread::JoinHandle<()> {
    let (stop, sent) = (Arc::clone(stop), Arc::clone(sent));
    std::thread::spawn(move || body(&stop, &sent))
}

/// While a walk runs at real time, hostile clients: one floods `/cmd_vel` with Twists in and
/// out of range and with refused ones; one sends malformed requests, unknown opcodes and
/// channel ids, advertisements of 800 channels, and frames past the size limit (its
/// connection is closed, it connects again); 20 clients subscribe to everything and never
/// read. The good viewer's `/state` messages keep their rate with no gap of 50 ms, the walk
/// walks, and the log's `/events` holds the teleoperation warnings, rate limited.
#[test]
fn hostile_clients_neither_stall_nor_crash_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = sim(
        dir.path(),
        &[
            "--live",
            "127.0.0.1:0",
            "--rate",
            "1",
            "--steps",
            "6",
            "--mcap",
            "live.mcap",
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let addr = common::live_addr(&mut child);
    let mut good = open(addr);
    let ids = channel_ids(&mut good);
    let all: Vec<Value> = ids
        .values()
        .map(|id| json!({ "id": id, "channelId": id }))
        .collect();
    // Clients that subscribe to everything and never read again.
    let sleepers: Vec<Ws> = (0..20)
        .map(|_| {
            let mut ws = open(addr);
            send_json(
                &mut ws,
                json!({ "op": "subscribe", "subscriptions": all.clone() }),
            );
            ws
        })
        .collect();
    send_json(
        &mut good,
        json!({ "op": "subscribe", "subscriptions": [{ "id": 1, "channelId": ids["/state"] }] }),
    );
    // The flood starts 1 s into the walk (after the settling and the controller's start).
    loop {
        if let Message::Binary(data) = good.read().unwrap() {
            if data[0] == 1 && u64::from_le_bytes(data[5..13].try_into().unwrap()) >= 1_000_000_000
            {
                break;
            }
        }
    }
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicUsize::new(0));
    let flood = hostile(&stop, &sent, move |stop, sent| {
        let mut ws = open(addr);
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(1)))
            .unwrap();
        advertise_twist(&mut ws, 1);
        let nan = br#"{"linear":{"x":NaN,"y":0,"z":0},"angular":{"x":0,"y":0,"z":0}}"#.to_vec();
        let messages = [twist(0.1, 0.0, 0.0), twist(5.0, -5.0, 5.0), nan];
        let mut i = 0;
        while !stop.load(Ordering::Relaxed) {
            for _ in 0..100 {
                ws.send(client_data(1, &messages[i % 3])).unwrap();
                i += 1;
            }
            sent.fetch_add(100, Ordering::Relaxed);
            // Take what the server sends (status messages), so that it can go on.
            while ws.read().is_ok() {}
        }
    });
    let garbage = hostile(&stop, &sent, move |stop, sent| {
        let channels: Vec<Value> = (0..800)
            .map(|i| json!({ "id": i, "topic": "/cmd_vel", "encoding": "json", "schemaName": "x" }))
            .collect();
        let many = json!({ "op": "advertise", "channels": channels }).to_string();
        let large = vec![1u8; 100 << 10];
        while !stop.load(Ordering::Relaxed) {
            let mut ws = open(addr);
            ws.get_ref()
                .set_read_timeout(Some(Duration::from_millis(1)))
                .unwrap();
            for _ in 0..20 {
                let requests = [
                    Message::Text("{\"op\": ".into()),
                    Message::Text("{\"op\": \"subscribe\", \"subscriptions\": 5}".into()),
                    Message::Text(
                        json!({ "op": "advertise", "channels": [{ "id": -1 }, { "id": "x" }, 7] })
                            .to_string()
                            .into(),
                    ),
                    Message::Binary(vec![9, 9, 9, 9, 9, 9].into()),
                    Message::Binary(vec![].into()),
                    client_data(12345, b"{}"),
                    client_data(u32::MAX, &twist(0.1, 0.0, 0.0)),
                    Message::Text(many.clone().into()),
                ];
                for request in requests {
                    if ws.send(request).is_err() {
                        break;
                    }
                    sent.fetch_add(1, Ordering::Relaxed);
                }
                while ws.read().is_ok() {}
            }
            // Past the size limit: the server closes this connection.
            if ws.send(Message::Binary(large.clone().into())).is_ok() {
                sent.fetch_add(1, Ordering::Relaxed);
            }
            while ws.read().is_ok() {}
        }
    });

    // Two seconds of hostility; the gaps between the good viewer's messages meanwhile.
    let start = Instant::now();
    let mut last = Instant::now();
    let mut worst = Duration::ZERO;
    let mut count = 0;
    while start.elapsed() < Duration::from_secs(2) {
        let Message::Binary(data) = good.read().unwrap() else {
            continue;
        };
        if data[0] == 1 {
            let now = Instant::now();
            worst = worst.max(now - last);
            last = now;
            count += 1;
        }
    }
    stop.store(true, Ordering::Relaxed);
    let requests = sent.load(Ordering::Relaxed);
    println!("{count} /state messages, largest gap {worst:?}, {requests} hostile messages");
    assert!(requests >= 1000, "the hostile clients sent only {requests}");
    assert!(count > 300, "{count} /state messages in 2 s at rate 1");
    assert!(
        count < 500,
        "{count} /state messages in 2 s at rate 1: the run fell behind"
    );
    assert!(
        worst < Duration::from_millis(50),
        "the good viewer waited {worst:?}"
    );
    flood.join().unwrap();
    garbage.join().unwrap();
    drop(good);
    drop(sleepers);
    assert_eq!(child.wait().unwrap().code(), Some(0), "the walk walked");

    // The warnings are in the log, at most one per kind and second (and the notes of those
    // not kept).
    let bytes = std::fs::read(dir.path().join("live.mcap")).unwrap();
    let mut warnings = Vec::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        if msg.channel.topic == "/events" {
            let log: Value = serde_json::from_slice(&msg.data).unwrap();
            let text = log["message"].as_str().unwrap().to_owned();
            if text.starts_with("teleop: ") {
                assert_eq!(log["level"], 3, "WARNING: {text}");
                warnings.push((msg.log_time, text));
            }
        }
    }
    let has = |needle: &str| warnings.iter().any(|(_, w)| w.contains(needle));
    assert!(has("clamped to 0.375"), "{warnings:?}");
    assert!(has("message refused"), "{warnings:?}");
    assert!(has("ignored"), "{warnings:?}");
    assert!(has("more like it"), "{warnings:?}");
    let span = warnings.last().unwrap().0 - warnings[0].0;
    let bound = 3 * (span / 1_000_000_000 + 2);
    assert!(
        warnings.len() as u64 <= bound,
        "{} warnings in {span} ns",
        warnings.len()
    );
}
