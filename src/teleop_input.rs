//! Where teleoperation input comes from: the terminal's keyboard (crossterm), a gamepad (gilrs,
//! with the `gamepad` feature), or a script of timed events (for demos and tests).
//!
//! Live sources run on their own threads and hand events to the loop through a channel; the
//! loop drains it without blocking and stamps each event with its own clock. Each live source
//! sends a heartbeat several times per control period, so a thread that stops (a hung
//! terminal, a stuck driver) trips the teleop watchdog. That is also how a terminal that hangs
//! up is noticed: crossterm keeps retrying the failing read inside its poll instead of
//! reporting it, so the keyboard thread goes silent.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::time::Duration;

use anyhow::{Context, Result};

use crate::teleop::{Axis, Button, Input, Key, Source, Teleop};

/// One scripted event.
#[derive(Debug, Clone, PartialEq)]
pub enum ScriptEvent {
    Input(Input),
    /// The source stops sending heartbeats (as a hung input thread would).
    Silent(Source),
}

/// A script: events at times (s from the start), in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Script {
    pub events: Vec<(f64, ScriptEvent)>,
}

#[cfg(test)]
fn key_name(k: Key) -> String {
    match k {
        Key::Char(' ') => "space".into(),
        Key::Char('#') => "hash".into(),
        Key::Char(c) => c.to_string(),
        Key::Up => "up".into(),
        Key::Down => "down".into(),
        Key::Left => "left".into(),
        Key::Right => "right".into(),
        Key::Enter => "enter".into(),
        Key::Esc => "esc".into(),
        Key::Tab => "tab".into(),
        Key::CtrlC => "ctrl-c".into(),
    }
}

const AXES: [(&str, Axis); 4] = [
    ("left_x", Axis::LeftX),
    ("left_y", Axis::LeftY),
    ("right_x", Axis::RightX),
    ("right_y", Axis::RightY),
];

const BUTTONS: [(&str, Button); 12] = [
    ("south", Button::South),
    ("east", Button::East),
    ("west", Button::West),
    ("north", Button::North),
    ("start", Button::Start),
    ("select", Button::Select),
    ("left_bumper", Button::LeftBumper),
    ("right_bumper", Button::RightBumper),
    ("dpad_up", Button::DPadUp),
    ("dpad_down", Button::DPadDown),
    ("dpad_left", Button::DPadLeft),
    ("dpad_right", Button::DPadRight),
];

fn source(word: &str) -> Result<Source, String> {
    match word {
        "keyboard" => Ok(Source::Keyboard),
        "gamepad" => Ok(Source::Gamepad),
        _ => Err(format!(
            "unknown input source `{word}` (keyboard or gamepad)"
        )),
    }
}

fn parse_key(word: &str) -> Result<Key, String> {
    Ok(match word {
        "space" => Key::Char(' '),
        // `#` starts a comment.
        "hash" => Key::Char('#'),
        "up" => Key::Up,
        "down" => Key::Down,
        "left" => Key::Left,
        "right" => Key::Right,
        "enter" => Key::Enter,
        "esc" => Key::Esc,
        "tab" => Key::Tab,
        "ctrl-c" => Key::CtrlC,
        w if w.chars().count() == 1 && w.chars().all(|c| c.is_ascii_graphic()) => {
            Key::Char(w.chars().next().unwrap_or(' '))
        }
        w => return Err(format!("unknown key `{w}`")),
    })
}

impl Script {
    /// Parse a script: one event per line, `TIME WHAT…`, times in seconds, non-decreasing;
    /// `#` starts a comment. The events:
    /// `key K` (a character, or space, hash, enter, esc, tab, up, down, left, right, ctrl-c),
    /// `axis left_x|left_y|right_x|right_y VALUE` (−1…1),
    /// `button NAME down|up` (south, east, west, north, start, select, left_bumper,
    /// right_bumper, dpad_up, dpad_down, dpad_left, dpad_right),
    /// `connected SOURCE`, `lost SOURCE`, `silent SOURCE` (SOURCE: keyboard or gamepad).
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let mut events = Vec::new();
        let mut last = 0.0;
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let at = |m: String| anyhow::anyhow!("{file}:{}: {m}", n + 1);
            let words: Vec<&str> = line.split_whitespace().collect();
            let t: f64 = words[0]
                .parse()
                .map_err(|_| at(format!("expected a time in seconds, found `{}`", words[0])))?;
            if !(t.is_finite() && t >= 0.0) {
                return Err(at(format!("expected a time ≥ 0 s, found {t}")));
            }
            if t < last {
                return Err(at(format!(
                    "time {t} s is before the previous event's {last} s"
                )));
            }
            last = t;
            let arg = |i: usize| {
                words
                    .get(i)
                    .copied()
                    .ok_or_else(|| at(format!("`{}` needs more words", words[1])))
            };
            let what = *words
                .get(1)
                .ok_or_else(|| at("expected an event after the time".into()))?;
            let expected_len = match what {
                "key" | "connected" | "lost" | "silent" => 3,
                "axis" | "button" => 4,
                _ => 0,
            };
            let event = match what {
                "key" => ScriptEvent::Input(Input::Key(parse_key(arg(2)?).map_err(at)?)),
                "axis" => {
                    let name = arg(2)?;
                    let axis = AXES
                        .iter()
                        .find(|(n, _)| *n == name)
                        .map(|(_, a)| *a)
                        .ok_or_else(|| at(format!("unknown axis `{name}`")))?;
                    let v: f64 = arg(3)?
                        .parse()
                        .map_err(|_| at(format!("expected an axis value, found `{}`", words[3])))?;
                    if !(v.is_finite() && (-1.0..=1.0).contains(&v)) {
                        return Err(at(format!("expected an axis value in −1…1, found {v}")));
                    }
                    ScriptEvent::Input(Input::Axis(axis, v))
                }
                "button" => {
                    let name = arg(2)?;
                    let b = BUTTONS
                        .iter()
                        .find(|(n, _)| *n == name)
                        .map(|(_, b)| *b)
                        .ok_or_else(|| at(format!("unknown button `{name}`")))?;
                    let down = match arg(3)? {
                        "down" => true,
                        "up" => false,
                        w => return Err(at(format!("expected down or up, found `{w}`"))),
                    };
                    ScriptEvent::Input(Input::Button(b, down))
                }
                "connected" => ScriptEvent::Input(Input::Connected(source(arg(2)?).map_err(at)?)),
                "lost" => ScriptEvent::Input(Input::Lost(source(arg(2)?).map_err(at)?)),
                "silent" => ScriptEvent::Silent(source(arg(2)?).map_err(at)?),
                w => {
                    return Err(at(format!(
                        "unknown event `{w}` (key, axis, button, connected, lost, silent)"
                    )));
                }
            };
            if words.len() > expected_len {
                return Err(at(format!("unexpected `{}`", words[expected_len])));
            }
            events.push((t, event));
        }
        Ok(Self { events })
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The script as text ([`Script::parse`] reads it back).
    #[cfg(test)]
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        for (t, e) in &self.events {
            let what = match e {
                ScriptEvent::Input(Input::Key(k)) => format!("key {}", key_name(*k)),
                ScriptEvent::Input(Input::Axis(a, v)) => {
                    let name = AXES.iter().find(|(_, x)| x == a).map_or("?", |(n, _)| n);
                    format!("axis {name} {v:?}")
                }
                ScriptEvent::Input(Input::Button(b, down)) => {
                    let name = BUTTONS.iter().find(|(_, x)| x == b).map_or("?", |(n, _)| n);
                    format!("button {name} {}", if *down { "down" } else { "up" })
                }
                ScriptEvent::Input(Input::Connected(s)) => format!("connected {}", s.name()),
                ScriptEvent::Input(Input::Lost(s)) => format!("lost {}", s.name()),
                ScriptEvent::Input(Input::Alive(s)) => format!("connected {}", s.name()),
                ScriptEvent::Silent(s) => format!("silent {}", s.name()),
            };
            s += &format!("{t:?} {what}\n");
        }
        s
    }

    /// Time of the last event, s.
    pub fn end_s(&self) -> f64 {
        self.events.last().map_or(0.0, |e| e.0)
    }
}

/// The loop's end of the input: a channel from live sources, or a script.
pub enum Feed {
    Live {
        rx: Receiver<Input>,
        /// Set by SIGHUP, SIGTERM or SIGINT: the terminal is gone.
        hangup: Arc<AtomicBool>,
        stop: Arc<AtomicBool>,
        threads: Vec<std::thread::JoinHandle<()>>,
    },
    Script {
        script: Script,
        next: usize,
        /// Sources the script keeps alive (heartbeats every period) until lost or silenced.
        beating: [bool; 2],
    },
}

impl Feed {
    pub fn script(script: Script) -> Self {
        Feed::Script {
            script,
            next: 0,
            beating: [false; 2],
        }
    }

    /// Hand every event due at `now_s` to `teleop`. Never blocks.
    pub fn poll(&mut self, now_s: f64, teleop: &mut Teleop) {
        match self {
            Feed::Live { rx, hangup, .. } => loop {
                if hangup.swap(false, Ordering::Relaxed) {
                    teleop.handle(Input::Lost(Source::Keyboard), now_s);
                }
                match rx.try_recv() {
                    Ok(i) => teleop.handle(i, now_s),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        // Every input thread is gone.
                        teleop.handle(Input::Lost(Source::Keyboard), now_s);
                        break;
                    }
                }
            },
            Feed::Script {
                script,
                next,
                beating,
            } => {
                while let Some((t, e)) = script.events.get(*next) {
                    if *t > now_s + 1e-9 {
                        break;
                    }
                    match e {
                        ScriptEvent::Input(i) => {
                            match i {
                                Input::Lost(s) => beating[*s as usize] = false,
                                Input::Key(_) | Input::Connected(Source::Keyboard) => {
                                    beating[0] = true
                                }
                                _ => beating[1] = true,
                            }
                            teleop.handle(*i, *t);
                        }
                        ScriptEvent::Silent(s) => beating[*s as usize] = false,
                    }
                    *next += 1;
                }
                for (i, s) in [Source::Keyboard, Source::Gamepad].into_iter().enumerate() {
                    if beating[i] {
                        teleop.handle(Input::Alive(s), now_s);
                    }
                }
            }
        }
    }

    /// A script's last event time, s.
    pub fn script_end_s(&self) -> Option<f64> {
        match self {
            Feed::Live { .. } => None,
            Feed::Script { script, .. } => Some(script.end_s()),
        }
    }

    /// True once a script has delivered its last event.
    pub fn finished(&self) -> bool {
        match self {
            Feed::Live { .. } => false,
            Feed::Script { script, next, .. } => *next >= script.events.len(),
        }
    }
}

impl Drop for Feed {
    fn drop(&mut self) {
        if let Feed::Live { stop, threads, .. } = self {
            stop.store(true, Ordering::Relaxed);
            // Not joined: a thread reading a terminal that hung up may never return (crossterm
            // retries the failing read inside its poll), and must not keep the run from ending.
            threads.clear();
        }
    }
}

/// Live input: the terminal's keyboard, and a gamepad when built with the `gamepad` feature.
/// `beat` is the heartbeat period.
pub fn live(beat: Duration) -> Result<Feed> {
    use std::io::IsTerminal;
    if !std::io::stdin().is_terminal() {
        anyhow::bail!(
            "--teleop: standard input is not a terminal (drive from a terminal, or give --teleop-script FILE)"
        );
    }
    let (tx, rx) = std::sync::mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let threads = vec![
        spawn_keyboard(tx.clone(), stop.clone(), beat),
        #[cfg(feature = "gamepad")]
        gamepad::spawn(tx.clone(), stop.clone(), beat),
    ];
    drop(tx);
    let hangup = Arc::new(AtomicBool::new(false));
    let flag = hangup.clone();
    // In raw mode Ctrl-C is a key; a signal means the terminal (or the session) is going away.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    Ok(Feed::Live {
        rx,
        hangup,
        stop,
        threads,
    })
}

fn map_key(k: crossterm::event::KeyEvent) -> Option<Key> {
    use crossterm::event::{KeyCode, KeyModifiers};
    Some(match k.code {
        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Key::CtrlC,
        KeyCode::Char(c) => Key::Char(c),
        KeyCode::Up => Key::Up,
        KeyCode::Down => Key::Down,
        KeyCode::Left => Key::Left,
        KeyCode::Right => Key::Right,
        KeyCode::Enter => Key::Enter,
        KeyCode::Esc => Key::Esc,
        KeyCode::Tab => Key::Tab,
        _ => return None,
    })
}

fn spawn_keyboard(
    tx: Sender<Input>,
    stop: Arc<AtomicBool>,
    beat: Duration,
) -> std::thread::JoinHandle<()> {
    use crossterm::event::{self, Event, KeyEventKind};
    std::thread::spawn(move || {
        let _ = tx.send(Input::Connected(Source::Keyboard));
        while !stop.load(Ordering::Relaxed) {
            let ok = match event::poll(beat) {
                Ok(true) => match event::read() {
                    Ok(Event::Key(k)) if k.kind != KeyEventKind::Release => {
                        map_key(k).is_none_or(|key| tx.send(Input::Key(key)).is_ok())
                    }
                    Ok(_) => true,
                    Err(_) => false,
                },
                Ok(false) => true,
                Err(_) => false,
            };
            if !ok || tx.send(Input::Alive(Source::Keyboard)).is_err() {
                let _ = tx.send(Input::Lost(Source::Keyboard));
                return;
            }
        }
    })
}

#[cfg(feature = "gamepad")]
mod gamepad {
    use super::*;

    fn button(b: gilrs::Button) -> Option<Button> {
        use gilrs::Button as G;
        Some(match b {
            G::South => Button::South,
            G::East => Button::East,
            G::West => Button::West,
            G::North => Button::North,
            G::Start => Button::Start,
            G::Select => Button::Select,
            G::LeftTrigger => Button::LeftBumper,
            G::RightTrigger => Button::RightBumper,
            G::DPadUp => Button::DPadUp,
            G::DPadDown => Button::DPadDown,
            G::DPadLeft => Button::DPadLeft,
            G::DPadRight => Button::DPadRight,
            _ => return None,
        })
    }

    fn axis(a: gilrs::Axis) -> Option<Axis> {
        use gilrs::Axis as G;
        Some(match a {
            G::LeftStickX => Axis::LeftX,
            G::LeftStickY => Axis::LeftY,
            G::RightStickX => Axis::RightX,
            G::RightStickY => Axis::RightY,
            _ => return None,
        })
    }

    /// The gamepad thread: gilrs events, and a heartbeat while a pad is connected.
    pub fn spawn(
        tx: Sender<Input>,
        stop: Arc<AtomicBool>,
        beat: Duration,
    ) -> std::thread::JoinHandle<()> {
        std::thread::spawn(move || {
            let Ok(mut gilrs) = gilrs::Gilrs::new() else {
                return;
            };
            let mut pads = gilrs.gamepads().count();
            if pads > 0 {
                let _ = tx.send(Input::Connected(Source::Gamepad));
            }
            while !stop.load(Ordering::Relaxed) {
                while let Some(gilrs::Event { event, .. }) = gilrs.next_event() {
                    use gilrs::EventType as E;
                    let input = match event {
                        E::ButtonPressed(b, _) => button(b).map(|b| Input::Button(b, true)),
                        E::ButtonReleased(b, _) => button(b).map(|b| Input::Button(b, false)),
                        E::AxisChanged(a, v, _) => axis(a).map(|a| Input::Axis(a, v as f64)),
                        E::Connected => {
                            pads += 1;
                            Some(Input::Connected(Source::Gamepad))
                        }
                        E::Disconnected => {
                            pads = pads.saturating_sub(1);
                            Some(Input::Lost(Source::Gamepad))
                        }
                        _ => None,
                    };
                    if let Some(i) = input
                        && tx.send(i).is_err()
                    {
                        return;
                    }
                }
                if pads > 0 && tx.send(Input::Alive(Source::Gamepad)).is_err() {
                    return;
                }
                std::thread::sleep(beat);
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_script_parses_and_names_the_line_of_an_error() {
        let s = Script::parse(
            "# square\n0.5 key w\n0.5 key space\n1 axis left_y 0.5\n2 button south down\n3 lost gamepad\n4 silent keyboard\n",
            "s.txt",
        )
        .unwrap();
        assert_eq!(s.events.len(), 6);
        assert_eq!(
            s.events[0],
            (0.5, ScriptEvent::Input(Input::Key(Key::Char('w'))))
        );
        assert_eq!(
            s.events[2].1,
            ScriptEvent::Input(Input::Axis(Axis::LeftY, 0.5))
        );
        for (text, want) in [
            ("1 key w\n0.5 key s\n", "s.txt:2: time 0.5 s is before"),
            ("x key w\n", "s.txt:1: expected a time"),
            ("1 key www\n", "s.txt:1: unknown key `www`"),
            (
                "1 axis left_y 2\n",
                "s.txt:1: expected an axis value in −1…1",
            ),
            ("1 button south sideways\n", "s.txt:1: expected down or up"),
            ("1 jump\n", "s.txt:1: unknown event `jump`"),
            ("1 key w extra\n", "s.txt:1: unexpected `extra`"),
            ("1 lost mouse\n", "s.txt:1: unknown input source `mouse`"),
            ("1 axis\n", "s.txt:1: `axis` needs more words"),
            ("-1 key w\n", "s.txt:1: expected a time ≥ 0 s"),
        ] {
            let e = Script::parse(text, "s.txt").unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}: {e}");
        }
    }

    fn event() -> impl Strategy<Value = ScriptEvent> {
        let key = prop_oneof![
            prop::char::range('!', '~').prop_map(Key::Char),
            Just(Key::Char(' ')),
            Just(Key::Up),
            Just(Key::Down),
            Just(Key::Left),
            Just(Key::Right),
            Just(Key::Enter),
            Just(Key::Esc),
            Just(Key::Tab),
            Just(Key::CtrlC),
        ];
        let src = prop_oneof![Just(Source::Keyboard), Just(Source::Gamepad)];
        prop_oneof![
            key.prop_map(|k| ScriptEvent::Input(Input::Key(k))),
            (0..4usize, -1.0f64..=1.0)
                .prop_map(|(a, v)| ScriptEvent::Input(Input::Axis(AXES[a].1, v))),
            (0..12usize, any::<bool>())
                .prop_map(|(b, d)| ScriptEvent::Input(Input::Button(BUTTONS[b].1, d))),
            src.clone()
                .prop_map(|s| ScriptEvent::Input(Input::Connected(s))),
            src.clone().prop_map(|s| ScriptEvent::Input(Input::Lost(s))),
            src.prop_map(ScriptEvent::Silent),
        ]
    }

    proptest! {
        #[test]
        fn scripts_round_trip(mut events in prop::collection::vec((0.0f64..100.0, event()), 0..30)) {
            events.sort_by(|a, b| a.0.total_cmp(&b.0));
            let s = Script { events };
            let back = Script::parse(&s.to_text(), "s").unwrap();
            prop_assert_eq!(back, s);
        }

        #[test]
        fn any_text_is_a_script_or_an_error_naming_its_line(text in "\\PC{0,200}") {
            if let Err(e) = Script::parse(&text, "s") {
                prop_assert!(e.to_string().starts_with("s:"), "{}", e);
            }
        }

        #[test]
        fn near_miss_lines_are_errors_not_panics(
            t in "[-0-9.e]{0,6}",
            what in "(key|axis|button|lost|silent|connected|x)",
            rest in "[ a-z_0-9.-]{0,20}",
        ) {
            let _ = Script::parse(&format!("{t} {what} {rest}\n"), "s");
        }
    }
}
