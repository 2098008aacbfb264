//! Camera frames: a directory replayed at a rate, and the CMUcam-style serial protocol against
//! a camera emulator on a real pseudo-terminal.

use std::fs::File;
use std::io::{Read, Write};
use std::thread;
use std::time::Duration;

use hexapod_driver::{DirectoryFrames, FrameError, FrameSource, SerialCamera, open_port};
use hexapod_kinematics::ImageFrame;

#[test]
fn a_directory_replays_in_name_order_at_its_rate() {
    let dir = std::env::temp_dir().join(format!("hexapod-frames-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, v) in [(0, 10u8), (1, 200)] {
        let rgb = vec![v; 3 * 4 * 3];
        hexapod_vision::io::save_png(&dir.join(format!("f{i}.png")), 4, 3, &rgb).unwrap();
    }
    std::fs::write(dir.join("notes.txt"), "not a frame").unwrap();
    let mut src = DirectoryFrames::new(&dir, 10.0).unwrap();
    assert_eq!(src.len(), 2);
    let mut f = ImageFrame::default();
    assert!(src.latest(&mut f, 0.0).unwrap());
    assert_eq!((f.width, f.height, f.rgb[0]), (4, 3, 10));
    assert!(!src.latest(&mut f, 0.05).unwrap(), "not due yet");
    assert!(src.latest(&mut f, 0.1).unwrap());
    assert_eq!(f.rgb[0], 200);
    assert!(src.latest(&mut f, 0.2).unwrap());
    assert_eq!(f.rgb[0], 10, "it loops");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(matches!(
        DirectoryFrames::new(&empty, 10.0),
        Err(FrameError::Empty(_))
    ));
    std::fs::remove_dir_all(&dir).ok();
}

/// Answer each `SF<cr>` with `reply(k)` for the k-th request.
fn camera(reply: impl Fn(usize) -> Vec<u8> + Send + 'static) -> (String, std::os::fd::OwnedFd) {
    let pty = nix::pty::openpty(None, None).unwrap();
    let path = nix::unistd::ttyname(&pty.slave)
        .unwrap()
        .display()
        .to_string();
    let mut master = File::from(pty.master);
    thread::spawn(move || {
        let mut got = Vec::new();
        let mut buf = [0u8; 64];
        let mut k = 0;
        while let Ok(n) = master.read(&mut buf) {
            if n == 0 {
                return;
            }
            got.extend_from_slice(&buf[..n]);
            while let Some(end) = got.windows(3).position(|w| w == b"SF\r") {
                got.drain(..end + 3);
                if master.write_all(&reply(k)).is_err() {
                    return;
                }
                k += 1;
            }
        }
    });
    (path, pty.slave)
}

fn frame_bytes(w: usize, h: usize, value: impl Fn(usize, usize) -> u8) -> Vec<u8> {
    let mut b = b"ACK\r".to_vec();
    b.push(1);
    b.extend((w as u16).to_be_bytes());
    b.extend((h as u16).to_be_bytes());
    for y in 0..h {
        b.push(2);
        for x in 0..w {
            b.extend([value(x, y); 3]);
        }
    }
    b.push(3);
    b
}

#[test]
fn serial_camera_grabs_frames() {
    let (path, _slave) =
        camera(|k| frame_bytes(176, 143, move |x, y| 16 + ((x + y + k) % 200) as u8));
    let port = open_port(&path, 115200, Duration::from_millis(5)).unwrap();
    let mut cam = SerialCamera::new(port, Duration::from_secs(2));
    let mut f = ImageFrame::default();
    for k in 0..2 {
        assert!(cam.latest(&mut f, 1.0 + k as f64).unwrap());
        assert_eq!((f.width, f.height), (176, 143));
        assert_eq!(f.pixel(5, 7), [16 + (12 + k) as u8; 3]);
        assert_eq!(f.time_s, 1.0 + k as f64);
    }
}

#[test]
fn malformed_and_missing_frames_are_errors() {
    // A marker byte inside a row, then a truncated frame (times out).
    let (path, _slave) = camera(|k| {
        let mut b = frame_bytes(8, 4, |_, _| 100);
        if k == 0 {
            b[4 + 5 + 1 + 3] = 2;
        } else {
            b.truncate(20);
        }
        b
    });
    let port = open_port(&path, 115200, Duration::from_millis(5)).unwrap();
    let mut cam = SerialCamera::new(port, Duration::from_millis(100));
    let mut f = ImageFrame::default();
    assert!(matches!(cam.grab(&mut f), Err(FrameError::Malformed(_))));
    assert!(matches!(cam.grab(&mut f), Err(FrameError::Timeout(_))));
}
