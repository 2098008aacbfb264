//! `hexapodd --sim --live` as a Foxglove client that is not the server's own library sees it:
//! a client written from the Foxglove WebSocket protocol's specification
//! (<https://github.com/foxglove/ws-protocol/blob/main/docs/spec.md>) on a plain WebSocket,
//! connecting after the run has started.
//!
//! The spec's v1 messages: the server sends `serverInfo` and `advertise` (JSON text frames);
//! the client sends `subscribe` with its own subscription ids; the server then sends message
//! data as binary frames: opcode 0x01, the subscription id (u32 LE), the log time (u64 LE, ns)
//! and the message as logged.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, stream::MaybeTlsStream};

const TEST_COURSE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/test_course.toml");

/// A live run, its URL, and its stderr lines after the first (read on a thread, so the pipe
/// never fills).
struct Live {
    child: Child,
    url: String,
    stderr: Receiver<String>,
    dir: std::path::PathBuf,
}

impl Drop for Live {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        std::fs::remove_dir_all(&self.dir).ok();
    }
}

fn start_live() -> Live {
    let dir = std::env::temp_dir().join(format!("hexapodd-live-late-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_hexapodd"))
        .args([
            "--sim",
            "--course",
            TEST_COURSE,
            "--goals",
            "1",
            "--dt",
            "0.002",
            "--live",
            "--live-port",
            "0",
            "--duration",
            "120",
            "--quiet",
            "--log",
        ])
        .arg(dir.join("live.mcap"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let url = first
        .strip_prefix("live: ")
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("{first}"))
        .to_owned();
    // The banner names the subprotocols the server speaks.
    assert!(first.contains("foxglove.sdk.v1"), "{first}");
    let (tx, stderr) = channel();
    std::thread::spawn(move || {
        for l in lines.map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    Live {
        child,
        url,
        stderr,
        dir,
    }
}

type Ws = tungstenite::WebSocket<MaybeTlsStream<std::net::TcpStream>>;

fn connect(url: &str, subprotocol: &str) -> tungstenite::Result<(Ws, String)> {
    let mut request = url.into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request)?;
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    }
    let agreed = response
        .headers()
        .get("sec-websocket-protocol")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_owned();
    Ok((ws, agreed))
}

/// What one client received after subscribing: per topic, the (log time, payload) of each
/// message.
fn late_client_receives_everything(url: &str, subprotocol: &str) {
    let (mut ws, agreed) =
        connect(url, subprotocol).unwrap_or_else(|e| panic!("{subprotocol}: {e}"));
    assert_eq!(agreed, subprotocol, "the server agrees to the subprotocol");
    // serverInfo first, then the channels advertised (perhaps in several messages).
    let wanted = ["/scene/course", "/scene/robot", "/tf", "/sim/truth"];
    let mut ids: Vec<Option<u64>> = vec![None; wanted.len()];
    let mut server_info = false;
    let deadline = Instant::now() + Duration::from_secs(30);
    while ids.iter().any(Option::is_none) {
        assert!(
            Instant::now() < deadline,
            "{subprotocol}: no advertise of {wanted:?}"
        );
        if let Message::Text(t) = ws.read().unwrap() {
            let doc: serde_json::Value = serde_json::from_str(&t).unwrap();
            match doc["op"].as_str() {
                Some("serverInfo") => {
                    assert!(doc["name"].is_string(), "{doc}");
                    server_info = true;
                }
                Some("advertise") => {
                    assert!(server_info, "{subprotocol}: advertise before serverInfo");
                    for c in doc["channels"].as_array().unwrap() {
                        if let Some(k) = wanted.iter().position(|w| c["topic"] == *w) {
                            ids[k] = c["id"].as_u64();
                        }
                    }
                }
                _ => {}
            }
        }
    }
    // Subscription ids are the client's: 100 + the topic's index.
    let subscriptions: Vec<_> = ids
        .iter()
        .enumerate()
        .map(|(k, id)| serde_json::json!({"id": 100 + k, "channelId": id.unwrap()}))
        .collect();
    let sub = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
    ws.send(Message::Text(sub.to_string().into())).unwrap();
    let mut got: Vec<Vec<(u64, Vec<u8>)>> = vec![Vec::new(); wanted.len()];
    while got[0].is_empty() || got[1].is_empty() || got[2].len() < 3 || got[3].len() < 3 {
        assert!(
            Instant::now() < deadline,
            "{subprotocol}: after subscribing got {:?} messages on {wanted:?}",
            got.iter().map(Vec::len).collect::<Vec<_>>()
        );
        if let Message::Binary(b) = ws.read().unwrap() {
            assert_eq!(b[0], 0x01, "message data");
            let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as usize;
            let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
            assert!(
                (100..100 + wanted.len()).contains(&sub),
                "subscription {sub}"
            );
            got[sub - 100].push((t, b[13..].to_vec()));
        }
    }
    let _ = ws.close(None);
    // The client came late: the run was seconds in when its first transform arrived.
    let (t_tf, tf) = &got[2][0];
    assert!(*t_tf >= 1_000_000_000, "{subprotocol}: /tf at {t_tf} ns");
    let tf: serde_json::Value = serde_json::from_slice(tf).unwrap();
    assert_eq!(tf["parent_frame_id"], "world");
    assert_eq!(tf["child_frame_id"], "body");
    let truth: serde_json::Value = serde_json::from_slice(&got[3][0].1).unwrap();
    assert_eq!(truth["position"].as_array().unwrap().len(), 3);
    assert!(truth["zmp_margin_m"].is_number() || truth["zmp_margin_m"].is_null());
    // The scenes (published at time 0) were sent again for this client, at the run's time,
    // as foxglove.SceneUpdate protobuf: the entity ids and frames are plain strings in it.
    let contains = |data: &[u8], s: &str| data.windows(s.len()).any(|w| w == s.as_bytes());
    let (t_course, course) = &got[0][0];
    assert!(
        *t_course > 0,
        "{subprotocol}: the course's scene is the one from the start"
    );
    assert!(contains(course, "course") && contains(course, "world"));
    let robot = &got[1][0].1;
    for s in ["body", "L1_coxa", "R3_tibia", "camera"] {
        assert!(
            contains(robot, s),
            "{subprotocol}: the robot's scene has no {s}"
        );
    }
}

#[test]
fn a_late_client_gets_the_advertise_the_scene_and_the_messages_on_each_subprotocol() {
    let live = start_live();
    // Late: the scenes go out when the run starts; the run is paced to the wall clock.
    std::thread::sleep(Duration::from_secs(2));

    // The older subprotocol, that of @foxglove/ws-protocol, Lichtblick and older Foxglove
    // Studio builds: the SDK's handshake refuses it (HTTP 400) and cannot be told otherwise,
    // and the server says on stderr what that means.
    match connect(&live.url, "foxglove.websocket.v1") {
        Err(tungstenite::Error::Http(response)) => assert_eq!(response.status(), 400),
        Err(e) => panic!("foxglove.websocket.v1: {e}"),
        Ok((_, agreed)) => panic!(
            "the server now accepts foxglove.websocket.v1 (agreed {agreed:?}): \
             update docs/guide.md's live view section and this test"
        ),
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let line = live
            .stderr
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("a line on stderr about the refused client");
        if line.contains("handshake failed") {
            assert!(line.contains("foxglove.websocket.v1"), "{line}");
            break;
        }
    }

    for subprotocol in ["foxglove.sdk.v1", "foxglove.sdk.v1.1"] {
        late_client_receives_everything(&live.url, subprotocol);
    }
}
