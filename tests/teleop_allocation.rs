//! Polling the live view's latest velocity command allocates nothing: the walk may call
//! `TeleopHandle::latest_command` in every control cycle (allocations counted by dhat's global
//! allocator; one test in this binary, as dhat requires).
#![forbid(unsafe_code)]

use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::json;
use sim::log::live::LiveView;
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

fn main() {
    polling_the_latest_command_allocates_nothing();
    println!("polling_the_latest_command_allocates_nothing: ok");
}

fn polling_the_latest_command_allocates_nothing() {
    let live = LiveView::start("127.0.0.1:0".parse().unwrap(), 1.0).unwrap();
    let handle = live.teleop();
    let addr = live.addr();
    let stream = TcpStream::connect(addr).unwrap();
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.websocket.v1".parse().unwrap(),
    );
    let (mut ws, _) = tungstenite::client(request, stream).unwrap();
    let advertise = json!({ "op": "advertise", "channels": [{
        "id": 3, "topic": "/cmd_vel", "encoding": "json", "schemaName": "geometry_msgs/Twist",
    }]});
    ws.send(Message::Text(advertise.to_string().into()))
        .unwrap();
    let twist = json!({ "linear": { "x": 0.25, "y": 0.0, "z": 0.0 },
                        "angular": { "x": 0.0, "y": 0.0, "z": 0.2 } });
    let mut frame = vec![1, 3, 0, 0, 0];
    frame.extend_from_slice(twist.to_string().as_bytes());
    ws.send(Message::Binary(frame.into())).unwrap();
    let start = Instant::now();
    while handle.latest_command().is_none() {
        assert!(start.elapsed() < Duration::from_secs(5), "no command");
        std::thread::sleep(Duration::from_millis(2));
    }
    // The server's threads end with it; the handle keeps the command.
    drop(ws);
    drop(live);
    let _profiler = dhat::Profiler::builder().testing().build();
    let before = dhat::HeapStats::get().total_blocks;
    let mut sum = 0.0;
    for _ in 0..100_000 {
        let command = handle.latest_command().unwrap();
        sum += command.vx + command.yaw_rate;
    }
    let after = dhat::HeapStats::get().total_blocks;
    dhat::assert_eq!(after - before, 0);
    dhat::assert!((sum - 100_000.0 * 0.45).abs() < 1e-6);
}
