//! The live view (`sim --live`): a WebSocket client on loopback speaks the Foxglove WebSocket
//! protocol (subprotocol `foxglove.websocket.v1`) to a real walk: it gets the server info and the
//! channels of the MCAP log (same topics, schemas and encodings), subscribes, and receives the
//! messages, which are those of the MCAP file written by the same run, at a pace set by
//! `--rate`. Also: the bounds of `--rate` and an address already in use, and a client flooding
//! the server with requests while a good viewer watches.
#![forbid(unsafe_code)]

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// Speed of the live run in the test (simulated seconds per wall-clock second).
const RATE: f64 = 10.0;

fn sim(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = common::sim(args);
    cmd.current_dir(dir);
    cmd
}

/// Messages by topic in an MCAP file: log time and payload.
fn mcap_messages(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let mut topics: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        topics
            .entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, msg.data.to_vec()));
    }
    topics
}

#[test]
fn a_websocket_client_receives_the_channels_and_messages_of_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = sim(
        dir.path(),
        &[
            "--live",
            "127.0.0.1:0",
            "--rate",
            &RATE.to_string(),
            "--steps",
            "1",
            "--mcap",
            "live.mcap",
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let addr = common::live_addr(&mut child);
    assert!(addr.ip().is_loopback());

    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, response) = tungstenite::client(request, stream).unwrap();
    assert_eq!(
        response.headers()["Sec-WebSocket-Protocol"],
        "foxglove.websocket.v1"
    );

    // serverInfo, then the channels (in one or more advertise messages).
    let mut server_info = None;
    let mut channels: BTreeMap<u64, Value> = BTreeMap::new();
    while channels.len() < 7 {
        let Message::Text(text) = ws.read().unwrap() else {
            continue;
        };
        let msg: Value = serde_json::from_str(&text).unwrap();
        match msg["op"].as_str() {
            Some("serverInfo") => server_info = Some(msg),
            Some("advertise") => {
                for c in msg["channels"].as_array().unwrap() {
                    channels.insert(c["id"].as_u64().unwrap(), c.clone());
                }
            }
            _ => {}
        }
    }
    let server_info = server_info.expect("serverInfo comes first");
    assert!(server_info["name"].as_str().unwrap().starts_with("sim "));
    assert_eq!(
        server_info["capabilities"],
        json!(["clientPublish", "time"])
    );
    assert_eq!(server_info["supportedEncodings"], json!(["json"]));
    let topic_of: BTreeMap<u64, String> = channels
        .iter()
        .map(|(id, c)| (*id, c["topic"].as_str().unwrap().to_owned()))
        .collect();

    // Subscribe to everything; subscription id = channel id.
    let subscriptions: Vec<Value> = channels
        .keys()
        .map(|id| json!({ "id": id, "channelId": id }))
        .collect();
    ws.send(Message::Text(
        json!({ "op": "subscribe", "subscriptions": subscriptions })
            .to_string()
            .into(),
    ))
    .unwrap();
    let subscribed = Instant::now();

    // messageData: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
    // time: opcode 2, time (u64 LE): the viewer's clock.
    let mut received: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut clock: Vec<u64> = Vec::new();
    let mut end_event = None;
    while end_event.is_none() {
        let Message::Binary(data) = ws.read().expect("messages until the end event") else {
            continue;
        };
        if data[0] == 2 {
            clock.push(u64::from_le_bytes(data[1..9].try_into().unwrap()));
            continue;
        }
        assert_eq!(data[0], 1, "messageData opcode");
        let sub = u64::from(u32::from_le_bytes(data[1..5].try_into().unwrap()));
        let time = u64::from_le_bytes(data[5..13].try_into().unwrap());
        let payload = data[13..].to_vec();
        let topic = &topic_of[&sub];
        if topic == "/events" {
            let event: Value = serde_json::from_slice(&payload).unwrap();
            if event["message"].as_str().unwrap().starts_with("end: ") {
                end_event = Some((event, subscribed.elapsed()));
            }
        }
        received
            .entry(topic.clone())
            .or_default()
            .push((time, payload));
    }
    drop(ws);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "the walk walked");

    // The channels are those of the MCAP log: topics, schema names and schemas, encodings.
    let bytes = std::fs::read(dir.path().join("live.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let file_channels: BTreeMap<String, (String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let schema = c.schema.as_ref().unwrap();
            let text = String::from_utf8(schema.data.to_vec()).unwrap();
            (c.topic.clone(), (schema.name.clone(), text))
        })
        .collect();
    let live_channels: BTreeMap<String, (String, String)> = channels
        .values()
        .map(|c| {
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            (
                c["topic"].as_str().unwrap().to_owned(),
                (
                    c["schemaName"].as_str().unwrap().to_owned(),
                    c["schema"].as_str().unwrap().to_owned(),
                ),
            )
        })
        .collect();
    assert_eq!(live_channels, file_channels);

    // Every topic got messages, and every message is the file's message of that time.
    let file = mcap_messages(&bytes);
    assert_eq!(
        received.keys().collect::<BTreeSet<_>>(),
        file.keys().collect::<BTreeSet<_>>()
    );
    for (topic, msgs) in &received {
        let expected: BTreeMap<u64, &Vec<u8>> = file[topic].iter().map(|(t, d)| (*t, d)).collect();
        for (time, payload) in msgs {
            assert!(
                expected.get(time) == Some(&payload),
                "{topic} at {time} ns differs from the file"
            );
        }
    }
    // The data of the whole run reached the client (it subscribed before the walk started):
    // the one-off messages once, every cycle from t = 0, the settings and the outcome.
    for topic in ["/robot_description", "/terrain", "/robot_geometry"] {
        assert_eq!(received[topic].len(), 1, "{topic}");
    }
    for topic in ["/tf", "/markers", "/state"] {
        assert_eq!(received[topic].first().unwrap().0, 0, "{topic} from t = 0");
        assert_eq!(received[topic].len(), file[topic].len(), "{topic}");
    }
    // The server's clock is the simulation time of every cycle.
    let cycles: Vec<u64> = file["/state"].iter().map(|(t, _)| *t).collect();
    assert_eq!(clock, cycles, "one time message per cycle");
    let first_event: Value = serde_json::from_slice(&received["/events"][0].1).unwrap();
    assert!(first_event["message"]
        .as_str()
        .unwrap()
        .starts_with("run: flat terrain"));
    let (end, elapsed) = end_event.unwrap();
    assert!(end["message"].as_str().unwrap().starts_with("end: walked"));
    // Paced at RATE times real time.
    let sim_time = file["/state"].last().unwrap().0 as f64 * 1e-9;
    let expected = Duration::from_secs_f64(sim_time / RATE);
    assert!(
        elapsed >= expected.mul_f64(0.95),
        "{sim_time:.2} s of walk took {elapsed:?} at rate {RATE}"
    );

    // The live view changes nothing in the file: the same walk without it writes the same bytes.
    let out = sim(dir.path(), &["--steps", "1", "--mcap", "plain.mcap"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(std::fs::read(dir.path().join("plain.mcap")).unwrap() == bytes);
}

fn assert_bad_input(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains(needle), "stderr: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
}

#[test]
fn bad_rates_and_busy_addresses_are_refused_before_the_walk() {
    let dir = tempfile::tempdir().unwrap();
    for rate in ["0", "-1", "100.5", "inf", "NaN"] {
        let out = sim(dir.path(), &["--live", "127.0.0.1:0", "--rate", rate])
            .output()
            .unwrap();
        assert_bad_input(&out, "--rate");
    }
    // --rate without --live is a usage error.
    let out = sim(dir.path(), &["--rate", "2"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--live"));

    let busy = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = busy.local_addr().unwrap().to_string();
    let out = sim(dir.path(), &["--live", &addr, "--mcap", "x.mcap"])
        .output()
        .unwrap();
    assert_bad_input(&out, &format!("--live {addr}"));
}

/// Connects a Foxglove WebSocket client to `addr` and reads the channels; returns the socket
/// and the channel id of each topic.
fn connect(addr: SocketAddr) -> (tungstenite::WebSocket<TcpStream>, BTreeMap<String, u64>) {
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(20)))
        .unwrap();
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, _) = tungstenite::client(request, stream).unwrap();
    let mut ids = BTreeMap::new();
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
    (ws, ids)
}

/// A `subscribe` request of `entries` subscriptions, all to `channel`.
fn flood_request(entries: usize, channel: u64) -> Message {
    let subscriptions: Vec<Value> = (0..entries)
        .map(|i| json!({ "id": i, "channelId": channel }))
        .collect();
    Message::Text(
        json!({ "op": "subscribe", "subscriptions": subscriptions })
            .to_string()
            .into(),
    )
}

/// One client flooding the server with requests does not stall the run for the others. While
/// the walk runs at real time, one client sends `subscribe` requests of 600,000 entries naming
/// a latched channel (about 14 MB each: past the size limit, so its connection is closed and it
/// connects again), another sends 2,000-entry ones (under the limit; the first entries are
/// handled) as fast as it can; the gap between a good viewer's `/state` messages (5 ms apart)
/// stays under 50 ms, and the walk keeps to real time.
#[test]
fn a_flooding_client_does_not_stall_a_good_viewer() {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    use std::sync::Arc;

    let dir = tempfile::tempdir().unwrap();
    let mut child = sim(
        dir.path(),
        &["--live", "127.0.0.1:0", "--rate", "1", "--steps", "6"],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let addr = common::live_addr(&mut child);
    let (mut good, ids) = connect(addr);
    let state = ids["/state"];
    let latched = ids["/robot_description"];
    // The walk starts once the good viewer subscribed; the flood starts 1 s into it (the
    // controller is built at 0.3 s, after the settling: a pause of the stream that is no
    // client's doing).
    // The requests are made before the walk starts (the largest takes a while to build).
    let (huge_request, large_request) = (
        flood_request(600_000, latched),
        flood_request(2_000, latched),
    );
    good.send(Message::Text(
        json!({ "op": "subscribe", "subscriptions": [{ "id": 1, "channelId": state }] })
            .to_string()
            .into(),
    ))
    .unwrap();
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
    let huge = std::thread::spawn({
        let (stop, sent) = (Arc::clone(&stop), Arc::clone(&sent));
        let request = huge_request;
        move || {
            while !stop.load(Ordering::Relaxed) {
                let (mut ws, _) = connect(addr);
                if ws.send(request.clone()).is_ok() {
                    sent.fetch_add(1, Ordering::Relaxed);
                }
                // The server closes the connection; read until it has.
                while ws.read().is_ok() {}
            }
        }
    });
    let large = std::thread::spawn({
        let (stop, sent) = (Arc::clone(&stop), Arc::clone(&sent));
        let request = large_request;
        move || {
            let (mut ws, _) = connect(addr);
            ws.get_ref()
                .set_read_timeout(Some(Duration::from_millis(1)))
                .unwrap();
            while !stop.load(Ordering::Relaxed) {
                ws.send(request.clone()).unwrap();
                sent.fetch_add(1, Ordering::Relaxed);
                // Take what the server sends (the latched message), so that it can go on.
                while ws.read().is_ok() {}
            }
        }
    });
    // Two seconds of flooding; the gaps between the good viewer's messages meanwhile.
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
    println!("{count} /state messages, largest gap {worst:?}, {requests} flood requests");
    assert!(requests >= 10, "the flood sent only {requests} requests");
    assert!(count > 300, "{count} /state messages in 2 s at rate 1");
    assert!(
        count < 500,
        "{count} /state messages in 2 s at rate 1: the run fell behind"
    );
    assert!(
        worst < Duration::from_millis(50),
        "the good viewer waited {worst:?}"
    );
    huge.join().unwrap();
    large.join().unwrap();
    drop(good);
    assert_eq!(child.wait().unwrap().code(), Some(0), "the walk walked");
}
